"""thresholds.api's run of several methods and the table fit_threshold.py prints, on hand-made results."""
import numpy as np

from lowlight_mm.thresholds import (KeypointScores, ScoreSource, ThresholdResult, fit_methods,
                                    fit_otsu, results_table)


def test_results_table_rows_by_hand():
    gmm = ThresholdResult(0.41234, 'gmm', dict(weights=[0.3, 0.7], means=[0.1, 0.9],
                                               stds=[0.05, 0.02]), -123.456789, True, 10, True)
    wmm = ThresholdResult(float('nan'), 'wmm', dict(weights=[0.5, 0.5], scales=[0.2, 0.8],
                                                    shapes=[2.0, 9.0]), None, False, 10, False,
                          message='no crossing')
    assert results_table(dict(gmm=gmm, wmm=wmm)).splitlines() == [
        'method threshold bimodal converged        log-lik  parameters (low, high)',
        'gmm       0.4123    True      True       -123.457  w=(0.3000, 0.7000)  '
        'mu=(0.1000, 0.9000)  sd=(0.0500, 0.0200)',
        'wmm         none   False     False              -  w=(0.5000, 0.5000)  '
        'alpha=(0.2000, 0.8000)  beta=(2.0000, 9.0000)',
        '       note: no crossing']


def test_fit_methods_fits_each_in_order_and_times_it():
    x = np.concatenate([np.random.default_rng(0).beta(2, 14, 3000),
                        np.random.default_rng(1).beta(14, 2, 3000)]).astype(np.float32)
    got = fit_methods(x, ['otsu'], bins=256)
    assert list(got) == ['otsu'] and got['otsu'].threshold == fit_otsu(x, bins=256).threshold
    assert got['otsu'].diagnostics['seconds'] >= 0


def test_summary_line_names_videos_inputs_and_omitted():
    def src(n_videos, n_invalid):
        return ScoreSource(path='p', format='npy', n_scores=1, n_videos=n_videos,
                           n_invalid=n_invalid)
    scores = np.zeros(7, np.float32)
    assert KeypointScores(scores, [src(2, 0), src(3, 4)]).summary_line() == \
        '7 keypoint scores from 5 videos (2 input(s)); 4 invalid omitted'
    assert KeypointScores(scores, [src(None, 0)]).summary_line() == \
        '7 keypoint scores (1 input(s))'
