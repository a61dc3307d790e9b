"""What an extracted video's poses depend on: the models, the boxes and the settings.

A resumed ``extract_poses.py`` run compares the :func:`fingerprint` stored in
each video's done marker with its own (:mod:`lowlight_mm.jobs`), and
refuses to mix results made otherwise. Stdlib only.
"""
import os
import os.path as osp
from typing import Optional

from ..fileio import file_digest

__all__ = ['fingerprint']


def _file_sig(path: Optional[str]) -> Optional[dict]:
    if not path:
        return None
    p = osp.abspath(path)
    try:
        st = os.stat(p)
    except OSError:
        return dict(path=p)
    return dict(path=p, size=st.st_size, mtime=int(st.st_mtime))


def fingerprint(pose_config: str, pose_checkpoint: Optional[str],
                det_config: Optional[str] = None, det_checkpoint: Optional[str] = None,
                boxes: Optional[str] = None, **settings) -> dict:
    """What a result depends on: the model files, the boxes and the settings.

    Model files are identified by path, size and modification time; a boxes
    file by its SHA-1 (it is small, and regenerated boxes often keep the name).
    """
    return dict(pose_config=_file_sig(pose_config), pose_checkpoint=_file_sig(pose_checkpoint),
                det_config=_file_sig(det_config), det_checkpoint=_file_sig(det_checkpoint),
                boxes=dict(path=osp.abspath(boxes), sha1=file_digest(boxes, 'sha1')) if boxes else None,
                settings={k: settings[k] for k in sorted(settings)})
