"""GMM and WMM: recovery of known mixtures, binning error, edge cases, results I/O."""
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import norm, weibull_min

from lowlight_mm.thresholds import (DegenerateDistributionError, EmptyScoresError,
                                    NonFiniteScoresError, ThresholdError, ThresholdResult,
                                    fit_gmm, fit_threshold, fit_wmm, load_threshold,
                                    load_thresholds, save_thresholds)
from lowlight_mm.thresholds.mixtures import _wmm_crossing, weibull_mode

# Known mixtures, both well inside [0, 1].
GMM_TRUE = dict(weights=[0.35, 0.65], means=[0.25, 0.8], stds=[0.06, 0.05])
WMM_TRUE = dict(weights=[0.3, 0.7], scales=[0.2, 0.8], shapes=[2.0, 14.0])


def gmm_sample(n, seed=0):
    rng = np.random.default_rng(seed)
    k = rng.random(n) < GMM_TRUE['weights'][0]
    x = np.where(k, rng.normal(GMM_TRUE['means'][0], GMM_TRUE['stds'][0], n),
                 rng.normal(GMM_TRUE['means'][1], GMM_TRUE['stds'][1], n))
    return np.clip(x, 0, 1)


def wmm_sample(n, seed=0):
    rng = np.random.default_rng(seed)
    k = rng.random(n) < WMM_TRUE['weights'][0]
    a, b = WMM_TRUE['scales'], WMM_TRUE['shapes']
    return np.where(k, a[0] * rng.weibull(b[0], n), a[1] * rng.weibull(b[1], n))


def true_weibull_crossing():
    (p1, p2), (a1, a2), (b1, b2) = (WMM_TRUE[k] for k in ('weights', 'scales', 'shapes'))

    def g(s):
        return p1 * weibull_min.pdf(s, b1, scale=a1) - p2 * weibull_min.pdf(s, b2, scale=a2)
    return brentq(g, weibull_mode(a1, b1), weibull_mode(a2, b2))


@pytest.fixture(scope='module')
def gmm_x():
    return gmm_sample(200_000)


@pytest.fixture(scope='module')
def wmm_x():
    return wmm_sample(200_000)


def test_gmm_recovers_the_mixture_and_the_midpoint(gmm_x):
    r = fit_threshold(gmm_x, 'gmm')
    assert r.method == 'gmm' and r.converged and r.bimodal and r.n == gmm_x.size
    for key in ('weights', 'means', 'stds'):
        assert r.params[key] == pytest.approx(GMM_TRUE[key], abs=3e-3), key
    assert r.threshold == pytest.approx(0.5 * (0.25 + 0.8), abs=2e-3)
    assert r.threshold == pytest.approx(0.5 * sum(r.params['means']), abs=1e-12)
    # The log-likelihood is that of the data: close to the true model's.
    ll_true = np.log(sum(w * norm.pdf(gmm_x, m, s) for w, m, s in
                         zip(*GMM_TRUE.values()))).sum()
    assert r.log_likelihood == pytest.approx(ll_true, rel=1e-4)


def test_wmm_recovers_the_mixture_and_the_crossing(wmm_x):
    r = fit_threshold(wmm_x, 'wmm')
    assert r.method == 'wmm' and r.converged and r.bimodal and r.found
    assert r.params['weights'] == pytest.approx(WMM_TRUE['weights'], abs=5e-3)
    assert r.params['scales'] == pytest.approx(WMM_TRUE['scales'], rel=1e-2)
    assert r.params['shapes'] == pytest.approx(WMM_TRUE['shapes'], rel=3e-2)
    assert r.threshold == pytest.approx(true_weibull_crossing(), abs=5e-3)
    m1, m2 = r.params['modes']
    assert m1 < r.threshold < m2


