"""Readers of AlphaPose and MMPose outputs."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest

from lowlight_mm.bridge import (BridgeInputError, Detections, read_alphapose, read_mmpose,
                                read_poses)
from lowlight_mm.bridge.parsing import frame_index
from lowlight_mm.testing.poses import (alphapose_records, dump_json, mmpose_dump_samples,
                                       mmpose_video_json, openpose_dict,
                                       pose_inference_results, synthetic_tracks)


@pytest.fixture
def tracks():
    return synthetic_tracks(12, 2, missing=0.2, seed=3)


def _write(tmp_path, obj, name='r.json'):
    p = str(tmp_path / name)
    dump_json(obj, p)
    return p


def _expected(kp, sc, pr):
    """Rows (frame, person) of the present detections, frame-major."""
    p, t = np.nonzero(pr.T)[1], np.nonzero(pr.T)[0]
    return t, p, kp[p, t], sc[p, t]


def test_frame_index():
    assert frame_index('29.jpg') == 29
    assert frame_index('frame_000123.png') == 123
    assert frame_index('video_3/img_0007.jpg') == 7
    assert frame_index(42) == 42
    assert frame_index('img_0007.jpg', frame_base=1) == 6
    assert frame_index('a.jpg', {'a.jpg': 5}) == 5
    assert frame_index('dir/a.jpg', {'a.jpg': 5}) == 5
    assert frame_index('7.jpg', {'a.jpg': 5}) is None
    assert frame_index('cover.jpg') is None


def test_alphapose_fields(tmp_path, tracks):
    kp, sc, pr = tracks
    recs = alphapose_records(kp, sc, pr, tracked=True, image_name='frame_{:06d}.png')
    order = np.random.default_rng(0).permutation(len(recs))  # any record order
    det = read_alphapose(_write(tmp_path, [recs[i] for i in order]))
    t, p, ekp, esc = _expected(kp, sc, pr)
    assert isinstance(det, Detections) and len(det) == len(t) and det.layout == 'coco17'
    assert det.frame.dtype == np.int64 and det.track_ids.dtype == np.int64
    assert det.keypoints.dtype == det.scores.dtype == det.boxes.dtype == np.float32
    np.testing.assert_array_equal(det.frame, t[order])
    np.testing.assert_array_equal(det.track_ids, p[order])
    np.testing.assert_array_equal(det.keypoints, ekp[order])
    np.testing.assert_array_equal(det.scores, esc[order])
    # score = mean(c) + box + 1.25 max(c) -> the box score comes back
    np.testing.assert_allclose(det.box_scores, 0.95, atol=1e-5)
    np.testing.assert_allclose(det.boxes[:, :2], ekp[order].min(1), atol=1e-4)
    assert det.num_invalid == 0 and det.source.endswith('r.json')


@pytest.mark.parametrize('idx', [[0.0], [[0.0], [0.0]], 0.5])
def test_untracked_idx_is_unknown(tmp_path, tracks, idx):
    recs = alphapose_records(*tracks, tracked=False)
    for r in recs:
        r['idx'] = idx
    det = read_alphapose(_write(tmp_path, recs))
    assert (det.track_ids == -1).all() and not det.has_track_ids


def test_int_image_ids_and_missing_box(tmp_path, tracks):
    kp, sc, pr = tracks
    recs = alphapose_records(kp, sc, pr)
    for r in recs:
        r['image_id'] = int(r['image_id'].split('.')[0])  # AlphaPose --eval
        del r['box']
        del r['score']
    det = read_alphapose(_write(tmp_path, recs))
    t, _, ekp, esc = _expected(kp, sc, pr)
    np.testing.assert_array_equal(det.frame, t)
    np.testing.assert_allclose(det.boxes[:, :2], ekp.min(1), atol=1e-4)
    np.testing.assert_allclose(det.boxes[:, 2:], ekp.max(1) - ekp.min(1), atol=1e-4)
    np.testing.assert_allclose(det.box_scores, esc.mean(1), rtol=1e-6)


def test_frame_map_and_base(tmp_path, tracks):
    recs = alphapose_records(*tracks, image_name='img_{:04d}.jpg')
    p = _write(tmp_path, recs)
    base = read_alphapose(p)
    names = sorted({r['image_id'] for r in recs})
    fmap = {n: 100 + i for i, n in enumerate(names)}
    np.testing.assert_array_equal(read_alphapose(p, frame_map=fmap).frame, base.frame + 100)
    del fmap[names[3]]
    with pytest.raises(BridgeInputError, match=f"'{names[3]}' is not in the frame map"):
        read_alphapose(p, frame_map=fmap)
    with pytest.raises(BridgeInputError, match=r"'img_0000.jpg' gives frame -1 \(< 0\)"):
        read_alphapose(p, frame_base=1)
    for r in recs:  # numbered from 1, as ffmpeg's frame_%d names
        r['image_id'] = f'img_{frame_index(r["image_id"]) + 1:04d}.jpg'
    p1 = _write(tmp_path, recs, 'r1.json')
    np.testing.assert_array_equal(read_alphapose(p1, frame_base=1).frame, base.frame)


def test_poseflow_dict_with_new_pid(tmp_path, tracks):
    recs = alphapose_records(*tracks)
    flow = {}
    for r in recs:
        flow.setdefault(r['image_id'], []).append(
            dict(keypoints=r['keypoints'], scores=r['score'], new_pid=r['idx'] + 1))
    det = read_alphapose(_write(tmp_path, flow))
    _, p, ekp, _ = _expected(*tracks)
    np.testing.assert_array_equal(det.track_ids, p + 1)
    np.testing.assert_array_equal(det.keypoints, ekp)


@pytest.mark.parametrize('form', ['cmu', 'open'])
def test_openpose_formats(tmp_path, tracks, form):
    kp, sc, pr = tracks
    det = read_alphapose(_write(tmp_path, openpose_dict(kp, sc, pr, form)))
    assert det.layout == 'openpose18' and det.num_keypoints == 18
    coco = det.to_coco17()
    t, _, ekp, esc = _expected(kp, sc, pr)
    np.testing.assert_array_equal(coco.frame, t)
    np.testing.assert_allclose(coco.keypoints, ekp, rtol=1e-6)
    np.testing.assert_allclose(coco.scores, esc, rtol=1e-6)


@pytest.mark.parametrize('k,layout', [(26, 'halpe26'), (133, 'coco_wholebody133'),
                                      (136, 'halpe136')])
def test_wider_layouts(tmp_path, k, layout):
    kp, sc, pr = synthetic_tracks(6, 2, num_keypoints=k, seed=k)
    det = read_alphapose(_write(tmp_path, alphapose_records(kp, sc, pr)))
    assert det.layout == layout and det.keypoints.shape[1:] == (k, 2)
    coco = det.to_coco17()
    assert coco.layout == 'coco17'
    np.testing.assert_array_equal(coco.keypoints, det.keypoints[:, :17])


def test_only_non_finite_values_are_invalid_and_each_is_counted(tmp_path, tracks):
    # Heatmap and SimCC models report peak values, not probabilities: their most
    # confident joints score above 1. A finite joint off the image is kept on
    # every side alike (x < 0 as x > width). Only NaN/inf is replaced, and counted.
    from lowlight_mm.bridge.skeleton import build_annotation
    recs = alphapose_records(*tracks)
    recs[0]['keypoints'][0] = float('nan')     # x of joint 0: invalid
    recs[0]['keypoints'][4] = -3.0             # y of joint 1: kept
    recs[0]['keypoints'][6] = 1e4              # x of joint 2, far right of the frame: kept
    recs[1]['keypoints'][2] = 1.5              # score of joint 0 (a heatmap peak): kept
    recs[2]['keypoints'][5] = -0.1             # score of joint 1: kept as given
    recs[3]['keypoints'][8] = float('nan')     # score of joint 2: invalid
    recs[3]['keypoints'][11] = float('inf')    # score of joint 3: invalid
    path = _write(tmp_path, recs)
    det = read_alphapose(path)
    assert det.num_invalid == 3
    assert det.scores[0, 0] == 0 and det.keypoints[0, 0, 0] == 0
    assert det.scores[3, 2] == 0 and det.scores[3, 3] == 0
    assert det.keypoints[0, 1, 1] == -3.0 and det.keypoints[0, 2, 0] == 1e4
    assert det.scores[0, 1] > 0 and det.scores[0, 2] > 0
    assert det.scores[1, 0] == np.float32(1.5) and det.scores[2, 1] == np.float32(-0.1)
    assert np.isfinite(det.keypoints).all() and np.isfinite(det.scores).all()
    _, stats = build_annotation(det, 'v', img_shape=(240, 320))
    assert stats.invalid_keypoints == 3


def test_mmpose_scores_above_one_are_kept(tmp_path, tracks):
    kp, sc, pr = tracks
    sc = sc * 0 + 2.5  # SimCC peak values
    kp = kp.copy()
    p, t = np.argwhere(pr)[0]
    kp[p, t, 0, 0] = -7.0  # a finite joint left of the frame
    det = read_mmpose(_write(tmp_path, mmpose_video_json(kp, sc, pr)))
    assert det.num_invalid == 0 and det.source_scores is None
    np.testing.assert_allclose(det.scores, 2.5)
    assert (det.keypoints == -7.0).sum() == 1


def test_empty_file(tmp_path):
    # a video without a person is "[]"; 0 bytes is a torn write (tests/bridge/test_torn_files.py)
    p = tmp_path / 'e.json'
    p.write_text('[]')
    det = read_alphapose(str(p))
    assert len(det) == 0 and det.keypoints.shape == (0, 17, 2)


def test_malformed_json_names_file_record_and_field(tmp_path, tracks):
    recs = alphapose_records(*tracks)[:3]
    text = json.dumps(recs)
    bad = text.replace(f'"score": {json.dumps(recs[1]["score"])}', '"score": 2.5.3', 1)
    assert bad != text
    p = tmp_path / 'bad.json'
    p.write_text(bad)
    with pytest.raises(BridgeInputError) as e:
        read_alphapose(str(p))
    msg = str(e.value)
    assert str(p) in msg and "record 1, field 'score'" in msg and 'malformed JSON' in msg
    assert e.value.record == 1 and e.value.field == 'score'


def test_truncated_json(tmp_path, tracks):
    text = json.dumps(alphapose_records(*tracks)[:4])
    p = tmp_path / 'cut.json'
    p.write_text(text[:len(text) * 3 // 4])
    with pytest.raises(BridgeInputError, match=r'cut.json: record [0-3].*malformed JSON'):
        read_alphapose(str(p))


def test_missing_field(tmp_path, tracks):
    recs = alphapose_records(*tracks)
    del recs[2]['keypoints']
    with pytest.raises(BridgeInputError, match=r"record 2, field 'keypoints': missing field"):
        read_alphapose(_write(tmp_path, recs))


def test_wrong_types(tmp_path, tracks):
    recs = alphapose_records(*tracks)
    recs[3]['keypoints'][7] = 'x'
    with pytest.raises(BridgeInputError, match=r"record 3, field 'keypoints': expected"):
        read_alphapose(_write(tmp_path, recs))
    recs = alphapose_records(*tracks)
    recs[1]['box'] = [1, 2, 3]
    with pytest.raises(BridgeInputError, match=r"record 1, field 'box'"):
        read_alphapose(_write(tmp_path, recs))
    recs = alphapose_records(*tracks)
    recs[4]['image_id'] = 'cover.jpg'
    with pytest.raises(BridgeInputError, match=r"record 4, field 'image_id': 'cover.jpg' "
                                               'has no trailing frame number'):
        read_alphapose(_write(tmp_path, recs))
    with pytest.raises(BridgeInputError, match='expected a list of AlphaPose records'):
        read_alphapose(_write(tmp_path, 'hello'))


def test_unsupported_keypoint_count(tmp_path):
    recs = [dict(image_id='0.jpg', keypoints=[1.0, 2.0, 0.5] * 20, score=1.0, box=[0, 0, 1, 1])]
    with pytest.raises(BridgeInputError) as e:
        read_alphapose(_write(tmp_path, recs))
    assert '20 keypoints per person is none of the supported layouts' in str(e.value)
    assert '26 (halpe26)' in str(e.value) and "record 0, field 'keypoints'" in str(e.value)


def test_mixed_keypoint_counts(tmp_path, tracks):
    recs = alphapose_records(*tracks)
    recs[5]['keypoints'] = recs[5]['keypoints'] + [1.0, 1.0, 0.5] * 9
    with pytest.raises(BridgeInputError, match=r"record 5, field 'keypoints'.*differs"):
        read_alphapose(_write(tmp_path, recs))


def test_unreadable_file(tmp_path):
    with pytest.raises(BridgeInputError, match='nope.json: cannot read'):
        read_alphapose(str(tmp_path / 'nope.json'))


# ---------------------------------------------------------------------------
# MMPose
# ---------------------------------------------------------------------------
def _check_mmpose(det, kp, sc, pr):
    t, _, ekp, esc = _expected(kp, sc, pr)
    np.testing.assert_array_equal(det.frame, t)
    np.testing.assert_allclose(det.keypoints, ekp, rtol=1e-6)
    np.testing.assert_allclose(det.scores, esc, rtol=1e-6)
    # xyxy in MMPose, xywh here
    np.testing.assert_allclose(det.boxes[:, :2], ekp.min(1), atol=1e-3)
    np.testing.assert_allclose(det.boxes[:, 2:], ekp.max(1) - ekp.min(1), atol=1e-3)


def test_mmpose_inferencer_video_json(tmp_path, tracks):
    p = _write(tmp_path, mmpose_video_json(*tracks))
    det = read_mmpose(p)
    _check_mmpose(det, *tracks)
    np.testing.assert_allclose(det.box_scores, 0.95, rtol=1e-6)
    assert (det.track_ids == -1).all()
    auto = read_poses(p)
    np.testing.assert_array_equal(auto.keypoints, det.keypoints)


def test_mmpose_per_image_folder(tmp_path, tracks):
    kp, sc, pr = tracks
    folder = tmp_path / 'vid'
    folder.mkdir()
    for frame in mmpose_video_json(kp, sc, pr):
        dump_json(frame['instances'], str(folder / f'img_{frame["frame_id"]:05d}.json'))
    _check_mmpose(read_poses(str(folder)), kp, sc, pr)


def test_mmpose_dump_pickle(tmp_path, tracks):
    p = str(tmp_path / 'dump.pkl')
    with open(p, 'wb') as f:
        pickle.dump(mmpose_dump_samples(*tracks), f)
    _check_mmpose(read_poses(p), *tracks)


def test_pose_inference_results(tracks):
    kp, sc, pr = tracks
    pr = pr.copy()
    pr[:, 4] = False  # a frame without people: pose_inference's placeholder dict
    det = read_mmpose(pose_inference_results(kp, sc, pr))
    _check_mmpose(det, kp, sc, pr)
    assert 4 not in det.frame


def test_mmpose_errors(tmp_path):
    p = _write(tmp_path, [dict(frame_id=0, instances=[dict(bbox=[[0, 0, 1, 1]])])])
    with pytest.raises(BridgeInputError, match=r"record 0, field 'keypoints': instance 0"):
        read_mmpose(p)
    p = _write(tmp_path, {'a': 1})
    with pytest.raises(BridgeInputError, match='expected a list of'):
        read_mmpose(p)
    with pytest.raises(BridgeInputError, match='record 1'):
        read_mmpose([dict(keypoints=np.zeros((1, 17, 2))), 'x'])


def test_take_and_to_coco17(tmp_path):
    kp, sc, pr = synthetic_tracks(5, 2, num_keypoints=26)
    det = read_alphapose(_write(tmp_path, alphapose_records(kp, sc, pr)))
    sub = det.take(det.track_ids == 1)
    assert len(sub) == 5 and (sub.track_ids == 1).all()
    assert sub.to_coco17().keypoints.shape == (5, 17, 2)
    assert Detections.empty('halpe26').keypoints.shape == (0, 26, 2)
    assert osp.basename(det.source) == 'r.json'


def test_json_is_parsed_by_orjson_and_the_stdlib_is_the_fallback(tmp_path, tracks, monkeypatch):
    # The parser bounds the bridge's throughput (docs/benchmarks.md): orjson when it is
    # installed (requirements/optional.txt), the same Detections from json without it.
    import orjson

    from lowlight_mm.bridge import parsing
    recs = alphapose_records(*tracks)
    path = _write(tmp_path, recs)
    calls = []
    real = orjson.loads
    monkeypatch.setattr(parsing, 'orjson', type('Spy', (), {
        'loads': staticmethod(lambda b: calls.append(1) or real(b)),
        'JSONDecodeError': orjson.JSONDecodeError}))
    fast = read_alphapose(path)
    assert calls == [1]
    monkeypatch.setattr(parsing, 'orjson', None)  # not installed
    slow = read_alphapose(path)
    for name in ('frame', 'keypoints', 'scores', 'boxes', 'box_scores', 'track_ids'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    np.testing.assert_allclose(fast.keypoints[0].ravel()[:2], recs[0]['keypoints'][:2], rtol=1e-7)


def test_nan_literals_and_syntax_errors_read_as_before_with_orjson(tmp_path, tracks):
    # orjson refuses NaN/Infinity, which Python's json writes: the stdlib takes over.
    recs = alphapose_records(*tracks)
    recs[0]['keypoints'][2] = float('nan')
    det = read_alphapose(_write(tmp_path, recs))
    assert det.num_invalid == 1 and np.isnan(det.raw_scores[0, 0])
    bad = tmp_path / 'bad.json'
    bad.write_text(json.dumps(recs[:3])[:-40] + '}}]')
    with pytest.raises(BridgeInputError, match=r'bad.json: record 2.*malformed JSON'):
        read_alphapose(str(bad))
