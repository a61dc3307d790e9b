"""tools/analysis/fit_threshold.py: the table, the JSON it writes, bad input."""
import json
import pickle

import numpy as np
import pytest

from lowlight_mm.thresholds import load_threshold

from helpers import load_tool


@pytest.fixture(scope='module')
def tool():
    return load_tool('analysis/fit_threshold.py')


def bimodal_annotations(n_videos=3, seed=0):
    rng = np.random.default_rng(seed)
    anns = []
    for i in range(n_videos):
        m, t, v = 1, 40, 17
        low = rng.random((m, t, v)) < 0.3
        s = np.where(low, rng.beta(2, 9, (m, t, v)), rng.beta(14, 2, (m, t, v)))
        anns.append(dict(frame_dir=f'v{i}', label=i, total_frames=t, img_shape=(64, 64),
                         keypoint=np.zeros((m, t, v, 2), np.float16),
                         keypoint_score=s.astype(np.float16)))
    return dict(split=dict(all=[a['frame_dir'] for a in anns]), annotations=anns)


def _skimage_otsu(scores, bins=4096):
    """skimage's Otsu on the tool's bins: 4096 equal bins of [0, 1], centres as values."""
    from skimage.filters import threshold_otsu
    counts, edges = np.histogram(scores, bins=bins, range=(0.0, 1.0))
    return float(threshold_otsu(hist=(counts, (edges[:-1] + edges[1:]) / 2)))


def _em_gmm_threshold(scores, iterations=3000):
    """(mu1 + mu2) / 2 of a two-Gaussian maximum-likelihood fit: textbook EM."""
    x = scores.astype(np.float64)
    pi, mu, var = np.array([0.5, 0.5]), np.array([0.25, 0.75]), np.array([0.02, 0.02])
    for _ in range(iterations):
        dens = pi / np.sqrt(2 * np.pi * var) * np.exp(-(x[:, None] - mu) ** 2 / (2 * var))
        r = dens / dens.sum(1, keepdims=True)
        nk = r.sum(0)
        pi, mu = nk / x.size, (r * x[:, None]).sum(0) / nk
        var = (r * (x[:, None] - mu) ** 2).sum(0) / nk
    return float(mu.mean())


def _ml_wmm_threshold(scores):
    """Where p1 f1 = p2 f2 for a two-Weibull fit by direct likelihood maximisation."""
    from scipy.optimize import brentq, minimize
    from scipy.stats import weibull_min
    x = scores[scores > 0].astype(np.float64)
    start = []
    for side in (x[x < 0.5], x[x >= 0.5]):
        shape, _, scale = weibull_min.fit(side, floc=0)
        start += [np.log(shape), np.log(scale)]
    start.append(0.0)  # logit of the low component's weight, from 0.5

    def parts(theta, s):
        p = 1 / (1 + np.exp(-theta[4]))
        return (p * weibull_min.pdf(s, np.exp(theta[0]), scale=np.exp(theta[1])),
                (1 - p) * weibull_min.pdf(s, np.exp(theta[2]), scale=np.exp(theta[3])))

    def nll(theta):
        a, b = parts(theta, x)
        return -np.log(a + b + 1e-300).sum()

    theta = minimize(nll, start, method='Nelder-Mead',
                     options=dict(maxiter=20000, maxfev=20000, xatol=1e-10, fatol=1e-10)).x
    modes = [np.exp(theta[2 * k + 1]) * (1 - 1 / np.exp(theta[2 * k])) ** (1 / np.exp(theta[2 * k]))
             for k in (0, 1)]
    return float(brentq(lambda s: np.subtract(*parts(theta, s)), modes[0], modes[1]))


