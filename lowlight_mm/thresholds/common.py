"""Shared pieces of the threshold fitters: input checks, the histogram, the result.

Every fitter works on a fine histogram of the scores (by default 4096 bins on
[0, 1]), so its cost after one pass over the data does not depend on the
number of scores. With bins 1/4096 wide the binning moves a threshold by far
less than 1e-3 (``tests/thresholds`` and ``benchmarks/bench_thresholds.py``
measure it).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..utils.cli import InputError

__all__ = ['DEFAULT_BINS', 'ThresholdError', 'EmptyScoresError',
           'DegenerateDistributionError', 'NonFiniteScoresError',
           'ThresholdResult', 'prepare_scores', 'histogram', 'Histogram', 'otsu_split']

#: A power of two, so that ``score * bins`` is exact in float32 and float64.
DEFAULT_BINS = 4096


class ThresholdError(InputError):
    """Base class of the errors of :mod:`lowlight_mm.thresholds`.

    An :class:`~lowlight_mm.utils.cli.InputError` (so a ``ValueError``):
    tools report it as one line and exit code 2.
    """


class EmptyScoresError(ThresholdError):
    """There are no scores to fit."""


class NonFiniteScoresError(ThresholdError):
    """Some scores are NaN or infinite and ``nan_policy='raise'``."""


class DegenerateDistributionError(ThresholdError):
    """The scores cannot support a two-component mixture (the cause is named)."""


@dataclasses.dataclass
class ThresholdResult:
    """A fitted threshold and what it was fitted from.

    Attributes:
        threshold (float): the threshold T; NaN when the method found none
            (see ``message``).
        method (str): 'otsu', 'gmm' or 'wmm'.
        params (dict): the fitted parameters. GMM: ``weights``, ``means``,
            ``stds``; WMM: ``weights``, ``scales`` (alpha), ``shapes`` (beta);
            Otsu: the two class ``weights``, ``means``, ``stds``. Each is a
            list of two floats, the low component first.
        log_likelihood (float | None): the log-likelihood of the fitted
            mixture (over the histogram, see :mod:`.mixtures`); None for Otsu.
        converged (bool): whether the fit met its tolerance (always True for
            Otsu, which is exact on its bins).
        n (int): the number of scores fitted.
        bimodal (bool): whether the scores are bimodal: a 2-component Gaussian
            mixture has a lower BIC than the best unimodal Beta distribution
            on the occupied range *and* Ashman's D of the two Gaussians
            exceeds 2 (see
            :func:`~.mixtures.bimodality`). It is a property of the data,
            judged the same way for every method.
        diagnostics (dict): supporting numbers (``ashman_d``, ``delta_bic``
            = BIC(unimodal Beta) - BIC(2 Gaussians), ``n_bins``, ``binned``, ``iterations``,
            ``n_zero_omitted``, ...).
        message (str): why ``threshold`` is NaN, or ''.
    """

    threshold: float
    method: str
    params: Dict[str, Any]
    log_likelihood: Optional[float]
    converged: bool
    n: int
    bimodal: bool
    diagnostics: Dict[str, Any] = dataclasses.field(default_factory=dict)
    message: str = ''

    @property
    def found(self) -> bool:
        """Whether a threshold was found (``threshold`` is finite)."""
        return math.isfinite(self.threshold)

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready dict (NaN thresholds become None)."""
        d = dataclasses.asdict(self)
        d['threshold'] = self.threshold if self.found else None
        return _jsonable(d)

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> 'ThresholdResult':
        """The inverse of :meth:`to_dict`."""
        d = dict(d)
        d['threshold'] = float('nan') if d.get('threshold') is None else float(d['threshold'])
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def prepare_scores(scores, nan_policy='raise', value_range=(0.0, 1.0)):
    """Flatten and check scores.

    Args:
        scores (array-like): any shape; flattened.
        nan_policy (str): 'raise' (an error that counts the NaN/inf values)
            or 'omit' (drop them).
        value_range (tuple[float, float] | None): the allowed range; None
            allows any finite value.

    Returns:
        np.ndarray: (N,) float32 or float64 (float64 for other input dtypes).

    Raises:
        EmptyScoresError: no scores (before or after omitting NaN/inf).
        NonFiniteScoresError: NaN/inf present and ``nan_policy='raise'``.
        ThresholdError: scores outside ``value_range`` or a bad policy.
    """
    if nan_policy not in ('raise', 'omit'):
        raise ThresholdError(f"nan_policy must be 'raise' or 'omit', got {nan_policy!r}")
    x = np.asarray(scores)
    if x.dtype.kind not in 'fiub':
        raise ThresholdError(f'scores must be numeric, got dtype {x.dtype}')
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    x = x.reshape(-1)
    if x.size == 0:
        raise EmptyScoresError('no scores to fit a threshold to (the input is empty)')
    lo, hi = x.min(), x.max()  # NaN propagates, so this also detects NaN/inf
    if not (np.isfinite(lo) and np.isfinite(hi)):
        bad = ~np.isfinite(x)
        n_nan = int(np.count_nonzero(np.isnan(x)))
        n_inf = int(np.count_nonzero(bad)) - n_nan
        if nan_policy == 'raise':
            raise NonFiniteScoresError(
                f'{n_nan} NaN and {n_inf} inf value(s) among {x.size} scores; '
                "pass nan_policy='omit' to drop them")
        x = x[~bad]
        if x.size == 0:
            raise EmptyScoresError(f'all {bad.size} scores are NaN/inf')
        lo, hi = x.min(), x.max()
    if value_range is not None and (lo < value_range[0] or hi > value_range[1]):
        n_out = int(np.count_nonzero((x < value_range[0]) | (x > value_range[1])))
        raise ThresholdError(
            f'{n_out} score(s) lie outside [{value_range[0]}, {value_range[1]}] '
            f'(min {float(lo):.6g}, max {float(hi):.6g}); confidences are expected '
            'in this range (pass value_range=None to use the data range)')
    return x


