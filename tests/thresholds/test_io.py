"""load_keypoint_scores on every input format, built here."""
import json
import pickle

import numpy as np
import pytest

from lowlight_mm.thresholds import ScoreInputError, load_keypoint_scores


def _rng(seed=0):
    return np.random.default_rng(seed)


def mmaction_annotation(name, m, t, v=17, seed=0):
    rng = _rng(seed)
    return dict(frame_dir=name, label=0, img_shape=(480, 640), original_shape=(480, 640),
                total_frames=t, keypoint=rng.random((m, t, v, 2)).astype(np.float16) * 400,
                keypoint_score=rng.uniform(0.01, 1, (m, t, v)).astype(np.float16))


def test_mmaction_pickle_skips_padding(tmp_path):
    a = mmaction_annotation('v1', 2, 5)
    a['keypoint_score'][1, 3:] = 0  # person 2 absent from frames 3-4: padding
    a['keypoint_score'][0, 0, 4] = 0  # one undetected joint: a real 0, kept
    b = mmaction_annotation('v2', 1, 4, seed=1)
    path = tmp_path / 'ann.pkl'
    with open(path, 'wb') as f:
        pickle.dump(dict(split=dict(train=['v1', 'v2']), annotations=[a, b]), f)
    got = load_keypoint_scores(str(path))
    keep = np.ones((2, 5), bool)
    keep[1, 3:] = False
    want = np.concatenate([a['keypoint_score'][keep].ravel(),
                           b['keypoint_score'].ravel()]).astype(np.float32)
    np.testing.assert_array_equal(got.scores, want)
    assert got.scores.dtype == np.float32
    assert got.n == (2 * 5 - 2) * 17 + 4 * 17
    assert got.n_videos == 2
    assert got.sources[0].format == 'mmaction_pkl'
    assert load_keypoint_scores(str(path), skip_padding=False).n == 2 * 5 * 17 + 4 * 17


def test_mmaction_bare_list_and_bad_annotation(tmp_path):
    a = mmaction_annotation('v1', 1, 3)
    p = tmp_path / 'list.pkl'
    p.write_bytes(pickle.dumps([a, a]))
    assert load_keypoint_scores(p).n_videos == 2
    bad = dict(a)
    bad['keypoint_score'] = np.zeros((3, 17))  # 2-D
    p.write_bytes(pickle.dumps(dict(annotations=[a, bad])))
    with pytest.raises(ScoreInputError, match=r"list.pkl: annotation 1 \(v1\): 'keypoint_score' "
                                              r'must be a numeric \(M, T, V\) array'):
        load_keypoint_scores(str(p))
    del bad['keypoint_score']
    p.write_bytes(pickle.dumps(dict(annotations=[a, bad])))
    with pytest.raises(ScoreInputError, match="annotation 1 .*no 'keypoint_score'"):
        load_keypoint_scores(str(p))


def alphapose_records(n, k, seed=0):
    rng = _rng(seed)
    kp = rng.uniform(5, 300, (n, k, 3))
    kp[..., 2] = rng.uniform(0.05, 1, (n, k))
    recs = [dict(image_id=f'{i // 2}.jpg', category_id=1, keypoints=kp[i].ravel().tolist(),
                 score=float(kp[i, :, 2].mean() + 1.9), box=[1, 2, 30, 60], idx=[0.0])
            for i in range(n)]
    return recs, kp[..., 2]


def test_alphapose_json_third_values(tmp_path):
    recs, conf = alphapose_records(6, 17)
    p = tmp_path / 'alphapose-results.json'
    p.write_text(json.dumps(recs))
    got = load_keypoint_scores(str(p))
    np.testing.assert_allclose(got.scores, conf.ravel().astype(np.float32))
    assert got.sources[0].format == 'alphapose_json' and got.n_videos == 1
    # Halpe-26: only the 17 COCO joints by default, all 26 on request.
    recs, conf = alphapose_records(4, 26, seed=1)
    p.write_text(json.dumps(recs))
    np.testing.assert_allclose(load_keypoint_scores(str(p)).scores,
                               conf[:, :17].ravel().astype(np.float32))
    assert load_keypoint_scores(str(p), coco17=False).n == 4 * 26


