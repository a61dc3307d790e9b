"""McNemar and the paired bootstrap against independent computations."""
import json
import math
import pickle

import numpy as np
import pytest
import torch

from lowlight_mm.evaluation import significance as sig


def test_mcnemar_exact_by_hand():
    # b = 2 (right under A only), c = 7 (under B only), 3 concordant clips.
    ca = np.array([1, 1, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0], bool)
    cb = np.array([0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0], bool)
    r = sig.mcnemar_exact(ca, cb)
    assert (r['b'], r['c'], r['n_discordant']) == (2, 7, 9)
    # Two-sided exact binomial: 2 * P(X <= 2), X ~ Bin(9, 1/2) (symmetric, so doubled).
    p = 2 * sum(math.comb(9, k) for k in range(3)) / 2 ** 9
    assert p == pytest.approx(92 / 512)
    assert r['p_value'] == pytest.approx(p, rel=1e-12)
    assert sig.mcnemar_exact(ca, ca)['p_value'] == 1.0


def test_mcnemar_matches_statsmodels():
    from statsmodels.stats.contingency_tables import mcnemar
    rng = np.random.default_rng(5)
    for _ in range(5):
        ca, cb = rng.random(300) < 0.43, rng.random(300) < 0.45
        r = sig.mcnemar_exact(ca, cb)
        table = [[np.sum(ca & cb), np.sum(ca & ~cb)], [np.sum(~ca & cb), np.sum(~ca & ~cb)]]
        assert r['p_value'] == pytest.approx(mcnemar(table, exact=True).pvalue, rel=1e-9)


def test_bootstrap_equals_a_loop_with_the_same_seed():
    rng = np.random.default_rng(1)
    ca, cb = rng.random(57) < 0.4, rng.random(57) < 0.55
    r = sig.paired_bootstrap(ca, cb, n_boot=500, seed=11, chunk=64)
    # Independent: one replicate at a time from the same generator.
    g = np.random.default_rng(11)
    reps = []
    for _ in range(500):
        idx = g.integers(0, 57, size=57)
        reps.append(cb[idx].sum() / 57 - ca[idx].sum() / 57)
    assert r['low'] == pytest.approx(np.percentile(reps, 2.5), abs=1e-12)
    assert r['high'] == pytest.approx(np.percentile(reps, 97.5), abs=1e-12)
    assert r['estimate'] == pytest.approx(cb.mean() - ca.mean())


def test_bootstrap_spread_matches_the_closed_form():
    # The bootstrap variance of a mean of d_i is var(d) / n (population variance).
    rng = np.random.default_rng(2)
    ca, cb = rng.random(400) < 0.42, rng.random(400) < 0.47
    d = cb.astype(float) - ca
    r = sig.paired_bootstrap(ca, cb, n_boot=20000, seed=0)
    assert r['std'] == pytest.approx(d.std() / np.sqrt(400), rel=0.03)
    half = 1.959964 * d.std() / np.sqrt(400)
    assert r['low'] == pytest.approx(d.mean() - half, abs=0.15 * half)
    assert r['high'] == pytest.approx(d.mean() + half, abs=0.15 * half)


def _dump(path, dirs, labels, preds, k=5):
    recs = []
    for d, lab, p in zip(dirs, labels, preds):
        s = torch.full((k,), 0.1)
        s[p] = 0.6
        recs.append(dict(frame_dir=d, gt_label=torch.tensor([lab]), pred_label=torch.tensor([p]),
                         pred_score=s))
    with open(path, 'wb') as f:
        pickle.dump(recs, f)
    return str(path)


def test_clip_mismatch_names_the_first_differing_clip(tmp_path):
    a = _dump(tmp_path / 'a.pkl', ['c0', 'c1', 'c2'], [0, 1, 2], [0, 1, 2])
    b = _dump(tmp_path / 'b.pkl', ['c0', 'cX', 'c2'], [0, 1, 2], [0, 1, 2])
    with pytest.raises(sig.PredictionInputError,
                       match=r"clip 'c1' \(record 1 of A\) is not in B"):
        sig.align_predictions(sig.load_predictions(a), sig.load_predictions(b))
    c = _dump(tmp_path / 'c.pkl', ['c0', 'c1', 'c2', 'c3'], [0, 1, 2, 3], [0, 1, 2, 3])
    with pytest.raises(sig.PredictionInputError, match=r"clip 'c3' \(record 3 of B\) is not in A"):
        sig.align_predictions(sig.load_predictions(a), sig.load_predictions(c))
    d = _dump(tmp_path / 'd.pkl', ['c2', 'c1', 'c0'], [2, 1, 4], [2, 1, 0])
    with pytest.raises(sig.PredictionInputError, match="clip 'c0': label 0 in A but 4 in B"):
        sig.align_predictions(sig.load_predictions(a), sig.load_predictions(d))