@dataclasses.dataclass
class Histogram:
    """Counts of scores on equal bins.

    Attributes:
        counts (np.ndarray): (B,) float64 counts.
        edges (np.ndarray): (B + 1,) bin edges.
        n (int): the number of scores (``counts.sum()``).
        lo (float): the smallest score.
        hi (float): the largest score.
    """

    counts: np.ndarray
    edges: np.ndarray
    n: int
    lo: float
    hi: float

    @property
    def centers(self) -> np.ndarray:
        """(B,) bin centres."""
        return 0.5 * (self.edges[:-1] + self.edges[1:])

    @property
    def width(self) -> float:
        return float(self.edges[1] - self.edges[0])

    def coarsen(self, factor: int) -> 'Histogram':
        """Merge each ``factor`` adjacent bins (B must be divisible by it)."""
        b = self.counts.size
        if b % factor:
            raise ValueError(f'{b} bins cannot be merged by {factor}')
        return Histogram(self.counts.reshape(-1, factor).sum(1), self.edges[::factor],
                         self.n, self.lo, self.hi)


def histogram(x, bins=DEFAULT_BINS, value_range=(0.0, 1.0)) -> Histogram:
    """Bin checked scores (see :func:`prepare_scores`) on equal bins.

    Faster than :func:`numpy.histogram` (one multiply and a bincount); a score
    equal to the upper edge goes to the last bin, as in numpy.

    Args:
        x (np.ndarray): (N,) finite scores.
        bins (int): the number of bins.
        value_range (tuple[float, float] | None): the binned range; None uses
            [min, max] of the data.

    Returns:
        Histogram: the counts.
    """
    bins = int(bins)
    if bins < 2:
        raise ThresholdError(f'bins must be >= 2, got {bins}')
    lo, hi = float(x.min()), float(x.max())
    a, b = (lo, hi) if value_range is None else (float(value_range[0]), float(value_range[1]))
    if b <= a:  # all scores equal and no range given
        b = a + 1.0
    if a == 0.0 and b == 1.0:
        idx = (x * x.dtype.type(bins)).astype(np.intp)
    else:
        idx = ((x - x.dtype.type(a)) * x.dtype.type(bins / (b - a))).astype(np.intp)
    # Checked scores give 0 <= idx <= bins (idx == bins for the upper edge), so
    # the overflow bin is folded back instead of a clip pass over every score.
    try:
        counts = np.bincount(idx, minlength=bins + 1)
    except ValueError:  # negative indices: scores below the range
        counts = None
    if counts is None or counts.size > bins + 1:
        counts = np.bincount(np.clip(idx, 0, bins - 1), minlength=bins)
    else:
        counts[bins - 1] += counts[bins]
        counts = counts[:bins]
    counts = counts.astype(np.float64)
    edges = np.linspace(a, b, bins + 1)
    return Histogram(counts, edges, int(x.size), lo, hi)


def hist_from(scores_or_hist, bins, value_range,
              nan_policy) -> Tuple[Histogram, Optional[np.ndarray]]:
    """Accept raw scores or a ready :class:`Histogram`; return (hist, raw or None)."""
    if isinstance(scores_or_hist, Histogram):
        return scores_or_hist, None
    x = prepare_scores(scores_or_hist, nan_policy=nan_policy, value_range=value_range)
    return histogram(x, bins=bins, value_range=value_range), x


def otsu_split(counts, centers):
    """The Otsu split of a histogram.

    Args:
        counts (np.ndarray): (B,) non-negative bin counts.
        centers (np.ndarray): (B,) increasing bin centres.

    Returns:
        tuple[int, np.ndarray]: the index k of the last bin of the lower class
        (the threshold is ``centers[k]``), and the (B - 1,) between-class
        variance of every split (NaN where one class would be empty), in
        units of ``centers`` squared and normalised by the total count.
    """
    c = np.asarray(counts, dtype=np.float64)
    v = np.asarray(centers, dtype=np.float64)
    between = np.full(max(c.size - 1, 0), np.nan)
    nz = np.flatnonzero(c > 0)
    if nz.size < 2:
        return -1, between
    # Splits inside [first, last] non-empty bin only, computed in the same
    # order of operations as skimage so that ties on plateaus (empty bins
    # between the classes) resolve to the same bin.
    a, b = nz[0], nz[-1] + 1
    ct, vt = c[a:b], v[a:b]
    w1 = np.cumsum(ct)
    w2 = np.cumsum(ct[::-1])[::-1]
    mean1 = np.cumsum(ct * vt) / w1
    mean2 = (np.cumsum((ct * vt)[::-1]) / w2[::-1])[::-1]
    var12 = w1[:-1] * w2[1:] * (mean1[:-1] - mean2[1:]) ** 2
    between[a:b - 1] = var12 / (c.sum() ** 2)
    return int(a + np.argmax(var12)), between