@pytest.mark.parametrize('method,sample', [('gmm', gmm_sample), ('wmm', wmm_sample)])
def test_binning_adds_less_than_1e3_to_the_threshold(method, sample):
    x = sample(60_000, seed=7)
    binned = fit_threshold(x, method)
    raw = fit_threshold(x, method, binned=False)
    assert raw.diagnostics['binned'] is False and binned.diagnostics['binned'] is True
    assert abs(binned.threshold - raw.threshold) < 1e-3
    # Much coarser bins do move it: the check above can fail.
    coarse = fit_threshold(x, method, bins=16)
    assert abs(coarse.threshold - raw.threshold) > abs(binned.threshold - raw.threshold)


def test_gmm_agrees_with_sklearn(gmm_x):
    mixture = pytest.importorskip('sklearn.mixture')
    gm = mixture.GaussianMixture(2, tol=1e-8, random_state=0).fit(gmm_x[:, None])
    assert fit_gmm(gmm_x).params['means'] == pytest.approx(np.sort(gm.means_.ravel()),
                                                           abs=1e-3)


def test_fits_are_deterministic(wmm_x):
    a, b = fit_wmm(wmm_x), fit_wmm(wmm_x.copy())
    assert a.to_dict() == b.to_dict()
    assert fit_gmm(wmm_x).to_dict() == fit_gmm(wmm_x[::-1].copy()).to_dict()


def test_wmm_omits_exact_zeros(wmm_x):
    with_zeros = np.concatenate([np.zeros(5000), wmm_x])
    r = fit_wmm(with_zeros)
    assert r.diagnostics['n_zero_omitted'] == 5000
    assert r.n == wmm_x.size
    assert r.threshold == pytest.approx(fit_wmm(wmm_x).threshold, abs=1e-9)
    with pytest.raises(ThresholdError, match="5000 score\\(s\\) are exactly 0"):
        fit_wmm(with_zeros, zeros='raise')
    with pytest.raises(DegenerateDistributionError, match='all 10 scores are 0'):
        fit_wmm(np.zeros(10))


def test_wmm_never_returns_a_tail_crossing():
    # A heavy-tailed low component crosses the steep high one again beyond
    # the high mode; only the crossing between the modes is the threshold.
    w, a, b = [0.3, 0.7], [0.3, 0.8], [1.2, 15.0]
    t, msg = _wmm_crossing(w, a, b)
    m1, m2 = weibull_mode(a[0], b[0]), weibull_mode(a[1], b[1])
    assert msg == '' and m1 < t < m2

    def g(s):
        return w[0] * weibull_min.pdf(s, b[0], scale=a[0]) - w[1] * weibull_min.pdf(
            s, b[1], scale=a[1])
    assert abs(g(t)) < 1e-8
    tail = brentq(g, m2, 1.0)  # the tail crossing exists, inside [0, 1]
    assert tail > m2 + 0.05 and abs(tail - t) > 0.1


def test_wmm_reports_no_crossing_instead_of_garbage():
    # A light, overlapped low component is dominated everywhere between the modes.
    t, msg = _wmm_crossing([0.02, 0.98], [0.5, 0.6], [3.0, 3.0])
    assert math.isnan(t)
    assert 'no crossing' in msg and 'between the component modes' in msg


def test_degenerate_inputs_name_the_cause():
    for method in ('gmm', 'wmm'):
        with pytest.raises(DegenerateDistributionError, match='all 300 .*equal 0.7'):
            fit_threshold(np.full(300, 0.7), method)
        with pytest.raises(DegenerateDistributionError, match='one histogram bin'):
            fit_threshold(np.array([0.5, 0.50001] * 10), method)
        with pytest.raises(EmptyScoresError):
            fit_threshold(np.zeros(0), method)
        with pytest.raises(NonFiniteScoresError, match='1 NaN'):
            fit_threshold([0.1, 0.9, np.nan], method)
    # Raw-sample EM tells the two close values apart.
    r = fit_gmm(np.array([0.2, 0.21, 0.8, 0.81] * 50), binned=False)
    assert r.threshold == pytest.approx(0.505, abs=1e-6)


