"""fit_threshold and score_histogram never count NaN scores as zeros.

An AlphaPose JSON with 200 NaN keypoint scores among 3400, run with the
default ``--nan-policy raise``, used to fit all three thresholds and exit 0,
counting the NaNs among "3400 keypoint scores".
"""
import json

import numpy as np
import pytest

from helpers import load_tool
from lowlight_mm.thresholds import fit_threshold, save_thresholds


@pytest.fixture(scope='module')
def fit_tool():
    return load_tool('analysis/fit_threshold.py')


@pytest.fixture(scope='module')
def hist_tool():
    return load_tool('analysis/score_histogram.py')


def _alphapose_with_nans(path, n=200, n_nan=200, seed=0):
    """n records x 17 joints of bimodal confidences; ``n_nan`` of them NaN.

    Returns:
        np.ndarray: the valid (non-NaN) scores, in file order.
    """
    rng = np.random.default_rng(seed)
    low = rng.random((n, 17)) < 0.3
    conf = np.where(low, rng.beta(2, 9, (n, 17)), rng.beta(14, 2, (n, 17)))
    conf.reshape(-1)[rng.choice(n * 17, n_nan, replace=False)] = np.nan
    xy = rng.uniform(5, 300, (n, 17, 2))
    recs = [dict(image_id=f'{i}.jpg', category_id=1,
                 keypoints=np.concatenate([xy[i], conf[i][:, None]], 1).ravel().tolist(),
                 score=2.0, box=[1, 2, 30, 60], idx=[0.0]) for i in range(n)]
    path.write_text(json.dumps(recs))  # NaN as JSON's non-standard literal, as Python writes it
    flat = conf.ravel()
    return flat[np.isfinite(flat)]


def test_fit_threshold_raises_on_nan_by_default(fit_tool, tmp_path, capsys):
    src = tmp_path / 'alphapose-results.json'
    _alphapose_with_nans(src)
    out = tmp_path / 'thr.json'
    assert fit_tool.main([str(src), '--out', str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fit_threshold: error: ')
    assert f'{src}: 200 of 3400 keypoint scores are NaN/inf' in err[0]
    assert not out.exists() and 'keypoint scores' not in captured.out


def test_fit_threshold_omit_drops_and_counts_them(fit_tool, tmp_path, capsys):
    src = tmp_path / 'alphapose-results.json'
    valid = _alphapose_with_nans(src)
    out = tmp_path / 'thr.json'
    assert fit_tool.main([str(src), '--nan-policy', 'omit', '--methods', 'otsu',
                          '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '3200 keypoint scores from 1 videos (1 input(s)); 200 invalid omitted' in printed
    doc = json.loads(out.read_text())
    assert doc['n_scores'] == 3200
    # The same fit as on the valid scores alone (zeros would move it).
    want = fit_threshold(valid.astype(np.float32), 'otsu').threshold
    assert doc['results']['otsu']['threshold'] == pytest.approx(want, abs=1e-12)
    with_zeros = fit_threshold(np.nan_to_num(np.concatenate(
        [valid, np.zeros(200)])).astype(np.float32), 'otsu').threshold
    assert abs(with_zeros - want) > 1e-3  # the test can tell the two apart


def test_score_histogram_applies_the_policy_with_thresholds(hist_tool, tmp_path, capsys):
    """--thresholds skips the fit, so the loader's policy is all there is."""
    src = tmp_path / 'alphapose-results.json'
    valid = _alphapose_with_nans(src)
    thr = tmp_path / 'thresholds.json'
    save_thresholds(str(thr), {'otsu': fit_threshold(valid, 'otsu')})
    png = tmp_path / 'h.png'
    args = [str(src), '--out', str(png), '--methods', 'otsu', '--thresholds', str(thr)]
    assert hist_tool.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('score_histogram: error: ')
    assert '200 of 3400 keypoint scores are NaN/inf' in err[0]
    assert not png.exists()
    assert hist_tool.main(args + ['--nan-policy', 'omit']) == 0
    assert '3,200 points from 1 video; 200 invalid omitted; wrote' in capsys.readouterr().out


def test_figure_title_counts_only_drawn_scores(hist_tool):
    from lowlight_mm.thresholds import ThresholdError
    scores = np.r_[np.linspace(0.01, 0.99, 98), np.nan, 1.5]
    with pytest.raises(ThresholdError, match='1 NaN'):
        hist_tool.draw_histogram(scores, {})
    fig = hist_tool.draw_histogram(scores[:98], {})
    assert fig.axes[0].get_title() == '98 points'
