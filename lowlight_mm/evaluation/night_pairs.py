"""Fig. 2 of the paper: a grid of day/night image pairs with their keypoints.

Each pair shows a day image and its night twin side by side, both with the
same annotated keypoints and skeleton, which shows that the twin keeps the
geometry. The night image is read from a twin directory (a converted twin)
or, without one, synthesised with the ISP backend and a seed, exactly as
``coco_to_night.py --seed`` would. :func:`night_pairs_figure` makes the grid
(``tools/analysis/show_night_pairs.py`` writes it as a PNG). numpy and cv2.
"""
import os.path as osp
import sys

import cv2
import numpy as np

from ..utils.cli import InputError
from ..utils.json_files import read_json

__all__ = ['draw_keypoints', 'make_grid', 'keypoint_images', 'night_pairs_figure']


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


def keypoint_images(ann, ids=None, num=6):
    """The images of a COCO keypoint file to show, with their annotations.

    Args:
        ann (str): the annotation file.
        ids (list[int], optional): image ids to show; default: the first
            ``num`` images with keypoints.
        num (int): how many, without ``ids``.

    Returns:
        tuple: ``(images, by_img, ids, skeleton)``: ``{id: image record}``,
        ``{id: [annotation with keypoints]}``, the ids to show and the person
        category's 1-based skeleton.

    Raises:
        InputError: no such file, not a COCO annotation file, an unknown id,
            or no image with keypoints.
    """
    data = read_json(ann, InputError, missing='annotation file not found')
    try:
        images = {im['id']: im for im in data['images']}
        anns = data.get('annotations', [])
    except (AttributeError, KeyError, TypeError) as e:
        raise InputError(f'{ann}: not a COCO annotation file ({e!r})')
    by_img = {}
    for a in anns:
        if a.get('num_keypoints', 1) > 0 and 'keypoints' in a:
            by_img.setdefault(a['image_id'], []).append(a)
    if ids:
        bad = [i for i in ids if i not in images]
        if bad:
            raise InputError(f'{ann}: no image with id {bad[0]}')
        ids = list(ids)
    else:
        ids = [i for i in images if i in by_img][:num]
    if not ids:
        raise InputError(f'{ann}: no image has keypoint annotations')
    skeleton = []
    for c in data.get('categories', []):
        if c.get('id') == 1:
            skeleton = c.get('skeleton', [])
    return images, by_img, ids, skeleton


def _read(path, what):
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f'{path}: cannot read the {what} image')
    return img


def night_pairs_figure(ann, img_dir, night_img_dir=None, num=6, ids=None, seed=0,
                       preset='default', cols=2, thumb_height=240, progress=True):
    """The Fig. 2 grid: day/night pairs of a COCO keypoint file's images.

    Args:
        ann (str): COCO keypoint annotation file.
        img_dir (str): the day images.
        night_img_dir (str, optional): their night twins (same file names);
            default: synthesised with the ISP backend, ``seed`` and ``preset``.
        num, ids: which images (see :func:`keypoint_images`).
        cols (int): pairs per row.
        thumb_height (int): the images' height in the grid.
        progress (bool): a progress bar on stderr.

    Returns:
        tuple[np.ndarray, int]: the (H, W, 3) uint8 BGR grid and its number
        of pairs.

    Raises:
        InputError: bad annotations, an unreadable image, or a twin of
            another size than its day image.
    """
    from tqdm import tqdm

    from ..lowlight.night_backends import build_backend
    # Without a twin directory the night half is made as coco_to_night makes it.
    backend = None if night_img_dir else build_backend('isp', seed=seed, preset=preset)
    images, by_img, ids, skeleton = keypoint_images(ann, ids, num)
    pairs = []
    for i in tqdm(ids, desc='show_night_pairs', unit='pair', file=sys.stderr,
                  disable=not progress):
        im = images[i]
        day = _read(osp.join(img_dir, im['file_name']), 'day')
        if night_img_dir:
            night = _read(osp.join(night_img_dir, im['file_name']), 'night')
            if night.shape != day.shape:
                raise InputError(
                    f'{osp.join(night_img_dir, im["file_name"])}: night '
                    f'image is {night.shape[1]}x{night.shape[0]}, its day '
                    f'image {day.shape[1]}x{day.shape[0]}')
        else:
            night, _ = backend(day, i)
        s = thumb_height / day.shape[0]
        size = (max(1, round(day.shape[1] * s)), thumb_height)
        pairs.append(tuple(draw_keypoints(cv2.resize(x, size, interpolation=cv2.INTER_AREA),
                                          by_img.get(i, []), skeleton, s)
                           for x in (day, night)))
    return make_grid(pairs, cols, thumb_height), len(pairs)
