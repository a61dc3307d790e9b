"""Two-component Gaussian (GMM) and Weibull (WMM) mixtures of keypoint scores.

Both are fitted by EM on a fine histogram: each bin centre is a sample
weighted by its count, so an iteration costs O(bins) instead of O(N) and
millions of scores fit in milliseconds. ``binned=False`` runs the same EM on
the raw scores (each weight 1); the two agree to far better than 1e-3 in the
threshold at the default 4096 bins (see the tests and the benchmark). The
reported log-likelihood is that of the scores with the density taken at each
score's bin centre (the exact one when ``binned=False``).

The initialisation is derived from the data, with no randomness: the scores
are split at their Otsu threshold and each side gives one component.

- **GMM:** T = (mu1 + mu2) / 2, the paper's rule.
- **WMM:** T is where the weighted densities cross,
  p1 f1(s) = (1 - p1) f2(s), searched between the two component modes only,
  so that a crossing in a tail is never returned. Without a crossing there,
  the threshold is NaN and ``message`` says so. The Weibull support is
  s > 0, so scores of exactly 0 are left out of the fit by default
  (``zeros='omit'``; their number is in ``diagnostics['n_zero_omitted']``).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize
from scipy.special import betaln, digamma
from scipy.special import gamma as gamma_fn

from .common import (DEFAULT_BINS, DegenerateDistributionError, Histogram, ThresholdError,
                     ThresholdResult, hist_from, histogram, otsu_split, prepare_scores)

__all__ = ['fit_gmm', 'fit_wmm', 'bimodality', 'gmm_component_pdfs',
           'weibull_component_pdfs', 'component_pdfs', 'weibull_logpdf',
           'weibull_mode']

_LOG_2PI = math.log(2.0 * math.pi)


# ---------------------------------------------------------------------------
# Shared: data as (x, w) pairs
# ---------------------------------------------------------------------------
def _samples(hist: Histogram, raw, binned: bool):
    """(x, w): bin centres with counts, or the raw scores with unit weights."""
    if binned or raw is None:
        keep = hist.counts > 0
        return hist.centers[keep], hist.counts[keep]
    x = np.asarray(raw, dtype=np.float64)
    return x, np.ones_like(x)


def _check_two_values(hist: Histogram, x, what='scores'):
    if hist.lo == hist.hi:
        raise DegenerateDistributionError(
            f'all {hist.n} {what} equal {hist.lo:.6g}; a two-component mixture '
            'needs at least two distinct values')
    if x.size < 2:
        raise DegenerateDistributionError(
            f'all {hist.n} {what} fall into one histogram bin of width '
            f'{hist.width:.3g}; use more bins or binned=False')


def _otsu_edge(hist: Histogram) -> float:
    """The upper edge of the histogram's Otsu low class: x >= it is the high side.

    Binned and raw fits both start from this split, so they start alike.
    """
    k, _ = otsu_split(hist.counts, hist.centers)
    if k < 0:  # distinct values inside one bin (raw fits only)
        return 0.5 * (hist.lo + hist.hi)
    return float(hist.edges[k + 1])


# ---------------------------------------------------------------------------
# Gaussian mixture
# ---------------------------------------------------------------------------
def _gauss_logpdf(x, mean, var):
    return -0.5 * (_LOG_2PI + np.log(var) + (x - mean) ** 2 / var)


def _run_em(logp, m_step, params, w, tol, max_iter, what):
    """The EM loop shared by both mixtures, on weighted samples.

    Args:
        logp (callable): params -> (K, S) log(weight_k * f_k(x_s)).
        m_step (callable): (params, rw (K, S) responsibilities times weights,
            nk (K,) their sums) -> new params.
        params (tuple): the initial parameters.
        w (np.ndarray): (S,) sample weights (counts).
        tol (float): stop when the log-likelihood changes by < tol * |LL|.
        max_iter (int): the most iterations.
        what (str): the component kind, for the error message.

    Returns:
        tuple: params, log-likelihood, converged, iterations.
    """
    n = w.sum()
    ll_old = -np.inf
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        lp = logp(params)
        lse = np.logaddexp.reduce(lp, axis=0)
        ll = float(w @ lse)
        if not math.isfinite(ll):
            raise DegenerateDistributionError(
                f'the {what} mixture gives some scores zero density; the scores do not '
                'support two components')
        rw = np.exp(lp - lse) * w
        nk = rw.sum(1)
        if np.any(nk <= 1e-9 * n):
            raise DegenerateDistributionError(
                f'a {what} component lost all its weight during EM; the scores do not '
                'support two components')
        params = m_step(params, rw, nk)
        if abs(ll - ll_old) <= tol * max(1.0, abs(ll)):
            converged = True
            break
        ll_old = ll
    ll = float(w @ np.logaddexp.reduce(logp(params), axis=0))
    return params, ll, converged, it


def _gmm_em(x, w, weights, means, variances, tol, max_iter, reg_covar):
    """EM for a K-component 1-D Gaussian mixture on weighted samples.

    Args:
        x (np.ndarray): (S,) sample positions.
        w (np.ndarray): (S,) sample weights (counts).
        weights, means, variances (np.ndarray): (K,) initial parameters.

    Returns:
        tuple: weights, means, variances (K,), log-likelihood, converged, iterations.
    """
    n = w.sum()

    def logp(params):
        weights, means, variances = params
        return np.log(weights)[:, None] + _gauss_logpdf(x[None], means[:, None],
                                                        variances[:, None])

    def m_step(params, rw, nk):
        means = (rw @ x) / nk
        variances = np.einsum('ks,ks->k', rw, (x[None] - means[:, None]) ** 2) / nk + reg_covar
        return nk / n, means, variances

    params, ll, converged, it = _run_em(logp, m_step, (weights, means, variances), w, tol,
                                        max_iter, 'Gaussian')
    return params + (ll, converged, it)


def _gmm_fit_xw(x, w, split, tol, max_iter, reg_covar):
    high = x >= split
    weights, means, variances = [], [], []
    for m in (~high, high):
        wm = w[m]
        mu = (wm @ x[m]) / wm.sum()
        weights.append(wm.sum() / w.sum())
        means.append(mu)
        variances.append((wm @ (x[m] - mu) ** 2) / wm.sum() + reg_covar)
    out = _gmm_em(x, w, np.array(weights), np.array(means), np.array(variances),
                  tol, max_iter, reg_covar)
    weights, means, variances = out[:3]
    order = np.argsort(means)
    return (weights[order], means[order], variances[order]) + out[3:]


def _beta_unimodal_ll(u, w):
    """The best log-likelihood of a unimodal Beta(a, b) on (u, w), u in (0, 1).

    Unimodal means not U-shaped: a >= 1 or b >= 1 (a < 1 and b < 1 has two
    modes, at 0 and 1). Both halves of that region are fitted with L-BFGS-B.
    """
    n = w.sum()
    slu, sl1u = w @ np.log(u), w @ np.log1p(-u)
    mu = (w @ u) / n
    var = max((w @ (u - mu) ** 2) / n, 1e-12)
    common = max(mu * (1 - mu) / var - 1.0, 1e-3)  # method of moments

    def nll(theta):
        a, b = np.exp(theta)
        ll = (a - 1) * slu + (b - 1) * sl1u - n * betaln(a, b)
        dab = digamma(a + b)
        ga = a * (slu - n * (digamma(a) - dab))
        gb = b * (sl1u - n * (digamma(b) - dab))
        return -ll / n, -np.array([ga, gb]) / n

    best = -np.inf
    big = math.log(1e5)
    for bounds in (((0.0, big), (math.log(1e-3), big)), ((math.log(1e-3), big), (0.0, big))):
        start = np.clip(np.log([max(mu * common, 1e-3), max((1 - mu) * common, 1e-3)]),
                        [b[0] for b in bounds], [b[1] for b in bounds])
        res = minimize(nll, start, jac=True, method='L-BFGS-B', bounds=bounds)
        best = max(best, -float(res.fun) * n)
    return best


def _bimodal_from_fit(hist, weights, means, variances, ll2):
    """The criterion on a GMM already fitted to ``hist``'s bins (ll2 = its LL)."""
    x, w = _samples(hist, None, True)
    nz = np.flatnonzero(hist.counts)
    # A four-parameter Beta: its support is the occupied bins, so a flat or
    # bell-shaped clump anywhere in [0, 1] is one mode. The Jacobian puts its
    # log-likelihood in score units, comparable to the mixture's.
    a, b = float(hist.edges[nz[0]]), float(hist.edges[nz[-1] + 1])
    n = w.sum()
    ll1 = _beta_unimodal_ll((x - a) / (b - a), w) - n * math.log(b - a)
    # BIC = k ln n - 2 LL with k = 4 (a Beta and its support) and 5 (two Gaussians).
    delta_bic = 2.0 * (ll2 - ll1) - math.log(n)
    ashman_d = math.sqrt(2.0) * abs(means[1] - means[0]) / math.sqrt(variances.sum())
    return dict(bimodal=bool(delta_bic > 0 and ashman_d > 2.0),
                ashman_d=float(ashman_d), delta_bic=float(delta_bic))


