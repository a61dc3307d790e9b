"""One entry for every pose file the bridge reads: :func:`read_poses`.

The readers themselves live in :mod:`.alphapose_reader` and
:mod:`.mmpose_reader`; both return a :class:`~.detections.Detections`.
"""
import os.path as osp

from .alphapose_reader import _alphapose_data, read_alphapose
from .detections import Detections
from .parsing import load_json
from .mmpose_reader import _looks_like_mmpose, _mmpose_json, read_mmpose

__all__ = ['read_poses', 'read_alphapose', 'read_mmpose']


def read_poses(path: str, fmt: str = 'auto', **kwargs) -> Detections:
    """Read a pose file of either tool.

    Args:
        path (str): A result file (or an MMPose per-image folder).
        fmt (str): ``'alphapose'``, ``'mmpose'`` or ``'auto'`` (``.pkl`` and
            folders are MMPose; JSON is told apart by its fields).
        **kwargs: Passed to the reader (``frame_map``, ``frame_base``, ``layout``).

    Returns:
        Detections: See :func:`read_alphapose` and :func:`read_mmpose`.
    """
    if fmt == 'alphapose':
        return read_alphapose(path, **kwargs)
    if fmt == 'mmpose':
        return read_mmpose(path, **kwargs)
    if fmt != 'auto':
        raise ValueError(f"fmt must be 'auto', 'alphapose' or 'mmpose', got {fmt!r}")
    p = str(path)
    if osp.isdir(p) or p.endswith(('.pkl', '.pickle')):
        return read_mmpose(p, **kwargs)
    data = load_json(p)
    if _looks_like_mmpose(data):
        return _mmpose_json(p, data, kwargs.get('frame_map'), kwargs.get('frame_base', 0),
                            kwargs.get('layout'))
    return _alphapose_data(p, data, kwargs.get('frame_map'), kwargs.get('frame_base', 0),
                           kwargs.get('layout'))
