"""lowlight_mm.action: every MMAction2-side module (registered into ``mmaction.registry``).

* :class:`KeypointScoreFilter`: the keypoint-score filter in the skeleton
  pipeline (a thin adapter over :mod:`lowlight_mm.thresholds.filter`).
"""
from .transforms import KeypointScoreFilter

__all__ = ['KeypointScoreFilter']