def bimodality(hist: Histogram, tol=1e-10, max_iter=500, reg_covar=1e-6):
    """The bimodality criterion of :class:`~.common.ThresholdResult`.

    Bimodal means both:

    - a 2-component Gaussian mixture has a lower BIC than the best *unimodal*
      Beta distribution on the occupied range (a >= 1 or b >= 1, so flat,
      bell, skewed and J-shaped scores all count as one mode):
      delta_bic = BIC_beta - BIC_gmm > 0;
    - Ashman's D = sqrt(2) |mu1 - mu2| / sqrt(s1^2 + s2^2) > 2: the two
      components are separated, not merely both needed to fit one skewed mode.

    Either alone misleads: two Gaussians out-fit one Gaussian on any skewed
    mode when there are millions of scores, and a uniform sample gives two
    Gaussians with D near 3.5. Both are judged on the histogram's bins.

    Args:
        hist (Histogram): the scores' histogram.

    Returns:
        dict: ``bimodal`` (bool), ``ashman_d``, ``delta_bic``.
    """
    x, w = _samples(hist, None, True)
    if hist.lo == hist.hi or x.size < 2:
        return dict(bimodal=False, ashman_d=0.0, delta_bic=float('-inf'))
    try:
        weights, means, variances, ll, _, _ = _gmm_fit_xw(x, w, _otsu_edge(hist), tol,
                                                          max_iter, reg_covar)
    except DegenerateDistributionError:
        return dict(bimodal=False, ashman_d=0.0, delta_bic=float('-inf'))
    return _bimodal_from_fit(hist, weights, means, variances, ll)