@pytest.mark.parametrize('bad', [float('nan'), float('inf')])
def test_a_non_finite_score_names_the_clip(tmp_path, bad):
    # np.argmax takes a NaN as the largest score: a broken record would count as predicted.
    path = _dump(tmp_path / 'a.pkl', ['c0', 'c1', 'c2'], [0, 1, 2], [0, 1, 2])
    recs = pickle.load(open(path, 'rb'))
    recs[1]['pred_score'][3] = bad
    pickle.dump(recs, open(path, 'wb'))
    with pytest.raises(sig.PredictionInputError) as e:
        sig.load_predictions(path)
    msg = str(e.value)
    assert '\n' not in msg and path in msg and "record 1 ('c1')" in msg and 'class 3' in msg


def test_compare_tool(tmp_path, capsys):
    from helpers import load_tool
    tool = load_tool('analysis/compare_pipelines.py')
    rng = np.random.default_rng(0)
    n = 60
    dirs = [f'clip{i:03d}' for i in range(n)]
    labels = rng.integers(0, 5, n)
    pa = np.where(rng.random(n) < 0.4, labels, rng.integers(0, 5, n))
    pb = np.where(rng.random(n) < 0.6, labels, pa)
    a = _dump(tmp_path / 'mb.pkl', dirs, labels, pa)
    order = rng.permutation(n)  # the same clips in another order
    b = _dump(tmp_path / 'ma.pkl', [dirs[i] for i in order], labels[order], pb[order])
    out = tmp_path / 'cmp'
    assert tool.main([a, b, '--names', 'M_b', 'M_a', '--out-dir', str(out),
                      '--n-boot', '2000']) == 0
    doc = json.load(open(out / 'compare.json'))
    assert doc['accuracy'] == {'M_b': pytest.approx(np.mean(pa == labels)),
                               'M_a': pytest.approx(np.mean(pb == labels))}
    b_, c_ = int(np.sum((pa == labels) & (pb != labels))), int(np.sum((pa != labels)
                                                                      & (pb == labels)))
    assert (doc['mcnemar']['b'], doc['mcnemar']['c']) == (b_, c_)
    assert doc['difference']['low'] <= doc['difference']['estimate'] <= doc['difference'][
        'high']
    assert doc['classes'] == ['drink', 'jump', 'pickup', 'sit down', 'stand up']
    cm = np.zeros((5, 5), int)
    np.add.at(cm, (labels, pb), 1)
    assert doc['confusion']['M_a'] == cm.tolist()
    jump = doc['per_class'][1]
    m = labels == 1
    assert jump['n_clips'] == int(m.sum())
    assert jump['accuracy']['M_a'] == pytest.approx(np.mean(pb[m] == 1))
    assert (out / 'confusion.png').is_file() and (out / 'compare.md').is_file()
    assert 'McNemar exact test' in capsys.readouterr().out
    bad = _dump(tmp_path / 'bad.pkl', dirs[:-1] + ['other'], labels, pa)
    assert tool.main([a, bad, '--names', 'M_b', 'M_a', '--out-dir', str(out)]) == 2
    assert f"clip '{dirs[-1]}'" in capsys.readouterr().err


def test_evaluation_cores_and_arid_tables_import_no_deep_learning_stack():
    import subprocess
    import sys
    from helpers import ROOT
    code = ('import sys\n'
            'import lowlight_mm.evaluation.significance, lowlight_mm.evaluation.sweep\n'
            'import lowlight_mm.evaluation.classification, lowlight_mm.datasets.arid\n'
            'print(sorted(m for m in sys.modules if m.split(".")[0] in\n'
            '      ("torch", "mmengine", "mmcv", "mmpose", "mmaction", "mmdet")))\n')
    out = subprocess.run([sys.executable, '-W', 'ignore', '-c', code], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == '[]'