def test_alphapose_bad_record_names_file_and_record(tmp_path):
    recs, _ = alphapose_records(3, 17)
    del recs[2]['keypoints']
    p = tmp_path / 'broken.json'
    p.write_text(json.dumps(recs))
    with pytest.raises(ScoreInputError, match="broken.json: record 2, field 'keypoints'"):
        load_keypoint_scores(str(p))


def test_mmpose_inferencer_json_and_dump_pickle(tmp_path):
    rng = _rng(3)
    sc = rng.uniform(0.01, 1, (3, 2, 17)).astype(np.float32)  # frames, persons, joints
    kp = rng.uniform(0, 200, (3, 2, 17, 2)).astype(np.float32)
    video = [dict(frame_id=f, instances=[
        dict(keypoints=kp[f, i].tolist(), keypoint_scores=sc[f, i].tolist(),
             bbox=[[0, 0, 10, 10]], bbox_score=0.9) for i in range(2)]) for f in range(3)]
    pj = tmp_path / 'results_video.json'
    pj.write_text(json.dumps(video))
    got = load_keypoint_scores(str(pj))
    np.testing.assert_allclose(got.scores, sc.ravel(), rtol=1e-6)
    assert got.sources[0].format == 'mmpose_json'

    dump = [dict(img_path=f'frames/img_{f:05d}.jpg', pred_instances=dict(
        keypoints=kp[f], keypoint_scores=sc[f], bboxes=np.zeros((2, 4), np.float32),
        bbox_scores=np.ones(2, np.float32))) for f in range(3)]
    pd = tmp_path / 'dump.pkl'
    pd.write_bytes(pickle.dumps(dump))
    got = load_keypoint_scores(str(pd))
    np.testing.assert_array_equal(got.scores, sc.ravel())
    assert got.sources[0].format == 'mmpose'


def test_npy_and_several_inputs_in_order(tmp_path):
    a = _rng(4).random((10, 3)).astype(np.float64)
    pa = tmp_path / 'a.npy'
    np.save(pa, a)
    recs, conf = alphapose_records(2, 17)
    pj = tmp_path / 'b.json'
    pj.write_text(json.dumps(recs))
    got = load_keypoint_scores([str(pa), str(pj)])
    np.testing.assert_allclose(got.scores, np.concatenate([a.ravel(), conf.ravel()]),
                               rtol=1e-6)
    assert [s.n_scores for s in got.sources] == [30, 34]
    assert got.n_videos is None  # a .npy cannot say how many videos it holds
    np.testing.assert_array_equal(np.asarray(got), got.scores)


def test_bad_paths(tmp_path):
    with pytest.raises(ScoreInputError, match='nope.pkl: no such file'):
        load_keypoint_scores(str(tmp_path / 'nope.pkl'))
    (tmp_path / 'x.csv').write_text('0.1\n')
    with pytest.raises(ScoreInputError, match=r"x.csv: unknown score file type '.csv'"):
        load_keypoint_scores(str(tmp_path / 'x.csv'))
    (tmp_path / 'junk.pkl').write_bytes(b'not a pickle')
    with pytest.raises(ScoreInputError, match='junk.pkl: cannot read the pickle'):
        load_keypoint_scores(str(tmp_path / 'junk.pkl'))
    with pytest.raises(ScoreInputError, match='no score files'):
        load_keypoint_scores([])


def _with_nans(conf, n_nan, seed=0):
    """``conf`` with ``n_nan`` entries set to NaN at random places."""
    conf = conf.copy()
    idx = np.random.default_rng(seed).choice(conf.size, n_nan, replace=False)
    conf.reshape(-1)[idx] = np.nan
    return conf