def fit_gmm(scores, bins=DEFAULT_BINS, value_range=(0.0, 1.0), nan_policy='raise',
            binned=True, tol=1e-10, max_iter=1000, reg_covar=1e-6):
    """Fit a 2-component Gaussian mixture; T = (mu1 + mu2) / 2.

    Args:
        scores (array-like | Histogram): (N,) scores, or a ready histogram
            (then ``binned`` must stay True).
        bins (int): histogram bins over ``value_range``.
        value_range (tuple[float, float] | None): the binned range.
        nan_policy (str): 'raise' or 'omit' NaN/inf scores.
        binned (bool): EM on the histogram (fast) or on the raw scores.
        tol (float): stop when the log-likelihood changes by less than
            ``tol * |LL|``.
        max_iter (int): the most EM iterations.
        reg_covar (float): added to each variance, as in scikit-learn.

    Returns:
        ThresholdResult: ``params`` = ``weights``, ``means``, ``stds`` (low
        component first).

    Raises:
        DegenerateDistributionError: all scores identical (or in one bin), or
            a component collapsed.
    """
    hist, raw = hist_from(scores, bins, value_range, nan_policy)
    x, w = _samples(hist, raw, binned)
    _check_two_values(hist, x)
    weights, means, variances, ll, converged, it = _gmm_fit_xw(
        x, w, _otsu_edge(hist), tol, max_iter, reg_covar)
    if binned:
        bim = _bimodal_from_fit(hist, weights, means, variances, ll)
    else:
        bim = bimodality(hist, reg_covar=reg_covar)  # judged on the bins, like the others
    stds = np.sqrt(variances)
    return ThresholdResult(
        threshold=float(0.5 * (means[0] + means[1])), method='gmm',
        params=dict(weights=weights.tolist(), means=means.tolist(), stds=stds.tolist()),
        log_likelihood=ll, converged=converged, n=hist.n, bimodal=bim['bimodal'],
        diagnostics=dict(n_bins=int(hist.counts.size), binned=bool(binned or raw is None),
                         iterations=it, ashman_d=bim['ashman_d'],
                         delta_bic=bim['delta_bic']))


