"""Classification scores from labels and predictions: pure numpy.

The one core behind :class:`lowlight_mm.action.metrics.PerClassAccMetric`,
``threshold_sweep.py`` and ``compare_pipelines.py``, so a number means the
same thing wherever it is printed.
"""
import math
from typing import Dict, Optional, Sequence

import numpy as np

__all__ = ['confusion_matrix', 'row_normalise', 'classification_report', 'json_safe']


def confusion_matrix(labels, preds, num_classes: int) -> np.ndarray:
    """Counts of (true class, predicted class).

    Args:
        labels (array-like): (N,) true classes in ``[0, num_classes)``.
        preds (array-like): (N,) predicted classes in ``[0, num_classes)``.
        num_classes (int): K.

    Returns:
        np.ndarray: (K, K) int64; row ``i`` column ``j`` counts clips of
        class ``i`` predicted as ``j``.
    """
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    preds = np.asarray(preds, dtype=np.int64).reshape(-1)
    if labels.shape != preds.shape:
        raise ValueError(f'labels {labels.shape} and preds {preds.shape} differ in length')
    for name, v in (('labels', labels), ('preds', preds)):
        if v.size and (v.min() < 0 or v.max() >= num_classes):
            raise ValueError(f'{name} must lie in [0, {num_classes}), got '
                             f'[{v.min()}, {v.max()}]')
    return np.bincount(labels * num_classes + preds,
                       minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def row_normalise(matrix) -> np.ndarray:
    """Each row as percent of its sum; a row with no clips stays 0.

    Args:
        matrix (array-like): (K, K) counts.

    Returns:
        np.ndarray: (K, K) float64 percentages.
    """
    m = np.asarray(matrix, dtype=np.float64)
    s = m.sum(axis=1, keepdims=True)
    return np.divide(100.0 * m, s, out=np.zeros_like(m), where=s > 0)


def classification_report(labels, preds, num_classes: int,
                          class_names: Optional[Sequence[str]] = None) -> Dict:
    """Top-1, mean class accuracy, per-class accuracy and the confusion matrix.

    Args:
        labels (array-like): (N,) true classes.
        preds (array-like): (N,) predicted classes.
        num_classes (int): K.
        class_names (Sequence[str], optional): K names; default '0'..'K-1'.

    Returns:
        dict: ``top1`` (fraction of clips right), ``mean_class`` (mean over
        the classes that have clips of their recall), ``per_class``
        ({name: recall, NaN for a class without clips}), ``support`` ({name:
        clips}), ``confusion`` ((K, K) int64 counts, rows true), ``classes``
        (the names), ``num_clips``.
    """
    names = [str(i) for i in range(num_classes)] if class_names is None else [
        str(n) for n in class_names]
    if len(names) != num_classes:
        raise ValueError(f'{len(names)} class names for {num_classes} classes')
    cm = confusion_matrix(labels, preds, num_classes)
    support = cm.sum(axis=1)
    recall = np.divide(np.diag(cm).astype(np.float64), support,
                       out=np.full(num_classes, np.nan), where=support > 0)
    n = int(cm.sum())
    return dict(top1=float(np.trace(cm) / n) if n else float('nan'),
                mean_class=float(np.nanmean(recall)) if (support > 0).any() else float('nan'),
                per_class=dict(zip(names, recall.tolist())),
                support=dict(zip(names, support.tolist())),
                confusion=cm, classes=names, num_clips=n)


def json_safe(obj):
    """``obj`` with plain JSON values: NaN/inf -> None, numpy -> Python, others dropped.

    Dict entries whose value is not a JSON type (tensors, objects) are left out.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()
                if v is None or isinstance(v, (dict, list, tuple, str, int, float, np.generic,
                                               np.ndarray))}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
