"""lowlight_mm.action: every MMAction2-side module (registered into ``mmaction.registry``).

* :class:`KeypointScoreFilter` (TRANSFORMS): the keypoint-score filter in the
  skeleton pipeline (a thin adapter over :mod:`lowlight_mm.thresholds.filter`);
* :class:`ClassSubsetGCNHead` (MODELS): a GCN head answering among a subset of
  its classes (NTU-60 -> ARID-5);
* :class:`PerClassAccMetric` (METRICS) and :class:`ConfusionFigureHook`
  (HOOKS): per-class accuracy, the confusion matrix and its figure.

The classes are imported on first access, so that a pipeline lookup does not
import mmaction2's models.
"""
from ..utils.import_hooks import lazy_exports

_LAZY = {'KeypointScoreFilter': '.transforms', 'ClassSubsetGCNHead': '.heads',
         'PerClassAccMetric': '.metrics', 'ConfusionFigureHook': '.metrics'}

__all__ = list(_LAZY)


__getattr__ = lazy_exports(__name__, _LAZY)