# ---------------------------------------------------------------------------
# Weibull mixture
# ---------------------------------------------------------------------------
def weibull_logpdf(s, scale, shape):
    """log f(s; alpha=scale, beta=shape) of the Weibull density, s > 0.

    Args:
        s (np.ndarray): (...) positions.
        scale (float | np.ndarray): alpha, broadcast against ``s``.
        shape (float | np.ndarray): beta, broadcast against ``s``.
    """
    s = np.asarray(s, dtype=np.float64)
    with np.errstate(divide='ignore'):
        z = np.log(s) - np.log(scale)
    return np.log(shape) - np.log(scale) + (shape - 1.0) * z - np.exp(shape * z)


def weibull_mode(scale, shape):
    """The mode of a Weibull density (0 when shape <= 1)."""
    if shape <= 1.0:
        return 0.0
    return float(scale * ((shape - 1.0) / shape) ** (1.0 / shape))


def _weibull_mle(lx, w, shape, newton_steps, max_shape=1e3):
    """Weighted Weibull maximum likelihood by Newton on the shape equation.

    Args:
        lx (np.ndarray): (S,) log positions, shifted so that max(lx) = 0
            (x^beta then never overflows; the shape equation is shift-free).
        w (np.ndarray): (S,) weights.
        shape (float): the starting beta.
        newton_steps (int): Newton steps (a few suffice inside EM).
        max_shape (float): the cap on beta. The ML beta of a point mass is
            infinite; capped, a component on one value keeps a spread of
            about 1.3 alpha / max_shape (like scikit-learn's ``reg_covar``).

    Returns:
        tuple[float, float]: beta and log(alpha) in the shifted units.
    """
    wsum = w.sum()
    c = (w @ lx) / wsum
    with np.errstate(divide='ignore'):
        lw = np.log(w)  # log-space sums: w x^beta underflows for a far, steep component

    def moments(shape):
        t = shape * lx + lw
        top = t.max()
        e = np.exp(t - top)
        return top, e.sum(), e @ lx, e @ (lx * lx)

    for _ in range(newton_steps):
        _, b, a, d = moments(shape)
        h = a / b - 1.0 / shape - c
        dh = (d * b - a * a) / (b * b) + 1.0 / (shape * shape)
        new = shape - h / dh
        if not np.isfinite(new) or new <= 0:
            new = shape / 2.0  # h is increasing in beta; halve towards the root
        new = min(new, max_shape)
        done = abs(new - shape) <= 1e-13 * shape
        shape = new
        if done:
            break
    top, b, _, _ = moments(shape)
    log_scale = (top + math.log(b) - math.log(wsum)) / shape
    return float(shape), float(log_scale)


def _wmm_em(x, w, weights, log_scales, shapes, tol, max_iter, newton_steps, max_shape):
    """EM (with Newton M-steps) for a 2-component Weibull mixture on (x, w)."""
    shift = math.log(x.max())
    lx = np.log(x) - shift  # <= 0
    n = w.sum()

    def logp(params):
        weights, ls, shapes = params
        z = lx[None] - ls[:, None]
        # log f = log(beta) + beta z - exp(beta z) - log(x), z = log(x / alpha)
        return (np.log(weights)[:, None] + np.log(shapes)[:, None] + shapes[:, None] * z
                - np.exp(shapes[:, None] * z) - (lx[None] + shift))

    def m_step(params, rw, nk):
        _, ls, shapes = params
        ls, shapes = ls.copy(), shapes.copy()
        for k in range(2):
            shapes[k], ls[k] = _weibull_mle(lx, rw[k], shapes[k], newton_steps, max_shape)
        return nk / n, ls, shapes

    start = (np.asarray(weights, float), np.asarray(log_scales, float) - shift,
             np.asarray(shapes, float))
    (weights, ls, shapes), ll, converged, it = _run_em(logp, m_step, start, w, tol, max_iter,
                                                       'Weibull')
    return weights, ls + shift, shapes, ll, converged, it