@pytest.mark.parametrize('method', ['gmm', 'wmm'])
def test_unimodal_scores_are_not_bimodal(method):
    rng = np.random.default_rng(2)
    for x in (np.clip(rng.normal(0.6, 0.1, 100_000), 1e-3, 1), rng.beta(5, 2, 100_000)):
        r = fit_threshold(x, method)
        assert not r.bimodal, (method, r.diagnostics)
        assert r.diagnostics['ashman_d'] < 2
    # Flat scores split into two Gaussians with D > 2; the Beta comparison says no.
    for x in (rng.uniform(0, 1, 100_000), rng.uniform(0.6, 0.95, 100)):
        r = fit_threshold(x, method)
        assert r.diagnostics['ashman_d'] > 2 and r.diagnostics['delta_bic'] < 0
        assert not r.bimodal
    r = fit_threshold(np.concatenate([rng.uniform(0.05, 0.2, 30), rng.uniform(0.85, 0.97, 70)]),
                      method)
    assert r.bimodal and r.diagnostics['delta_bic'] > 0


def test_result_json_round_trip(tmp_path, wmm_x):
    results = {m: fit_threshold(wmm_x, m) for m in ('otsu', 'gmm', 'wmm')}
    nan = ThresholdResult(float('nan'), 'wmm', {}, None, True, 3, False, message='none here')
    path = tmp_path / 'sub' / 'thresholds.json'
    save_thresholds(str(path), dict(results, bad=nan), ['a.pkl'], n_videos=4)
    doc = json.loads(path.read_text())
    assert doc['n_videos'] == 4 and doc['inputs'] == ['a.pkl']
    assert doc['results']['bad']['threshold'] is None
    back = load_thresholds(str(path))
    for m, r in results.items():
        assert back[m].threshold == r.threshold and back[m].params == r.params
    assert load_threshold(str(path), 'gmm') == results['gmm'].threshold
    assert not back['bad'].found
    with pytest.raises(ThresholdError, match="the 'bad' fit found no threshold"):
        load_threshold(str(path), 'bad')
    with pytest.raises(ThresholdError, match="no 'x' threshold"):
        load_threshold(str(path), 'x')
    assert [p.name for p in path.parent.iterdir()] == ['thresholds.json']  # no temp left
    (tmp_path / 'other.json').write_text('{"a": 1}')
    with pytest.raises(ThresholdError, match='other.json: expected a thresholds file'):
        load_thresholds(str(tmp_path / 'other.json'))


@pytest.mark.parametrize('method', ['otsu', 'gmm', 'wmm'])
def test_point_masses_fit_without_overflow(method):
    # Two distinct values only: the ML Weibull shape of a point mass is
    # infinite, so it is capped; nothing may overflow into NaN.
    x = np.array([0.2] * 50 + [0.8] * 50)
    with np.errstate(over='raise', invalid='raise', divide='raise'):
        r = fit_threshold(x, method)
    assert 0.2 <= r.threshold < 0.8 and r.bimodal
    if method == 'wmm':
        assert r.params['shapes'] == [1000.0, 1000.0]
        assert r.params['scales'] == pytest.approx([0.2, 0.8], abs=1e-3)


def test_wmm_matches_a_direct_ml_fit_as_in_the_benchmark():
    # The benchmark's agreement check, on a small sample: EM on 4096 bins
    # against scipy's L-BFGS-B on the raw samples from an independent start.
    import importlib.util
    import os.path as osp
    root = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
    spec = importlib.util.spec_from_file_location(
        'bench_thresholds', osp.join(root, 'benchmarks', 'bench_thresholds.py'))
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    x = bench.make_scores(30_000).astype(np.float64)
    ml, res = bench.weibull_mixture_ml(x, bench.independent_start(x))
    assert res.success
    p = fit_wmm(x).params
    ours = [p['weights'][0], p['scales'][0], p['shapes'][0], p['scales'][1], p['shapes'][1]]
    np.testing.assert_allclose(ours, ml, rtol=1e-2)
