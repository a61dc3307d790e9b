"""Threshold fitters on millions of keypoint scores, side by side with their peers.

    python benchmarks/bench_thresholds.py            # 3,000,000 scores (the goals)
    python benchmarks/bench_thresholds.py --quick    # 200,000 scores, a smoke run

One protocol for every contender (benchmarks/protocol.py): the same input,
``--warmup`` untimed calls each, then ``--rounds`` interleaved rounds; a
figure is the median over all rounds with its min-max. Figures (one line
each, ``name: ours X unit (min-max), peer Y unit (min-max), ratio Z``; for
times the ratio is peer / ours, the speed-up; for agreement it is ours / peer):

- speed: Otsu against ``skimage.filters.threshold_otsu`` on 4096 bins, ours
  without and with its bimodality check (goal <= 30 ms with it);
  GMM against ``sklearn.mixture.GaussianMixture(2)`` run to the same
  convergence as ours (tol 1e-10; sklearn's default tol stops after a few EM
  steps, short of the maximum) (goal <= 0.3 s); WMM against
  ``reliability.Fitters.Fit_Weibull_Mixture`` (goal <= 0.5 s). reliability
  takes tens of seconds per 200,000 scores, so the WMM comparison runs both on
  ``--wmm-n`` of the scores, the same subsample for both; ours on all the
  scores is timed too, for the goal.
- implementation against binning: the same peers against our EM on the raw
  scores (``binned=False``), so that ``binned ratio / unbinned ratio`` is what
  the histogram buys and the unbinned ratio is the implementation alone.
- agreement: the Otsu threshold against skimage's on the same bins (equal; on
  millions of scores skimage's float32 sums can pick an adjacent bin whose
  between-class variance is lower by ~1e-9, which is reported as such),
  GMM means against the converged scikit-learn fit (within 1e-4), WMM
  parameters, ours and reliability's, against a direct maximum-likelihood fit
  with ``scipy.optimize`` on the same raw samples (within 1 % each);
- binning: the threshold of the binned EM against EM on the raw scores, and
  binned Otsu against exact Otsu on the sorted scores (goal < 1e-3).

The process exits 1 if any agreement check fails. The peers: scikit-image and
scikit-learn (``requirements/tests.txt``), reliability
(``requirements/bench.txt``). The data are a paper-like bimodal sample: 30 %
Beta(2, 9) (a mode below 0.3) and 70 % Beta(14, 2) (a mode above 0.7),
float32, seed 0.
"""
import argparse
import math
import os.path as osp
import sys
import time
import warnings

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))  # benchmarks/protocol.py
from protocol import interleaved, load_average, ratio_line  # noqa: E402

from lowlight_mm.thresholds import (fit_gmm, fit_otsu, fit_wmm, histogram,  # noqa: E402
                                    otsu_split)
from lowlight_mm.thresholds.common import prepare_scores  # noqa: E402


def make_scores(n, seed=0):
    """(n,) float32 paper-like bimodal scores."""
    rng = np.random.default_rng(seed)
    n_low = int(round(0.3 * n))
    x = np.concatenate([rng.beta(2, 9, n_low), rng.beta(14, 2, n - n_low)])
    rng.shuffle(x)
    return x.astype(np.float32)