def _weibull_init(x, w, split, max_shape):
    """Per-side Weibull fits at the Otsu split (a deterministic start)."""
    high = x >= split
    weights, log_scales, shapes = [], [], []
    for m in (~high, high):
        xm, wm = x[m], w[m]
        mu = (wm @ xm) / wm.sum()
        sd = math.sqrt(max((wm @ (xm - mu) ** 2) / wm.sum(), 1e-12))
        beta0 = float(np.clip(1.2 * mu / sd, 0.2, 200.0))  # beta ~ 1.2 / CV
        shift = math.log(xm.max())
        beta, ls = _weibull_mle(np.log(xm) - shift, wm, min(beta0, max_shape), 50,
                                max_shape)
        weights.append(wm.sum() / w.sum())
        log_scales.append(ls + shift)
        shapes.append(beta)
    return np.array(weights), np.array(log_scales), np.array(shapes)


def _weibull_mean(scale, shape):
    return scale * gamma_fn(1.0 + 1.0 / shape)


def _wmm_crossing(weights, scales, shapes, grid=2049):
    """Where p1 f1 = p2 f2 between the component modes, or (nan, reason)."""
    m1, m2 = weibull_mode(scales[0], shapes[0]), weibull_mode(scales[1], shapes[1])
    lo, hi = max(m1, 1e-12), min(m2, 1.0)
    if not lo < hi:
        return float('nan'), (f'no crossing: the component modes ({m1:.4g}, {m2:.4g}) '
                              'leave no interval inside [0, 1] between them')

    def d(s):  # log(p1 f1) - log(p2 f2); its sign change is the crossing
        with np.errstate(over='ignore', invalid='ignore'):
            v = (math.log(weights[0]) + weibull_logpdf(s, scales[0], shapes[0])
                 - math.log(weights[1]) - weibull_logpdf(s, scales[1], shapes[1]))
        # A density that underflows to 0 gives -inf/+inf; clipping keeps the
        # sign (all that the root search uses) and keeps brentq finite.
        return np.clip(v, -1e6, 1e6)

    s = np.linspace(lo, hi, grid)
    v = d(s)
    if np.any(v == 0):
        roots = list(s[v == 0])
    else:
        roots = []
    idx = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    for i in idx:
        roots.append(brentq(d, s[i], s[i + 1], xtol=1e-14, rtol=1e-14))
    if not roots:
        return float('nan'), (
            'no crossing of the weighted Weibull densities between the component modes '
            f'({m1:.4g}, {m2:.4g}): one component dominates the other everywhere there')
    roots = np.array(roots)
    # Several crossings: the valley of the mixture density is the separating one.
    dens = (weights[0] * np.exp(weibull_logpdf(roots, scales[0], shapes[0]))
            + weights[1] * np.exp(weibull_logpdf(roots, scales[1], shapes[1])))
    return float(roots[np.argmin(dens)]), ''


