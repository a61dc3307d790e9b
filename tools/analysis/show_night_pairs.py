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
import json
import os.path as osp
import sys

import cv2
import numpy as np

from lowlight_mm.utils.cli import EXIT_OK, CLIError, cli_main


def draw_keypoints(img, anns, skeleton, scale, radius=3):
    """Draw COCO keypoints (v > 0) and skeleton links onto a copy of ``img``.

    Args:
        img (np.ndarray): (H, W, 3) uint8 BGR image, already resized.
        anns (list[dict]): COCO annotations with ``keypoints`` (3K list).
        skeleton (list[list[int]]): 1-based COCO keypoint index pairs.
        scale (float): factor from annotation to ``img`` coordinates.
        radius (int): dot radius in pixels.

    Returns:
        np.ndarray: (H, W, 3) uint8, the drawing.
    """
    out = img.copy()
    for ann in anns:
        kp = np.asarray(ann.get('keypoints', []), dtype=np.float64).reshape(-1, 3)
        pts = np.round(kp[:, :2] * scale).astype(int)
        vis = kp[:, 2] > 0
        for a, b in skeleton:
            a, b = a - 1, b - 1
            if a < len(kp) and b < len(kp) and vis[a] and vis[b]:
                cv2.line(out, tuple(pts[a]), tuple(pts[b]), (255, 200, 0), 1,
                         cv2.LINE_AA)
        for p, v in zip(pts, kp[:, 2]):
            if v > 0:
                color = (0, 255, 0) if v == 2 else (0, 165, 255)
                cv2.circle(out, tuple(p), radius, color, -1, cv2.LINE_AA)
    return out


def make_grid(pairs, cols, thumb_height, pad=4):
    """Lay (day, night) image pairs out in a grid.

    Args:
        pairs (list[tuple[np.ndarray, np.ndarray]]): equally tall (h, w_i, 3)
            uint8 images.
        cols (int): pairs per row.
        thumb_height (int): the images' height ``h``.
        pad (int): white border between images.

    Returns:
        np.ndarray: (H, W, 3) uint8 grid.
    """
    cells = [np.concatenate([d, np.full((thumb_height, pad, 3), 255, np.uint8),
                             n], axis=1) for d, n in pairs]
    gap = np.full((thumb_height, 3 * pad, 3), 255, np.uint8)
    # Each row packs its pairs left to right, 3 * pad apart, and only the
    # rows' ends are padded to the widest row: the toy world's portrait and
    # landscape images differ up to 1.8x in width, and padding every cell to
    # the widest one left most of the figure white.
    rows = [np.concatenate([x for c in cells[r:r + cols] for x in (c, gap)], axis=1)
            for r in range(0, len(cells), cols)]
    width = max(row.shape[1] for row in rows)
    rows = [np.pad(row, ((0, pad), (0, width - row.shape[1]), (0, 0)),
                   constant_values=255) for row in rows]
    return np.concatenate(rows, axis=0)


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


def _read(path, what):
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        raise CLIError(f'{path}: cannot read the {what} image')
    return img


@cli_main
def main(argv=None):
    """Run the tool; returns the exit status (0 ok, 2 bad input)."""
    from tqdm import tqdm

    from lowlight_mm.lowlight.backends import build_backend
    from lowlight_mm.lowlight.twin import atomic_write_bytes
    args = build_parser().parse_args(argv)
    if args.num < 1 or args.cols < 1 or args.thumb_height < 16:
        raise CLIError('--num and --cols must be >= 1, --thumb-height >= 16')
    # Without a twin directory the night half is made as coco_to_night makes it.
    backend = None if args.night_img_dir else build_backend(
        'isp', seed=args.seed, preset=args.preset)
    if not osp.isfile(args.ann):
        raise CLIError(f'{args.ann}: annotation file not found')
    try:
        with open(args.ann) as f:
            data = json.load(f)
        images = {im['id']: im for im in data['images']}
        anns = data.get('annotations', [])
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise CLIError(f'{args.ann}: not a COCO annotation file ({e!r})')
    by_img = {}
    for a in anns:
        if a.get('num_keypoints', 1) > 0 and 'keypoints' in a:
            by_img.setdefault(a['image_id'], []).append(a)
    if args.ids:
        bad = [i for i in args.ids if i not in images]
        if bad:
            raise CLIError(f'{args.ann}: no image with id {bad[0]}')
        ids = list(args.ids)
    else:
        ids = [i for i in images if i in by_img][:args.num]
    if not ids:
        raise CLIError(f'{args.ann}: no image has keypoint annotations')
    skeleton = []
    for c in data.get('categories', []):
        if c.get('id') == 1:
            skeleton = c.get('skeleton', [])
    pairs = []
    for i in tqdm(ids, desc='show_night_pairs', unit='pair', file=sys.stderr):
        im = images[i]
        day = _read(osp.join(args.img_dir, im['file_name']), 'day')
        if args.night_img_dir:
            night = _read(osp.join(args.night_img_dir, im['file_name']), 'night')
            if night.shape != day.shape:
                raise CLIError(
                    f'{osp.join(args.night_img_dir, im["file_name"])}: night '
                    f'image is {night.shape[1]}x{night.shape[0]}, its day '
                    f'image {day.shape[1]}x{day.shape[0]}')
        else:
            night, _ = backend(day, i)
        s = args.thumb_height / day.shape[0]
        size = (max(1, round(day.shape[1] * s)), args.thumb_height)
        cell = [draw_keypoints(cv2.resize(x, size, interpolation=cv2.INTER_AREA),
                               by_img.get(i, []), skeleton, s)
                for x in (day, night)]
        pairs.append(tuple(cell))
    grid = make_grid(pairs, args.cols, args.thumb_height)
    ok, buf = cv2.imencode('.png', grid)
    if not ok:
        raise CLIError(f'{args.out}: PNG encoding failed')
    atomic_write_bytes(args.out, buf.tobytes())
    print(f'show_night_pairs: {len(pairs)} pair(s) -> {args.out} '
          f'({grid.shape[1]}x{grid.shape[0]})')
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
