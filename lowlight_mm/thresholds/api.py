"""The one entry, :func:`fit_threshold`, and the ``thresholds.json`` file.

``thresholds.json`` (written by ``tools/analysis/fit_threshold.py``, read by
``KeypointScoreFilter(threshold=dict(file=..., method=...))``)::

    {"format": "lowlight_mm.thresholds/1",
     "inputs": ["ann.pkl", ...], "n_scores": 2973623, "n_videos": 2630,
     "results": {"otsu": {ThresholdResult.to_dict()}, "gmm": {...}, ...}}
"""
from __future__ import annotations

import json
import math
import time
from typing import Dict, Iterable, Optional, Sequence

from ..fileio import atomic_write_text
from ..utils.json_files import read_json
from .common import ThresholdError, ThresholdResult
from .mixtures import fit_gmm, fit_wmm
from .otsu import fit_otsu

__all__ = ['METHODS', 'fit_threshold', 'fit_methods', 'results_table', 'save_thresholds',
           'load_thresholds', 'load_threshold', 'THRESHOLDS_FORMAT']

#: method name -> fitter; each takes (scores, **options) -> ThresholdResult.
METHODS = dict(otsu=fit_otsu, gmm=fit_gmm, wmm=fit_wmm)
THRESHOLDS_FORMAT = 'lowlight_mm.thresholds/1'


def fit_threshold(scores, method='otsu', **options) -> ThresholdResult:
    """Fit a keypoint-confidence threshold.

    Args:
        scores (array-like): (N,) confidences in [0, 1] (any shape; flattened).
        method (str): 'otsu' (:func:`~.otsu.fit_otsu`), 'gmm'
            (:func:`~.mixtures.fit_gmm`) or 'wmm' (:func:`~.mixtures.fit_wmm`).
        **options: passed to the method's fitter (``bins``, ``nan_policy``,
            ``binned``, ``tol``, ...).

    Returns:
        ThresholdResult: the threshold and the fit.
    """
    try:
        fitter = METHODS[method]
    except KeyError:
        raise ThresholdError(f'unknown threshold method {method!r}; expected one of '
                             f'{sorted(METHODS)}') from None
    return fitter(scores, **options)


def fit_methods(scores, methods: Sequence[str], **options) -> Dict[str, ThresholdResult]:
    """method -> :func:`fit_threshold` of ``scores``, each fit's time in its
    ``diagnostics['seconds']``."""
    results = {}
    for m in methods:
        t0 = time.perf_counter()
        results[m] = fit_threshold(scores, m, **options)
        results[m].diagnostics['seconds'] = round(time.perf_counter() - t0, 4)
    return results


def _params_text(r):
    p = r.params
    if r.method == 'wmm':
        parts = ('w', 'weights'), ('alpha', 'scales'), ('beta', 'shapes')
    else:
        parts = ('w', 'weights'), ('mu', 'means'), ('sd', 'stds')
    return '  '.join(f'{k}=({p[key][0]:.4f}, {p[key][1]:.4f})' for k, key in parts)


def results_table(results: Dict[str, ThresholdResult]) -> str:
    """The table ``fit_threshold.py`` prints: a header, then one row per method
    (and a ``note:`` line under a fit with a message)."""
    rows = [f"{'method':<6} {'threshold':>9} {'bimodal':>7} {'converged':>9} "
            f"{'log-lik':>14}  parameters (low, high)"]
    for m, r in results.items():
        t = f'{r.threshold:.4f}' if r.found else 'none'
        ll = '-' if r.log_likelihood is None else f'{r.log_likelihood:.6g}'
        rows.append(f'{m:<6} {t:>9} {str(r.bimodal):>7} {str(r.converged):>9} '
                    f'{ll:>14}  {_params_text(r)}')
        if r.message:
            rows.append(f'       note: {r.message}')
    return '\n'.join(rows)


def save_thresholds(path, results: Dict[str, ThresholdResult], inputs: Iterable[str] = (),
                    n_videos: Optional[int] = None) -> None:
    """Write results to ``path`` atomically (a temporary file, then a rename).

    Args:
        path (str): the JSON file.
        results (dict[str, ThresholdResult]): method -> result.
        inputs (Iterable[str]): the score files fitted.
        n_videos (int | None): the number of videos the scores came from.
    """
    n = {r.n for r in results.values()}
    doc = dict(format=THRESHOLDS_FORMAT, inputs=[str(p) for p in inputs],
               n_scores=max(n) if n else 0, n_videos=n_videos,
               results={m: r.to_dict() for m, r in results.items()})
    atomic_write_text(path, json.dumps(doc, indent=2, allow_nan=False) + '\n')


def load_thresholds(path) -> Dict[str, ThresholdResult]:
    """Read a ``thresholds.json``; returns method -> :class:`ThresholdResult`."""
    doc = read_json(path, ThresholdError, missing='no such thresholds file')
    if not isinstance(doc, dict) or doc.get('format') != THRESHOLDS_FORMAT:
        raise ThresholdError(f'{path}: expected a thresholds file with format '
                             f'{THRESHOLDS_FORMAT!r}, got format '
                             f'{doc.get("format") if isinstance(doc, dict) else None!r}')
    out = {}
    for m, d in doc.get('results', {}).items():
        try:
            out[m] = ThresholdResult.from_dict(d)
        except TypeError as e:
            raise ThresholdError(f'{path}: results[{m!r}] is not a threshold result ({e})') \
                from None
    return out


def load_threshold(path, method='otsu') -> float:
    """The threshold of one method from a ``thresholds.json``.

    Raises:
        ThresholdError: the file lacks the method, or its fit found no threshold.
    """
    results = load_thresholds(path)
    if method not in results:
        raise ThresholdError(f'{path}: no {method!r} threshold (it has {sorted(results)})')
    t = results[method].threshold
    if not math.isfinite(t):
        raise ThresholdError(f'{path}: the {method!r} fit found no threshold '
                             f'({results[method].message or "no value"})')
    return float(t)
