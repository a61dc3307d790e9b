"""Statistics of footage: per-channel mean/std, luminance histogram, noise curve.

A thin CLI over :mod:`lowlight_mm.lowlight.stats` and its figure,
:mod:`lowlight_mm.lowlight.stats_figure` (the stats module doc names the
noise estimator: Immerkaer 1996 on Tai and Yang's flat pixels, per intensity
bin). Reads a folder of images, a video, or a ``.txt`` list of videos (e.g.
ARID clips); writes the stats JSON that ``coco_to_night.py --calibrate-to``
and ``RandomLowLight(calibrate_to=...)`` read, and a PNG of the histogram and
the noise-level curve.

Example::

    python tools/analysis/image_stats.py my_robot_night/ --max-frames 20 \\
        --out work_dirs/robot_stats.json --png work_dirs/robot_stats.png

The footage must meet the minimum of
:func:`lowlight_mm.lowlight.stats.check_footage`: frames of at least 3x3
pixels, a std above 0 in every channel, and at least 2000 flat samples in one
intensity bin of the noise curve (one 30x30 frame of one tone); below it the
tool says which rule failed and exits 2.

Exit status: 0 on success, 2 on bad input.
"""
import argparse
import json
import sys

from lowlight_mm.utils.cli import EXIT_OK, CLIError, cli_main


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('sources', nargs='+',
                   help='folders of images, videos, or .txt lists of videos')
    p.add_argument('--out', required=True, help='stats JSON to write')
    p.add_argument('--png', default=None,
                   help='figure of the histogram and noise curve (default: '
                   '--out with .png)')
    p.add_argument('--max-frames', type=int, default=200,
                   help='frames at most, spread evenly over the sources')
    p.add_argument('--noise-bins', type=int, default=32,
                   help='intensity bins of the noise-level curve')
    p.add_argument('--title', default=None, help='figure title')
    return p


@cli_main
def main(argv=None):
    """Run the tool; returns the exit status (0 ok, 2 bad input)."""
    import os.path as osp

    from lowlight_mm.fileio import atomic_write_bytes, atomic_write_text
    from lowlight_mm.lowlight import stats as st
    from lowlight_mm.lowlight.stats_figure import stats_figure_png
    args = build_parser().parse_args(argv)
    if args.max_frames < 1 or args.noise_bins < 2:
        raise CLIError('--max-frames must be >= 1 and --noise-bins >= 2')
    frames = st.load_frames(args.sources, max_frames=args.max_frames)
    stats = dict(st.image_stats(frames, noise_bins=args.noise_bins,
                                source=', '.join(args.sources)),
                 sources=list(args.sources))
    png = args.png or osp.splitext(args.out)[0] + '.png'
    title = args.title or ', '.join(osp.basename(osp.normpath(s)) for s in args.sources)
    image = stats_figure_png(stats, title)
    atomic_write_text(args.out, json.dumps(stats, indent=1))
    atomic_write_bytes(png, image)
    print(f'image_stats: {len(frames)} frame(s): mean RGB '
          f'{[round(v, 4) for v in stats["mean"]]}, std RGB '
          f'{[round(v, 4) for v in stats["std"]]} -> {args.out}, {png}')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
