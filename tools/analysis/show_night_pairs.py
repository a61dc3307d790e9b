"""Fig. 2 of the paper: a PNG grid of day/night image pairs with keypoints.

Each pair shows a day image and its night twin side by side, both with the
same annotated keypoints and skeleton, which shows that the twin keeps the
geometry. The night image comes from ``--night-img-dir`` (a converted twin)
or, without it, is synthesised on the fly with the ISP backend and
``--seed``, exactly as ``coco_to_night.py --seed`` would.

Example::

    python tools/analysis/show_night_pairs.py \\
        --ann data/toy_coco/annotations/toy_val.json \\
        --img-dir data/toy_coco/images/val --out fig2.png --num 6

Exit status: 0 on success, 2 on bad input.
"""
import argparse
import sys

import cv2

from lowlight_mm.utils.cli import EXIT_OK, CLIError, cli_main


def build_parser():
    p = argparse.ArgumentParser(
        description='Draw a grid of day/night pairs with keypoints (Fig. 2).')
    p.add_argument('--ann', required=True, help='COCO keypoint annotation file')
    p.add_argument('--img-dir', required=True, help='day image directory')
    p.add_argument('--night-img-dir', default=None,
                   help='night twin directory (same file names); default: '
                   'synthesise with the ISP backend')
    p.add_argument('--out', required=True, help='output PNG')
    p.add_argument('--num', type=int, default=6, help='number of pairs')
    p.add_argument('--ids', type=int, nargs='*', default=None,
                   help='image ids to show (default: the first --num with '
                   'keypoints)')
    p.add_argument('--seed', type=int, default=0,
                   help='ISP seed when synthesising')
    p.add_argument('--preset', default='default',
                   help='ISP preset: default, mild, dark, extreme, arid, arid15')
    p.add_argument('--cols', type=int, default=2, help='pairs per row')
    p.add_argument('--thumb-height', type=int, default=240)
    return p


@cli_main
def main(argv=None):
    """Run the tool; returns the exit status (0 ok, 2 bad input)."""
    from lowlight_mm.evaluation.night_pairs import night_pairs_figure
    from lowlight_mm.lowlight.twin import atomic_write_bytes
    args = build_parser().parse_args(argv)
    if args.num < 1 or args.cols < 1 or args.thumb_height < 16:
        raise CLIError('--num and --cols must be >= 1, --thumb-height >= 16')
    grid, n = night_pairs_figure(args.ann, args.img_dir, args.night_img_dir, args.num, args.ids,
                                 args.seed, args.preset, args.cols, args.thumb_height)
    ok, buf = cv2.imencode('.png', grid)
    if not ok:
        raise CLIError(f'{args.out}: PNG encoding failed')
    atomic_write_bytes(args.out, buf.tobytes())
    print(f'show_night_pairs: {n} pair(s) -> {args.out} ({grid.shape[1]}x{grid.shape[0]})')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
