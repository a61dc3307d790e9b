"""Threshold fitters on millions of keypoint scores, side by side with their peers.

    python benchmarks/bench_thresholds.py            # 3,000,000 scores (the goals)
    python benchmarks/bench_thresholds.py --quick    # 200,000 scores, a smoke run

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``; for times
the ratio is peer / ours, the speed-up; for agreement it is ours / peer):

- speed: Otsu against ``skimage.filters.threshold_otsu`` (goal <= 30 ms),
  GMM against ``sklearn.mixture.GaussianMixture(2)`` (goal <= 0.3 s), WMM
  against ``reliability.Fitters.Fit_Weibull_Mixture`` (goal <= 0.5 s);
- agreement: the Otsu threshold against skimage's on the same bins (equal; on
  millions of scores skimage's float32 sums can pick an adjacent bin whose
  between-class variance is lower by ~1e-9, which is reported as such),
  GMM means against scikit-learn's (within 1e-3), WMM parameters against a
  direct maximum-likelihood fit with ``scipy.optimize`` on the raw samples
  (within 1 %);
- binning: the threshold of the binned EM against EM on the raw scores, and
  binned Otsu against exact Otsu on the sorted scores (goal < 1e-3).

The peers are benchmark-only dependencies (``requirements/bench.txt``). The
data are a paper-like bimodal sample: 30 % Beta(2, 9) (a mode below 0.3) and
70 % Beta(14, 2) (a mode above 0.7), float32, seed 0.
"""
import argparse
import math
import sys
import time
import warnings

import numpy as np
from scipy.optimize import minimize

from lowlight_mm.thresholds import fit_gmm, fit_otsu, fit_wmm, histogram, otsu_split
from lowlight_mm.thresholds.common import prepare_scores


def make_scores(n, seed=0):
    """(n,) float32 paper-like bimodal scores."""
    rng = np.random.default_rng(seed)
    n_low = int(round(0.3 * n))
    x = np.concatenate([rng.beta(2, 9, n_low), rng.beta(14, 2, n - n_low)])
    rng.shuffle(x)
    return x.astype(np.float32)


def best_time(fn, repeats):
    """(best seconds, last result) over ``repeats`` calls."""
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def line(name, ours, peer, unit, goal=None, fmt='.4g'):
    ratio = peer / ours if ours else math.inf
    extra = f'  [{goal}]' if goal else ''
    print(f'{name}: ours {ours:{fmt}} {unit}, peer {peer:{fmt}} {unit}, '
          f'ratio {ratio:.4g}{extra}', flush=True)


def agree(name, ours, peer, tol, unit='', relative=False):
    diff = abs(ours - peer) / abs(peer) if relative else abs(ours - peer)
    ok = diff <= tol
    what = 'relative diff' if relative else '|diff|'
    print(f'{name}: ours {ours:.6f}{unit}, peer {peer:.6f}{unit}, ratio '
          f'{ours / peer if peer else math.inf:.6f}  [{what} {diff:.2e} '
          f'{"<=" if ok else ">"} {tol:g}: {"ok" if ok else "FAIL"}]', flush=True)
    return ok


def exact_otsu(x):
    """Otsu on the sorted unique scores (no binning): the largest low-class value."""
    v, c = np.unique(x.astype(np.float64), return_counts=True)
    k, _ = otsu_split(c.astype(np.float64), v)
    return float(v[k])


def weibull_mixture_ml(x, start):
    """Direct ML of a 2-Weibull mixture on raw samples with scipy.optimize (L-BFGS-B).

    Args:
        x (np.ndarray): (N,) positive samples.
        start (tuple): (p1, a1, b1, a2, b2), the starting point.

    Returns:
        tuple: (p1, a1, b1, a2, b2) and the optimiser's result.
    """
    x = x.astype(np.float64)
    lx = np.log(x)
    n = x.size

    def nll(theta):
        q, la1, lb1, la2, lb2 = theta
        p = 1.0 / (1.0 + math.exp(-q))
        parts, grads = [], []
        for la, lb in ((la1, lb1), (la2, lb2)):
            b = math.exp(lb)
            z = lx - la
            u = np.exp(b * z)
            parts.append(lb - la + (b - 1.0) * z - u)
            grads.append((b * (u - 1.0), 1.0 + b * z * (1.0 - u)))
        l1 = math.log(p) + parts[0]
        l2 = math.log1p(-p) + parts[1]
        lse = np.logaddexp(l1, l2)
        r1 = np.exp(l1 - lse)
        r2 = 1.0 - r1
        g = np.array([np.sum(r1 - p),
                      r1 @ grads[0][0], r1 @ grads[0][1],
                      r2 @ grads[1][0], r2 @ grads[1][1]])
        return -lse.sum() / n, -g / n

    p, a1, b1, a2, b2 = start
    theta0 = np.array([math.log(p / (1 - p)), math.log(a1), math.log(b1), math.log(a2),
                       math.log(b2)])
    res = minimize(nll, theta0, jac=True, method='L-BFGS-B',
                   options=dict(maxiter=2000, ftol=1e-15, gtol=1e-10))
    q, la1, lb1, la2, lb2 = res.x
    return (1.0 / (1.0 + math.exp(-q)), math.exp(la1), math.exp(lb1), math.exp(la2),
            math.exp(lb2)), res