def fit_wmm(scores, bins=DEFAULT_BINS, value_range=(0.0, 1.0), nan_policy='raise',
            binned=True, zeros='omit', tol=1e-12, max_iter=2000, newton_steps=3,
            max_shape=1e3):
    """Fit a 2-component Weibull mixture; T is the crossing of the weighted pdfs.

    T = argmin over s in [0, 1] of |p1 f1(s; a1, b1) - (1 - p1) f2(s; a2, b2)|,
    searched between the two component modes (see the module docstring).

    Args:
        scores (array-like): (N,) scores (any shape, flattened).
        bins (int): histogram bins over ``value_range``.
        value_range (tuple[float, float] | None): the binned range.
        nan_policy (str): 'raise' or 'omit' NaN/inf scores.
        binned (bool): EM on the histogram (fast) or on the raw scores.
        zeros (str): 'omit' leaves scores of exactly 0 out of the fit (the
            Weibull support is s > 0); 'raise' refuses them.
        tol (float): stop when the log-likelihood changes by less than
            ``tol * |LL|``.
        max_iter (int): the most EM iterations.
        newton_steps (int): Newton steps of each M-step.
        max_shape (float): the cap on each shape beta, which keeps a component
            on a single value from collapsing (its ML beta is infinite).

    Returns:
        ThresholdResult: ``params`` = ``weights``, ``scales`` (alpha),
        ``shapes`` (beta), ``modes``, low component first. ``threshold`` is
        NaN (with ``message``) when the densities do not cross between the
        modes. ``bimodal`` is judged on all scores, zeros included.

    Raises:
        DegenerateDistributionError: all (positive) scores identical, or only
            zeros, or a component collapsed.
    """
    if zeros not in ('omit', 'raise'):
        raise ThresholdError(f"zeros must be 'omit' or 'raise', got {zeros!r}")
    if isinstance(scores, Histogram):
        raise ThresholdError('fit_wmm needs the scores themselves (zeros are counted '
                             'exactly), not a histogram')
    x_all = prepare_scores(scores, nan_policy=nan_policy, value_range=value_range)
    hist_all = histogram(x_all, bins=bins, value_range=value_range)
    if float(hist_all.lo) < 0:
        raise ThresholdError(f'{int(np.count_nonzero(x_all < 0))} negative score(s); '
                             'the Weibull mixture needs scores >= 0')
    n_zero = int(np.count_nonzero(x_all == 0))
    if n_zero and zeros == 'raise':
        raise ThresholdError(f"{n_zero} score(s) are exactly 0, outside the Weibull "
                             "support s > 0; pass zeros='omit' to leave them out")
    if n_zero == x_all.size:
        raise DegenerateDistributionError(f'all {x_all.size} scores are 0; the Weibull '
                                          'mixture needs positive scores')
    if n_zero:
        x_pos = x_all[x_all > 0]
        lo_pos = float(x_pos.min())
        counts = hist_all.counts.copy()
        counts[0] -= n_zero  # zeros fall in bin 0 only
        hist = Histogram(counts, hist_all.edges, hist_all.n - n_zero, lo_pos, hist_all.hi)
    else:
        x_pos, hist = x_all, hist_all
    x, w = _samples(hist, x_pos, binned)
    _check_two_values(hist, x, 'positive scores')
    weights, log_scales, shapes = _weibull_init(x, w, _otsu_edge(hist), max_shape)
    with np.errstate(over='ignore', under='ignore'):  # (x/alpha)^beta -> inf: density 0
        weights, log_scales, shapes, ll, converged, it = _wmm_em(
            x, w, weights, log_scales, shapes, tol, max_iter, newton_steps, max_shape)
    scales = np.exp(log_scales)
    order = np.argsort(_weibull_mean(scales, shapes))
    weights, scales, shapes = weights[order], scales[order], shapes[order]
    threshold, message = _wmm_crossing(weights, scales, shapes)
    bim = bimodality(hist_all)
    return ThresholdResult(
        threshold=threshold, method='wmm',
        params=dict(weights=weights.tolist(), scales=scales.tolist(), shapes=shapes.tolist(),
                    modes=[weibull_mode(a, b) for a, b in zip(scales, shapes)]),
        log_likelihood=ll, converged=converged, n=hist.n, bimodal=bim['bimodal'],
        diagnostics=dict(n_bins=int(hist.counts.size), binned=bool(binned),
                         iterations=it, n_zero_omitted=n_zero,
                         ashman_d=bim['ashman_d'], delta_bic=bim['delta_bic']),
        message=message)


# ---------------------------------------------------------------------------
# Densities for plots
# ---------------------------------------------------------------------------
def gmm_component_pdfs(s, weights, means, stds):
    """(2, S) weighted Gaussian component densities at positions ``s`` (S,)."""
    s = np.asarray(s, dtype=np.float64)
    return np.stack([wk * np.exp(_gauss_logpdf(s, mk, sk ** 2))
                     for wk, mk, sk in zip(weights, means, stds)])


def weibull_component_pdfs(s, weights, scales, shapes):
    """(2, S) weighted Weibull component densities at positions ``s`` (S,) > 0."""
    s = np.asarray(s, dtype=np.float64)
    with np.errstate(over='ignore', divide='ignore', invalid='ignore'):
        out = np.stack([wk * np.exp(weibull_logpdf(s, ak, bk))
                        for wk, ak, bk in zip(weights, scales, shapes)])
    return np.nan_to_num(out, nan=0.0, posinf=0.0)


def component_pdfs(result: ThresholdResult, s):
    """(2, S) weighted component densities of a GMM or WMM result, None for Otsu."""
    p = result.params
    if result.method == 'gmm':
        return gmm_component_pdfs(s, p['weights'], p['means'], p['stds'])
    if result.method == 'wmm':
        return weibull_component_pdfs(s, p['weights'], p['scales'], p['shapes'])
    return None
