"""Otsu's threshold on the keypoint-score histogram.

The threshold maximises the between-class variance w1 * w2 * (mu1 - mu2)^2
over every split of the histogram. As in ``skimage.filters.threshold_otsu``,
the lower class is the bins up to and including the threshold's bin and the
threshold is that bin's centre, so both give the same value on the same bins.
"""
from __future__ import annotations

import numpy as np

from .common import DEFAULT_BINS, Histogram, ThresholdResult, hist_from, otsu_split
from .mixtures import bimodality

__all__ = ['otsu_split', 'fit_otsu']


def fit_otsu(scores, bins=DEFAULT_BINS, value_range=(0.0, 1.0), nan_policy='raise',
             check_bimodal=True):
    """Otsu's threshold of the scores.

    Args:
        scores (array-like | Histogram): (N,) scores (any shape, flattened),
            or a ready :class:`~.common.Histogram`.
        bins (int): histogram bins over ``value_range``.
        value_range (tuple[float, float] | None): the binned range.
        nan_policy (str): 'raise' or 'omit' NaN/inf scores.
        check_bimodal (bool): compute ``bimodal`` with the Gaussian-mixture
            criterion (on the histogram merged to 256 bins, so it costs a few
            milliseconds); False leaves it False and skips the fit.

    Returns:
        ThresholdResult: with the two classes' ``weights``, ``means`` and
        ``stds`` as ``params``. All-identical scores give that value as the
        threshold (``message`` says why).
    """
    hist, _ = hist_from(scores, bins, value_range, nan_policy)
    return _otsu_on_hist(hist, check_bimodal)


def _otsu_on_hist(hist: Histogram, check_bimodal: bool) -> ThresholdResult:
    centers = hist.centers
    if hist.lo == hist.hi:
        return ThresholdResult(
            threshold=float(hist.lo), method='otsu',
            params=dict(weights=[1.0, 0.0], means=[float(hist.lo)] * 2, stds=[0.0, 0.0]),
            log_likelihood=None, converged=True, n=hist.n, bimodal=False,
            diagnostics=dict(n_bins=int(hist.counts.size), binned=True),
            message=f'all {hist.n} scores equal {hist.lo:.6g}; the threshold is that value')
    k, between = otsu_split(hist.counts, centers)
    if k < 0:  # distinct values inside one bin: the split is that bin
        nz = int(np.flatnonzero(hist.counts)[0])
        return ThresholdResult(
            threshold=float(centers[nz]), method='otsu',
            params=dict(weights=[1.0, 0.0], means=[float(centers[nz])] * 2, stds=[0.0, 0.0]),
            log_likelihood=None, converged=True, n=hist.n, bimodal=False,
            diagnostics=dict(n_bins=int(hist.counts.size), binned=True),
            message=f'all {hist.n} scores fall into one bin of width {hist.width:.3g}')
    c, v = hist.counts, centers
    n = c.sum()
    params = dict(weights=[], means=[], stds=[])
    for sl in (slice(0, k + 1), slice(k + 1, None)):
        w = c[sl].sum()
        mu = (c[sl] * v[sl]).sum() / w
        sd = np.sqrt(max((c[sl] * (v[sl] - mu) ** 2).sum() / w, 0.0))
        params['weights'].append(float(w / n))
        params['means'].append(float(mu))
        params['stds'].append(float(sd))
    mu_all = (c * v).sum() / n
    var_all = (c * (v - mu_all) ** 2).sum() / n
    diagnostics = dict(n_bins=int(c.size), binned=True,
                       separability=float(between[k] / var_all) if var_all > 0 else 1.0)
    bimodal = False
    if check_bimodal:
        factor = max(1, c.size // 256)
        coarse = hist.coarsen(factor) if c.size % factor == 0 else hist
        bim = bimodality(coarse)
        bimodal = bim['bimodal']
        diagnostics.update(ashman_d=bim['ashman_d'], delta_bic=bim['delta_bic'])
    return ThresholdResult(threshold=float(v[k]), method='otsu', params=params,
                           log_likelihood=None, converged=True, n=hist.n,
                           bimodal=bool(bimodal), diagnostics=diagnostics)