def _nan_inputs(tmp_path):
    """Every input format, each holding NaN (and out-of-range) scores, and the
    valid scores each must give under nan_policy='omit'."""
    out = {}
    # AlphaPose JSON: 200 records x 17 joints = 3400 scores, 200 of them NaN.
    recs, conf = alphapose_records(200, 17, seed=5)
    bad = _with_nans(conf, 200, seed=1)
    for r, c in zip(recs, bad):
        kp = np.asarray(r['keypoints']).reshape(17, 3)
        kp[:, 2] = c
        # JSON has no NaN literal; Python writes one, as AlphaPose's json.dump does.
        r['keypoints'] = kp.ravel().tolist()
    p = tmp_path / 'alphapose-results.json'
    p.write_text(json.dumps(recs))
    out['alphapose'] = (p, bad, 200)
    # MMPose inferencer JSON and --dump pickle: 3 frames x 2 persons x 17.
    rng = _rng(3)
    sc = _with_nans(rng.uniform(0.01, 1, (3, 2, 17)).astype(np.float32), 5)
    sc[0, 0, 0] = 1.5  # out of range too
    kp = rng.uniform(0, 200, (3, 2, 17, 2)).astype(np.float32)
    video = [dict(frame_id=f, instances=[
        dict(keypoints=kp[f, i].tolist(), keypoint_scores=sc[f, i].tolist(),
             bbox=[[0, 0, 10, 10]], bbox_score=0.9) for i in range(2)]) for f in range(3)]
    pj = tmp_path / 'results_video.json'
    pj.write_text(json.dumps(video))
    out['mmpose_json'] = (pj, sc, 6)
    dump = [dict(img_path=f'frames/img_{f:05d}.jpg', pred_instances=dict(
        keypoints=kp[f], keypoint_scores=sc[f], bboxes=np.zeros((2, 4), np.float32),
        bbox_scores=np.ones(2, np.float32))) for f in range(3)]
    pd = tmp_path / 'dump.pkl'
    pd.write_bytes(pickle.dumps(dump))
    out['dump'] = (pd, sc, 6)
    # MMAction2 pickle and .npy.
    a = mmaction_annotation('v1', 1, 6)
    a['keypoint_score'] = _with_nans(a['keypoint_score'], 4)
    a['keypoint_score'][0, 0, 1] = -0.25
    pk = tmp_path / 'ann.pkl'
    pk.write_bytes(pickle.dumps(dict(annotations=[a])))
    out['mmaction'] = (pk, a['keypoint_score'].astype(np.float32), 5)
    arr = _with_nans(_rng(9).random(40), 3)
    arr[7] = np.inf
    pn = tmp_path / 'scores.npy'
    np.save(pn, arr)
    out['npy'] = (pn, arr, 4)
    return out


@pytest.mark.parametrize('fmt', ['alphapose', 'mmpose_json', 'dump', 'mmaction', 'npy'])
def test_nan_policy_applies_to_every_format(tmp_path, fmt):
    """NaN/inf and out-of-range scores are never silently turned into 0:
    'raise' names the file and the count, 'omit' drops exactly them and
    counts them (the AlphaPose reader zeroes them for the skeleton, which
    made a NaN count as a confident 0 before)."""
    path, raw, n_bad = _nan_inputs(tmp_path)[fmt]
    with pytest.raises(ScoreInputError, match=rf'{path.name}: {n_bad} of {raw.size} '
                                              r'keypoint scores are NaN/inf or outside'):
        load_keypoint_scores(str(path))
    got = load_keypoint_scores(str(path), nan_policy='omit')
    flat = raw.astype(np.float64).ravel()
    want = flat[np.isfinite(flat) & (flat >= 0) & (flat <= 1)]
    assert want.size == raw.size - n_bad
    np.testing.assert_allclose(got.scores, want, rtol=1e-6)
    assert got.n == raw.size - n_bad
    assert got.sources[0].n_scores == raw.size - n_bad
    assert got.sources[0].n_invalid == n_bad
    assert got.n_invalid == n_bad