def agree(name, ours, peer, tol, unit='', relative=False, labels=('ours', 'peer')):
    diff = abs(ours - peer) / abs(peer) if relative else abs(ours - peer)
    ok = diff <= tol
    what = 'relative diff' if relative else '|diff|'
    print(f'{name}: {labels[0]} {ours:.6f}{unit}, {labels[1]} {peer:.6f}{unit}, ratio '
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
    parser.add_argument('--wmm-n', type=int, default=200_000,
                        help='scores (a random subsample) for the WMM comparison with '
                        'reliability, the same for both (default 200,000)')
    parser.add_argument('--rounds', type=int, default=5,
                        help='timed rounds of every contender (default 5)')
    parser.add_argument('--warmup', type=int, default=1,
                        help='untimed calls of every contender first (default 1)')
    args = parser.parse_args(argv)
    n = args.n or (200_000 if args.quick else 3_000_000)
    x = make_scores(n)
    rounds, warmup = args.rounds, args.warmup
    try:
        from reliability.Fitters import Fit_Weibull_Mixture
        from skimage.filters import threshold_otsu
        from sklearn.mixture import GaussianMixture
    except ImportError as e:
        print(f'error: a benchmark peer is missing ({e}); pip install -r '
              'requirements/tests.txt -r requirements/bench.txt', file=sys.stderr)
        return 1
    print(f'# {n:,} float32 scores; every contender: {warmup} warm-up call(s), then '
          f'{rounds} interleaved rounds; median (min-max); {load_average()}', flush=True)
    ok_otsu, r_otsu = otsu_section(x, rounds, warmup, threshold_otsu)
    ok_gmm, r_gmm = gmm_section(x, rounds, warmup, GaussianMixture)
    ok_wmm, r_wmm, m = wmm_section(x, args.wmm_n, rounds, warmup, Fit_Weibull_Mixture)
    print(f'# thresholds: otsu {r_otsu.threshold:.4f}, gmm {r_gmm.threshold:.4f}, '
          f'wmm {r_wmm.threshold:.4f} (on {m:,} scores); {load_average()}', flush=True)
    return 0 if ok_otsu and ok_gmm and ok_wmm else 1


def otsu_section(x, rounds, warmup, threshold_otsu):
    """Otsu against skimage: time, the threshold on the same bins, the binning error."""
    # The same work: a threshold from 4096 bins. fit_otsu's default also runs the
    # bimodality check (a GMM on 256 merged bins), which skimage has no part of:
    # timed as a third contender, for the goal.
    t = interleaved(dict(ours=lambda: fit_otsu(x, check_bimodal=False),
                         ours_full=lambda: fit_otsu(x),
                         peer=lambda: threshold_otsu(x, nbins=4096)), rounds, warmup)
    ratio_line('otsu time (threshold only, 4096 bins)', t['ours'], t['peer'], 1e3, 'ms')
    ratio_line('otsu time with our bimodality check', t['ours_full'], t['peer'], 1e3, 'ms',
               note='goal <= 30 ms on 3M scores')
    r_otsu = t['ours_full'].result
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
    ok = same
    ok &= agree('otsu binning error (binned vs exact sorted)', r_otsu.threshold,
                exact_otsu(x), 1e-3)
    return ok, r_otsu


def gmm_section(x, rounds, warmup, GaussianMixture):
    """The GMM against sklearn's: time, the converged means, the binning error."""
    ok = True
    x64 = x.reshape(-1, 1).astype(np.float64)
    t = interleaved(dict(
        ours=lambda: fit_gmm(x),
        ours_raw=lambda: fit_gmm(x, binned=False),
        peer=lambda: GaussianMixture(2, tol=1e-10, max_iter=1000, random_state=0).fit(x64)),
        rounds, warmup)
    ratio_line('gmm time', t['ours'], t['peer'], 1, 's', note='goal <= 0.3 s on 3M scores')
    ratio_line('gmm time, unbinned EM (implementation only)', t['ours_raw'], t['peer'], 1, 's')
    r_gmm, gm = t['ours'].result, t['peer'].result
    print(f'# sklearn: {gm.n_iter_} EM iterations (converged={gm.converged_}); ours '
          f'{r_gmm.diagnostics["iterations"]} (binned), '
          f'{t["ours_raw"].result.diagnostics["iterations"]} (raw)', flush=True)
    sk_means = np.sort(gm.means_.ravel())
    for i in range(2):
        ok &= agree(f'gmm mean {i + 1} vs sklearn (converged)', r_gmm.params['means'][i],
                    sk_means[i], 1e-4)
    ok &= agree('gmm binning error (threshold, binned vs raw EM)', r_gmm.threshold,
                t['ours_raw'].result.threshold, 1e-3)
    return ok, r_gmm


def wmm_section(x, wmm_n, rounds, warmup, Fit_Weibull_Mixture):
    """The WMM: time on all scores, then against reliability and a direct ML fit on
    a subsample of ``wmm_n``; returns (ok, our fit on it, its size)."""
    ok, n = True, len(x)
    t_full = interleaved(dict(ours=lambda: fit_wmm(x)), rounds, warmup)['ours']
    print(f'wmm time on all {n:,} scores: ours {t_full.fmt()}  [goal <= 0.5 s on 3M '
          'scores; no peer: reliability is compared on a subsample below]', flush=True)
    m = min(wmm_n, n)
    sub = x if m >= n else x[np.random.default_rng(1).choice(n, m, replace=False)]
    sub64 = sub.astype(np.float64)

    def reliability_fit():
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            return Fit_Weibull_Mixture(failures=sub64, show_probability_plot=False,
                                       print_results=False)

    t = interleaved(dict(ours=lambda: fit_wmm(sub), ours_raw=lambda: fit_wmm(sub, binned=False),
                         peer=reliability_fit), rounds, warmup)
    ratio_line(f'wmm time on {m:,} scores', t['ours'], t['peer'], 1, 's')
    ratio_line(f'wmm time on {m:,} scores, unbinned EM (implementation only)',
               t['ours_raw'], t['peer'], 1, 's')
    r_wmm, rel = t['ours'].result, t['peer'].result
    t0 = time.perf_counter()
    pos = sub64[sub64 > 0]
    ml, res = weibull_mixture_ml(pos, independent_start(pos))
    print(f'# direct ML (scipy L-BFGS-B on {pos.size:,} raw samples, '
          f'{time.perf_counter() - t0:.1f} s, {res.nit} iterations, success={res.success})',
          flush=True)
    p = r_wmm.params
    ours = [p['weights'][0], p['scales'][0], p['shapes'][0], p['scales'][1], p['shapes'][1]]
    theirs = [rel.proportion_1, rel.alpha_1, rel.beta_1, rel.alpha_2, rel.beta_2]
    if theirs[1] > theirs[3]:  # reliability's components in our order: low mode first
        theirs = [1 - theirs[0], theirs[3], theirs[4], theirs[1], theirs[2]]
    for name, o, r, ref in zip(['p1', 'alpha1', 'beta1', 'alpha2', 'beta2'], ours, theirs, ml):
        ok &= agree(f'wmm {name} vs direct ML', o, ref, 0.01, relative=True)
        ok &= agree(f'wmm {name}, reliability vs direct ML', r, ref, 0.01, relative=True,
                    labels=('reliability', 'direct ML'))
    ok &= agree('wmm binning error (threshold, binned vs raw EM)', r_wmm.threshold,
                t['ours_raw'].result.threshold, 1e-3)
    return ok, r_wmm, m


if __name__ == '__main__':
    sys.exit(main())
