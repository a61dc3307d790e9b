"""Keypoint layouts that AlphaPose and MMPose emit, and their mapping to COCO-17.

MMAction2's ST-GCN configs use ``graph_cfg=dict(layout='coco')``, that is the
17 COCO body joints in COCO order. Every layout below holds those 17 joints,
either as its first 17 entries (Halpe-26, Halpe-136, COCO-WholeBody-133) or
permuted (OpenPose-18, which AlphaPose's ``--format cmu``/``open`` writes and
which adds a synthetic neck). The COCO-17 joint names are
:data:`~lowlight_mm.utils.coco_skeleton.COCO_KEYPOINTS`. Pure numpy; no torch.
"""
from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np

from ..utils.coco_skeleton import COCO_KEYPOINTS

__all__ = ['HALPE26_EXTRA_NAMES', 'OPENPOSE18_NAMES',
           'COCO17_SIGMAS', 'KeypointLayout', 'LAYOUTS', 'get_layout',
           'layout_for_count', 'supported_layouts_text', 'to_coco17',
           'coco17_to_openpose18']

# Halpe-26 = COCO-17, then these (AlphaPose docs/output.md, "Halpe 26").
HALPE26_EXTRA_NAMES: Tuple[str, ...] = (
    'head', 'neck', 'hip', 'left_big_toe', 'right_big_toe',
    'left_small_toe', 'right_small_toe', 'left_heel', 'right_heel')

# OpenPose COCO-18 order, as AlphaPose's write_json(form='cmu'|'open') builds
# it from COCO-17 with indexarr=[0,51,18,24,30,15,21,27,36,42,48,33,39,45,6,3,12,9]
# (flat offsets; 51 is the appended neck = mean of the two shoulders).
OPENPOSE18_NAMES: Tuple[str, ...] = (
    'nose', 'neck', 'right_shoulder', 'right_elbow', 'right_wrist',
    'left_shoulder', 'left_elbow', 'left_wrist', 'right_hip', 'right_knee',
    'right_ankle', 'left_hip', 'left_knee', 'left_ankle', 'right_eye',
    'left_eye', 'right_ear', 'left_ear')

# Per-joint OKS sigmas of the COCO keypoint benchmark (pycocotools), in float32.
COCO17_SIGMAS = np.array([
    .26, .25, .25, .35, .35, .79, .79, .72, .72, .62, .62, 1.07, 1.07, .87,
    .87, .89, .89], dtype=np.float32) / 10.0


@dataclass(frozen=True)
class KeypointLayout:
    """A keypoint layout and where its COCO-17 joints are.

    Attributes:
        name (str): Short name, e.g. ``'halpe26'``.
        num_keypoints (int): K, the number of keypoints per person.
        coco17_index (tuple[int]): For each COCO-17 joint, its index in this
            layout, so ``kpts[..., coco17_index, :]`` is in COCO-17 order.
        description (str): Where the layout comes from.
    """
    name: str
    num_keypoints: int
    coco17_index: Tuple[int, ...]
    description: str


def _first17(name, k, description):
    return KeypointLayout(name, k, tuple(range(17)), description)


_OP18_TO_COCO = tuple(OPENPOSE18_NAMES.index(n) for n in COCO_KEYPOINTS)

LAYOUTS: Dict[str, KeypointLayout] = {
    'coco17': _first17('coco17', 17, 'COCO-17 body keypoints'),
    'openpose18': KeypointLayout(
        'openpose18', 18, _OP18_TO_COCO,
        'OpenPose COCO-18 (AlphaPose --format cmu/open), with a synthetic neck'),
    'halpe26': _first17('halpe26', 26, 'Halpe-26: COCO-17, head, neck, hip, '
                        'big toes, small toes, heels'),
    'coco_wholebody133': _first17('coco_wholebody133', 133,
                                  'COCO-WholeBody: COCO-17, feet, face, hands'),
    'halpe136': _first17('halpe136', 136,
                         'Halpe-FullBody: Halpe-26, face, hands'),
}

_BY_COUNT = {lay.num_keypoints: lay for lay in LAYOUTS.values()}


def supported_layouts_text() -> str:
    """One line naming every supported keypoint count and its layout."""
    return ', '.join(f'{k} ({_BY_COUNT[k].name})' for k in sorted(_BY_COUNT))


def get_layout(name: str) -> KeypointLayout:
    """Look a layout up by name.

    Raises:
        ValueError: the name is unknown; the message lists the known names.
    """
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ValueError(f'unknown keypoint layout {name!r}; supported: '
                         f'{", ".join(LAYOUTS)}') from None


def layout_for_count(num_keypoints: int, where: str = '') -> KeypointLayout:
    """The layout with ``num_keypoints`` keypoints per person.

    Args:
        num_keypoints (int): K.
        where (str): Prefix for the error message (file and record).

    Raises:
        ValueError: K is none of the supported layouts; the message lists them.
    """
    lay = _BY_COUNT.get(int(num_keypoints))
    if lay is None:
        prefix = f'{where}: ' if where else ''
        raise ValueError(f'{prefix}{num_keypoints} keypoints per person is none '
                         f'of the supported layouts: {supported_layouts_text()}')
    return lay


def to_coco17(array: np.ndarray, layout: str, axis: int = -2) -> np.ndarray:
    """Take the COCO-17 joints, in COCO order, out of a keypoint array.

    Args:
        array (np.ndarray): Keypoints ``(..., K, C)`` (``axis=-2``) or scores
            ``(..., K)`` (``axis=-1``), K being the layout's keypoint count.
        layout (str): The array's layout name.
        axis (int): The keypoint axis.

    Returns:
        np.ndarray: The same shape with K replaced by 17, a new array.
    """
    lay = get_layout(layout)
    if array.shape[axis] != lay.num_keypoints:
        raise ValueError(f'array of shape {array.shape} does not hold '
                         f'{lay.num_keypoints} {layout} keypoints on axis {axis}')
    if lay.coco17_index == tuple(range(17)):
        sl = [slice(None)] * array.ndim
        sl[axis] = slice(0, 17)
        return np.ascontiguousarray(array[tuple(sl)])
    return np.take(array, lay.coco17_index, axis=axis)


def coco17_to_openpose18(array: np.ndarray) -> np.ndarray:
    """COCO-17 to OpenPose-18 exactly as AlphaPose's ``--format cmu`` does it.

    The neck is the mean of the two shoulders, in every channel (x, y and
    confidence), as AlphaPose's ``write_json`` computes it.

    Args:
        array (np.ndarray): ``(..., 17, C)`` COCO-17 keypoints.

    Returns:
        np.ndarray: ``(..., 18, C)`` in OpenPose-18 order.
    """
    if array.shape[-2] != 17:
        raise ValueError(f'expected (..., 17, C) COCO-17 keypoints, got {array.shape}')
    neck = (array[..., 5:6, :] + array[..., 6:7, :]) / 2
    ext = np.concatenate([array, neck], axis=-2)
    index = [COCO_KEYPOINTS.index(n) if n != 'neck' else 17 for n in OPENPOSE18_NAMES]
    return ext[..., index, :]
