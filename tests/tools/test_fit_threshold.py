"""tools/analysis/fit_threshold.py: the table, the JSON it writes, bad input."""
import json
import pickle

import numpy as np
import pytest

from lowlight_mm.thresholds import fit_threshold, load_threshold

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
    for m in ('otsu', 'gmm', 'wmm'):
        want = fit_threshold(scores, m).threshold
        assert doc['results'][m]['threshold'] == pytest.approx(want, abs=1e-12)
        assert load_threshold(str(out), m) == pytest.approx(want, abs=1e-12)
        row = next(r for r in printed.splitlines() if r.startswith(m))
        assert f'{want:.4f}' in row and 'True' in row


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
