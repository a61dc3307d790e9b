"""tools/analysis/score_histogram.py: the figure's content and the image file."""

import matplotlib

matplotlib.use('Agg')
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.stats import norm  # noqa: E402

from lowlight_mm.thresholds import figure, fit_threshold, save_thresholds  # noqa: E402

from helpers import load_tool


@pytest.fixture(scope='module')
def tool():
    return load_tool('analysis/score_histogram.py')


@pytest.fixture(scope='module')
def scores():
    rng = np.random.default_rng(0)
    return np.concatenate([rng.beta(2, 9, 3000), rng.beta(14, 2, 7000)]).astype(np.float32)


def test_figure_has_counts_title_lines_and_densities(tool, scores):
    results = {m: fit_threshold(scores, m) for m in ('otsu', 'gmm', 'wmm')}
    fig = figure.draw_histogram(scores, results, n_videos=12, bins=50)
    ax = fig.axes[0]
    assert ax.get_title() == '10,000 points from 12 videos'
    heights = [p.get_height() for p in ax.patches]
    np.testing.assert_array_equal(heights, np.histogram(scores, 50, (0, 1))[0])
    labels = {line.get_label(): line for line in ax.lines}
    for m, name in (('otsu', 'Otsu'), ('gmm', 'GMM'), ('wmm', 'WMM')):
        vline = labels[f'{name} T = {results[m].threshold:.3f}']
        assert vline.get_xdata()[0] == pytest.approx(results[m].threshold)
    g, w = results['gmm'].params, results['wmm'].params
    # The fitted mass inside the plotted [0, 1] (the Gaussians spill over its ends).
    mass = dict(GMM=sum(p * (norm.cdf(1, m, s) - norm.cdf(0, m, s))
                        for p, m, s in zip(g['weights'], g['means'], g['stds'])),
                WMM=sum(p * (1 - np.exp(-(1 / a) ** b))
                        for p, a, b in zip(w['weights'], w['scales'], w['shapes'])))
    for name in ('GMM', 'WMM'):
        curve = labels[f'{name} fit']
        xs, ys = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
        # Scaled to counts: the area is n * bar width * the mass in [0, 1].
        area = np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(xs))
        assert area == pytest.approx(10000 / 50 * mass[name], rel=2e-3)
    assert 'Otsu fit' not in labels  # Otsu fits no density
    assert figure.title_text(5, None) == '5 points'
    assert figure.title_text(1, 1) == '1 point from 1 video'


def test_log_axis_spans_the_bars_not_the_density_tails(tool):
    # A model that sees little: most scores near 0 (like the demo's M_b in the dark).
    rng = np.random.default_rng(1)
    scores = np.concatenate([rng.beta(1, 80, 9000), rng.beta(4, 30, 1000)])
    results = {m: fit_threshold(scores, m) for m in ('otsu', 'gmm', 'wmm')}
    assert all(r.found for r in results.values())
    fig = figure.draw_histogram(scores, results, bins=50, log=True)
    ax = fig.axes[0]
    top = np.histogram(scores, 50, (0, 1))[0].max()
    # The GMM's Gaussian tails fall to ~1e-300 near 0 and 1; the axis stops at half a count.
    assert min(np.min(line.get_ydata()) for line in ax.lines if line.get_label() == 'GMM fit') < 1e-3
    assert ax.get_yscale() == 'log' and ax.get_ylim() == pytest.approx((0.5, 3 * top))
    # The threshold labels sit in separate rows inside the axis (log-spaced).
    ys = sorted((t.get_position()[1] for t in ax.texts), reverse=True)
    assert len(ys) == 3 and 0.5 < ys[-1] and ys[0] < 3 * top
    gaps = np.diff(np.log10(ys))
    assert np.all(gaps < 0) and np.allclose(gaps, gaps[0])


def test_main_writes_a_png(tool, scores, tmp_path, capsys):
    src = tmp_path / 's.npy'
    np.save(src, scores)
    out = tmp_path / 'figs' / 'hist.png'
    assert tool.main([str(src), '--out', str(out), '--methods', 'otsu', 'gmm']) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert '10,000 points; wrote' in capsys.readouterr().out
    assert sorted(p.name for p in out.parent.iterdir()) == ['hist.png']


def test_main_reads_fitted_thresholds(tool, scores, tmp_path, capsys):
    src = tmp_path / 's.npy'
    np.save(src, scores)
    thr = tmp_path / 'thresholds.json'
    save_thresholds(str(thr), {'otsu': fit_threshold(scores, 'otsu')})
    out = tmp_path / 'h.svg'
    assert tool.main([str(src), '--out', str(out), '--methods', 'otsu',
                      '--thresholds', str(thr)]) == 0
    assert out.read_text().lstrip().startswith('<?xml')
    assert tool.main([str(src), '--out', str(out), '--methods', 'wmm',
                      '--thresholds', str(thr)]) == 2
    assert "no results for ['wmm']" in capsys.readouterr().err
