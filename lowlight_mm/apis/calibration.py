"""Calibration images for INT8: toy-world frames, day and night, with their people's boxes.

Static quantisation fixes each activation's range from a few inputs. The
models here run on the toy world, lit and dark, so the calibration set is
that world: images of :func:`lowlight_mm.datasets.toy.render_image` from a
world seed of its own (the zoo's val split is world 0; the default here is
world 1, so no evaluated image is seen), every other one darkened by the
night ISP (:func:`lowlight_mm.lowlight.isp.synthesize`, the ``default``
preset that ``coco_to_night.py`` uses for the night twin).
"""
from typing import List, Tuple

import numpy as np

from ..datasets.toy import render_image
from ..lowlight.isp import synthesize

__all__ = ['CALIB_SEED', 'toy_calibration_images']

CALIB_SEED = 1


def toy_calibration_images(num: int = 32, seed: int = CALIB_SEED,
                           night_every: int = 2) -> List[Tuple[np.ndarray, np.ndarray]]:
    """Toy-world images with the boxes of their people.

    Args:
        num (int): Images.
        seed (int): Toy world seed (not 0, the val split's).
        night_every (int): Every ``night_every``-th image goes through the
            night ISP (0: none).

    Returns:
        list[tuple]: ``(image (H, W, 3) uint8 BGR, boxes (n, 4) float32 xyxy)``,
        a box per drawn person that shows (its visible pixels' extent).
    """
    if num < 1:
        raise ValueError(f'num must be >= 1, got {num}')
    out = []
    for i in range(num):
        toy = render_image(seed, i)
        img = toy.image
        if night_every and i % night_every == night_every - 1:
            img, _ = synthesize(img, seed, 'calibration', i, channel_order='bgr')
            img = np.ascontiguousarray(img, np.uint8)
        boxes = []
        for p in toy.people:
            ys, xs = np.nonzero(p.mask)
            if len(xs):
                boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        out.append((img, np.asarray(boxes, np.float32).reshape(-1, 4)))
    return out
