"""lowlight_mm.evaluation: classification reports, confusion figures, significance, the sweep.

Pure numpy/scipy (matplotlib for figures, imported when drawing). The Runner
side of the threshold sweep lives in :mod:`.sweep` and imports mmengine only
when it evaluates. The model zoo's :mod:`.metafile` (metafile I/O and
entries), :mod:`.model_facts` (a config's and a checkpoint's facts),
:mod:`.model_zoo` (the rendered tables) and :mod:`.leaderboard` (stdlib only)
are imported on use.
"""
from .classification import classification_report, confusion_matrix, row_normalise

__all__ = ['classification_report', 'confusion_matrix', 'row_normalise']
