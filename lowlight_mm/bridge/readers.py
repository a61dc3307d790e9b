"""One entry for every pose file the bridge reads: :func:`read_poses`.

The readers themselves live in :mod:`.alphapose_reader` and
:mod:`.mmpose_reader`; both return a :class:`~.detections.Detections`.
"""
import os.path as osp

from .alphapose_reader import alphapose_from_data, read_alphapose
from .detections import Detections
from .parsing import load_json
from .mmpose_reader import looks_like_mmpose, mmpose_from_json_data, read_mmpose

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
    if looks_like_mmpose(data):
        return mmpose_from_json_data(p, data, kwargs.get('frame_map'),
                                     kwargs.get('frame_base', 0), kwargs.get('layout'))
    return alphapose_from_data(p, data, kwargs.get('frame_map'), kwargs.get('frame_base', 0),
                               kwargs.get('layout'))
