"""Otsu: brute-force reference, skimage equality, binning error, edge cases."""
import numpy as np
import pytest

from lowlight_mm.thresholds import (EmptyScoresError, NonFiniteScoresError, ThresholdError,
                                    fit_otsu, fit_threshold, histogram, otsu_split,
                                    prepare_scores)


def brute_force_otsu(counts, centers):
    """Every split k (low class = bins 0..k), in plain Python; first maximum wins."""
    n = float(sum(counts))
    best, best_k = -1.0, None
    for k in range(len(counts) - 1):
        w1 = sum(counts[:k + 1])
        w2 = n - w1
        if w1 == 0 or w2 == 0:
            continue
        m1 = sum(c * v for c, v in zip(counts[:k + 1], centers[:k + 1])) / w1
        m2 = sum(c * v for c, v in zip(counts[k + 1:], centers[k + 1:])) / w2
        var = (w1 / n) * (w2 / n) * (m1 - m2) ** 2
        if var > best * (1 + 1e-12):
            best, best_k = var, k
    return best_k, best


@pytest.mark.parametrize('seed', range(6))
def test_split_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 50, size=40).astype(float)
    counts[rng.choice(40, 8, replace=False)] = 0  # empty bins, at the ends too
    centers = (np.arange(40) + 0.5) / 40
    k, between = otsu_split(counts, centers)
    k_ref, var_ref = brute_force_otsu(list(counts), list(centers))
    assert between[k] == pytest.approx(var_ref, rel=1e-12)
    assert k == k_ref


def test_otsu_symmetric_mixture_gives_the_midpoint():
    rng = np.random.default_rng(0)
    x = np.clip(np.concatenate([rng.normal(0.3, 0.08, 50000),
                                rng.normal(0.7, 0.08, 50000)]), 0, 1)
    r = fit_otsu(x)
    assert r.method == 'otsu' and r.n == 100000 and r.converged
    assert abs(r.threshold - 0.5) < 0.01
    # The Otsu classes are the two modes, truncated at T.
    assert r.params['means'] == pytest.approx([0.3, 0.7], abs=0.01)
    assert r.params['weights'] == pytest.approx([0.5, 0.5], abs=1e-3)
    assert r.bimodal


def test_otsu_equals_skimage_on_the_same_bins():
    filters = pytest.importorskip('skimage.filters')
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.beta(2, 9, 30000), rng.beta(14, 2, 70000)])
    # A gap between the modes makes a plateau of equal splits: ties must agree too.
    x = np.concatenate([x[x < 0.4], x[x > 0.6]])
    h = histogram(prepare_scores(x), bins=4096)
    assert fit_otsu(x).threshold == float(filters.threshold_otsu(hist=(h.counts, h.centers)))


def test_binned_otsu_is_within_1e3_of_exact_otsu():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.beta(2, 8, 3000), rng.beta(12, 2, 6000)])
    v, c = np.unique(x, return_counts=True)
    k, _ = otsu_split(c.astype(float), v)  # exact: every split between sorted values
    assert abs(fit_otsu(x).threshold - v[k]) < 1e-3


def test_a_gap_between_modes_puts_the_threshold_at_the_top_of_the_low_mode():
    # Every split inside the gap has the same between-class variance; like
    # skimage, the first (the last bin holding low scores) is returned.
    x = np.array([0.1] * 10 + [0.2] * 10 + [0.8] * 10 + [0.9] * 10)
    r = fit_otsu(x, bins=10)
    assert r.threshold == pytest.approx(0.25)  # the centre of bin [0.2, 0.3)


def test_all_identical_scores_return_that_value():
    r = fit_otsu(np.full(500, 0.42, np.float32))
    assert r.threshold == pytest.approx(0.42)
    assert not r.bimodal
    assert 'all 500 scores equal' in r.message


def test_empty_and_nan_inputs():
    with pytest.raises(EmptyScoresError, match='empty'):
        fit_threshold([], 'otsu')
    x = np.array([0.1, np.nan, 0.9, np.inf, np.nan, 0.2])
    with pytest.raises(NonFiniteScoresError, match='2 NaN and 1 inf'):
        fit_otsu(x)
    r = fit_otsu(x, nan_policy='omit')
    assert r.n == 3
    with pytest.raises(EmptyScoresError, match='all 2 scores are NaN'):
        fit_otsu([np.nan, np.nan], nan_policy='omit')


def test_out_of_range_and_unknown_method():
    with pytest.raises(ThresholdError, match=r'2 score\(s\) lie outside \[0.0, 1.0\]'):
        fit_otsu([0.5, 1.5, -0.1, 0.2])
    r = fit_otsu(np.array([0.0, 1.0, 2.0, 3.0, 9.0, 10.0]), value_range=None)
    assert 2.99 < r.threshold < 9.0  # the centre of the bin holding 3.0
    with pytest.raises(ThresholdError, match="unknown threshold method 'mean'"):
        fit_threshold([0.1, 0.9], 'mean')


def test_unimodal_is_not_bimodal():
    rng = np.random.default_rng(5)
    x = np.clip(rng.normal(0.6, 0.1, 100000), 0, 1)
    assert not fit_otsu(x).bimodal