def test_fit_threshold_writes_every_method(tool, tmp_path, capsys):
    data = bimodal_annotations()
    ann = tmp_path / 'ann.pkl'
    ann.write_bytes(pickle.dumps(data))
    extra = tmp_path / 'more.npy'
    np.save(extra, np.random.default_rng(1).beta(14, 2, 500).astype(np.float32))
    out = tmp_path / 'thr' / 'thresholds.json'
    assert tool.main([str(ann), str(extra), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '2540 keypoint scores (2 input(s))' in printed  # 3 * 40 * 17 + 500
    doc = json.loads(out.read_text())
    assert doc['n_scores'] == 2540 and doc['n_videos'] is None
    assert doc['inputs'] == [str(ann), str(extra)]
    scores = np.concatenate([a['keypoint_score'].ravel() for a in data['annotations']]
                            + [np.load(extra)]).astype(np.float32)
    # Expected values derived here, not by the package's fitters: Otsu by
    # skimage on the same 4096 bins, the GMM by a plain EM on the raw scores,
    # the WMM by direct maximum likelihood (scipy) and its density crossing.
    # The tool's mixtures run EM on bin centres (seen: 8e-5 and 2e-4 from these fits).
    want = dict(otsu=(_skimage_otsu(scores), 1e-12), gmm=(_em_gmm_threshold(scores), 5e-4),
                wmm=(_ml_wmm_threshold(scores), 1e-3))
    for m, (value, tol) in want.items():
        got = doc['results'][m]['threshold']
        assert got == pytest.approx(value, abs=tol), m
        assert load_threshold(str(out), m) == got
        row = next(r for r in printed.splitlines() if r.startswith(m))
        assert f'{got:.4f}' in row and 'True' in row


def test_fit_threshold_one_method_and_video_count(tool, tmp_path, capsys):
    ann = tmp_path / 'ann.pkl'
    ann.write_bytes(pickle.dumps(bimodal_annotations(4)))
    assert tool.main([str(ann), '--methods', 'otsu']) == 0
    printed = capsys.readouterr().out
    assert 'from 4 videos' in printed and 'gmm' not in printed


def test_fit_threshold_bad_input_exits_nonzero(tool, tmp_path, capsys):
    assert tool.main([str(tmp_path / 'missing.pkl')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('fit_threshold: error: ') and 'missing.pkl: no such file' in err
    assert len(err.strip().splitlines()) == 1
    flat = tmp_path / 'flat.npy'
    np.save(flat, np.full(50, 0.8, np.float32))
    assert tool.main([str(flat), '--methods', 'gmm', '--out', str(tmp_path / 'x.json')]) == 2
    assert 'all 50 scores equal 0.8' in capsys.readouterr().err
    assert not (tmp_path / 'x.json').exists()
    with pytest.raises(SystemExit):
        tool.main(['--help'])


def test_fit_threshold_empty_input_names_the_file(tool, tmp_path, capsys):
    # an annotation pickle with no videos, and one whose only person is padding
    # (all scores 0, skipped by default): the one error line names the file read
    empty = tmp_path / 'empty_split.pkl'
    with open(empty, 'wb') as f:
        pickle.dump(dict(split={}, annotations=[]), f)
    assert tool.main([str(empty)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fit_threshold: error: '), err
    assert str(empty) in err[0] and 'no keypoint scores' in err[0] and '0 videos' in err[0]
    padded = tmp_path / 'padded.pkl'
    ann = dict(frame_dir='v', label=0, img_shape=(10, 10), total_frames=2,
               keypoint=np.zeros((1, 2, 17, 2), np.float32),
               keypoint_score=np.zeros((1, 2, 17), np.float32))
    with open(padded, 'wb') as f:
        pickle.dump(dict(split={'s': ['v']}, annotations=[ann]), f)
    flat = tmp_path / 'scores.npy'
    np.save(flat, np.zeros(0, np.float32))
    assert tool.main([str(padded), str(flat)]) == 2
    # two inputs: a progress bar shares stderr; the error is its one line
    err = [ln for ln in capsys.readouterr().err.splitlines() if 'error' in ln]
    assert len(err) == 1 and str(padded) in err[0] and str(flat) in err[0], err
    assert '--keep-padding' in err[0], err