def independent_start(x):
    """A start for the direct ML fit that does not use our EM: split at the median."""
    med = float(np.median(x))
    out = [float(np.mean(x <= med))]
    for side in (x[x <= med], x[x > med]):
        mu, sd = float(side.mean()), float(side.std())
        b = 1.2 * mu / sd
        out += [mu / math.gamma(1 + 1 / b), b]
    return tuple(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='200,000 scores, a smoke run')
    parser.add_argument('--n', type=int, help='number of scores (default 3,000,000)')
    parser.add_argument('--peer-samples', type=int,
                        help='fit reliability on this many of the scores (its time is '
                        'then scaled to the full count and marked so); default: all')
    parser.add_argument('--repeats', type=int, default=7, help='timing repeats of ours')
    args = parser.parse_args(argv)
    n = args.n or (200_000 if args.quick else 3_000_000)
    x = make_scores(n)
    print(f'# {n:,} float32 scores; best of {args.repeats} for ours, of fewer for slow '
          'peers', flush=True)
    ok = True
    try:
        from skimage.filters import threshold_otsu
        from sklearn.mixture import GaussianMixture
        from reliability.Fitters import Fit_Weibull_Mixture
    except ImportError as e:
        print(f'error: a benchmark peer is missing ({e}); '
              'pip install -r requirements/bench.txt', file=sys.stderr)
        return 1

    # --- Otsu ---------------------------------------------------------------
    t_ours, r_otsu = best_time(lambda: fit_otsu(x), args.repeats)
    t_peer, _ = best_time(lambda: threshold_otsu(x), 3)
    line('otsu time', t_ours * 1e3, t_peer * 1e3, 'ms', 'goal <= 30 ms on 3M scores')
    h = histogram(prepare_scores(x))
    peer_t = float(threshold_otsu(hist=(h.counts, h.centers)))
    same = r_otsu.threshold == peer_t
    if same:
        verdict = 'equal: ok'
    else:
        # skimage accumulates in float32 (it casts the counts); on millions of
        # scores adjacent splits near the maximum differ by less than float32
        # resolves. Then its pick must be a tie within float32 precision of ours.
        k_ours, between = otsu_split(h.counts, h.centers)
        k_peer = int(np.argmin(np.abs(h.centers - peer_t)))
        rel = (between[k_ours] - between[k_peer]) / between[k_ours]
        same = 0 <= rel < 1e-6
        verdict = (f'adjacent bin: skimage sums in float32 and its split has a between-class '
                   f'variance {rel:.1e} lower (float64): {"ok" if same else "FAIL"}')
    print(f'otsu threshold vs skimage on the same bins: ours {r_otsu.threshold:.6f}, peer '
          f'{peer_t:.6f}, ratio {r_otsu.threshold / peer_t:.6f}  [{verdict}]', flush=True)
    ok &= same
    ok &= agree('otsu binning error (binned vs exact sorted)', r_otsu.threshold,
                exact_otsu(x), 1e-3)

    # --- GMM ----------------------------------------------------------------
    t_ours, r_gmm = best_time(lambda: fit_gmm(x), args.repeats)
    t_peer, gm = best_time(lambda: GaussianMixture(2, random_state=0).fit(
        x.reshape(-1, 1).astype(np.float64)), 1)
    line('gmm time', t_ours, t_peer, 's', 'goal <= 0.3 s on 3M scores')
    sk_means = np.sort(gm.means_.ravel())
    for i in range(2):
        ok &= agree(f'gmm mean {i + 1} vs sklearn', r_gmm.params['means'][i], sk_means[i],
                    1e-3)
    raw = fit_gmm(x, binned=False)
    ok &= agree('gmm binning error (threshold, binned vs raw EM)', r_gmm.threshold,
                raw.threshold, 1e-3)

    # --- WMM ----------------------------------------------------------------
    t_ours, r_wmm = best_time(lambda: fit_wmm(x), args.repeats)
    xs = x.astype(np.float64)
    m = args.peer_samples or n
    sub = xs if m >= n else xs[np.random.default_rng(1).choice(n, m, replace=False)]
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        t0 = time.perf_counter()
        rel = Fit_Weibull_Mixture(failures=sub, show_probability_plot=False,
                                  print_results=False)
        t_peer = time.perf_counter() - t0
    scaled = '' if m >= n else f' (peer on {m:,} samples, time scaled x{n / m:.3g})'
    line('wmm time' + scaled, t_ours, t_peer * n / m, 's', 'goal <= 0.5 s on 3M scores')
    p = r_wmm.params
    print(f'# reliability: p1 {rel.proportion_1:.4f} a1 {rel.alpha_1:.4f} b1 {rel.beta_1:.4f}'
          f' a2 {rel.alpha_2:.4f} b2 {rel.beta_2:.4f}', flush=True)
    t0 = time.perf_counter()
    ml, res = weibull_mixture_ml(xs[xs > 0], independent_start(xs[xs > 0]))
    print(f'# direct ML (scipy L-BFGS-B on {int((xs > 0).sum()):,} raw samples, '
          f'{time.perf_counter() - t0:.1f} s, {res.nit} iterations, success={res.success})',
          flush=True)
    ours = [p['weights'][0], p['scales'][0], p['shapes'][0], p['scales'][1], p['shapes'][1]]
    for name, o, r in zip(['p1', 'alpha1', 'beta1', 'alpha2', 'beta2'], ours, ml):
        ok &= agree(f'wmm {name} vs direct ML', o, r, 0.01, relative=True)
    raw = fit_wmm(x, binned=False)
    ok &= agree('wmm binning error (threshold, binned vs raw EM)', r_wmm.threshold,
                raw.threshold, 1e-3)
    print(f'# thresholds: otsu {r_otsu.threshold:.4f}, gmm {r_gmm.threshold:.4f}, '
          f'wmm {r_wmm.threshold:.4f}', flush=True)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
