"""ActionStream on rendered toy videos: ids across a crossing, the offline path's labels, gaps."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest

from helpers import ROOT, load_tool
from lowlight_mm.apis.stream import ActionModel, ActionStream, boxes_from_keypoints
from lowlight_mm.testing.videos import (ToyActor, boxes_records, render_toy_frames,
                                            write_video)
from toy_models import (TOY_ACTION_CONFIG, TOY_POSE_CONFIG, save_random_action_checkpoint,
                        save_random_pose_checkpoint)

KEYS = {'id', 'bbox', 'keypoints', 'scores', 'action', 'action_prob', 'velocity', 'action_age'}


@pytest.fixture(scope='module')
def models(tmp_path_factory):
    from lowlight_mm.apis.inference import BatchTopdownPose
    d = tmp_path_factory.mktemp('stream_models')
    pose_ckpt = save_random_pose_checkpoint(d / 'pose.pth')
    act_ckpt = save_random_action_checkpoint(d / 'act.pth')
    return dict(pose=BatchTopdownPose(TOY_POSE_CONFIG, pose_ckpt), pose_ckpt=pose_ckpt,
                act_ckpt=act_ckpt, dir=d)


def _xyxy(xywh):
    return np.concatenate([xywh[..., :2], xywh[..., :2] + xywh[..., 2:]], -1)


def _hook(truth):
    def hook(i, _):
        b = _xyxy(truth.boxes[:, i])
        return np.concatenate([b, np.ones((len(b), 1), np.float32)], 1)
    return hook


class TruthPose:
    """A stand-in pose model that returns the rendered joints of each box's person.

    A random-weight pose model puts every joint near the box centre, so its
    poses carry no shape and OKS would compare box centres only; real poses
    (these) are what the tracker is built for.
    """
    num_keypoints = 17

    def __init__(self, truth, scores=0.9):
        # scores: one value, or (P,) per person, or a callable (frame, person) -> score
        self.truth, self.frame, self.scores = truth, 0, scores

    def _score(self, person):
        if callable(self.scores):
            return self.scores(self.frame, person)
        return float(np.broadcast_to(self.scores, (self.truth.keypoints.shape[0],))[person])

    def __call__(self, images, boxes):
        from lowlight_mm.apis.inference import PosePrediction
        out = []
        for b in boxes:
            ref = _xyxy(self.truth.boxes[:, self.frame])
            centre = (b[:, None, :2] + b[:, None, 2:4]) / 2
            ref_c = (ref[None, :, :2] + ref[None, :, 2:]) / 2
            who = np.abs(centre - ref_c).sum(-1).argmin(1).tolist() if len(b) else []
            sc = np.array([[self._score(p)] * 17 for p in who], np.float32).reshape(-1, 17)
            out.append(PosePrediction(self.truth.keypoints[who, self.frame], sc,
                                      b[:, :4].copy(), b[:, 4].copy()))
            self.frame += 1
        return out


def test_track_ids_survive_a_crossing():
    # two people walk past each other (different heights, so their boxes differ)
    toy = render_toy_frames([ToyActor('drink', (0.15, 0.85), height=0.75),
                             ToyActor('jump', (0.85, 0.15), height=0.5)], 20, seed=4)
    rec = ActionStream(None, TruthPose(toy), boxes_hook=_hook(toy))
    owner = {}
    for ev in rec(toy.frames):
        assert set(ev) >= {'frame', 'time', 'tracks', 'timing'}
        assert len(ev['tracks']) == 2
        for tr in ev['tracks']:
            assert set(tr) == KEYS and len(tr['keypoints']) == 17 and len(tr['scores']) == 17
            # the rendered person this box is
            person = int(np.argmin(np.abs(_xyxy(toy.boxes[:, ev['frame']]) -
                                          np.array(tr['bbox'])).sum(1)))
            owner.setdefault(tr['id'], set()).add(person)
    assert len(owner) == 2 and sorted(len(v) for v in owner.values()) == [1, 1]
    # velocity in px/s: person 0 walks 0.7 * 320 px in 19 frames at 30 fps (to the right)
    v0 = [t['velocity'][0] for t in ev['tracks'] if owner[t['id']] == {0}][0]
    assert v0 == pytest.approx(0.7 * 320 / 19 * 30, rel=0.25)


def _follow_box(kp, w, h, scale=1.25):
    """The follow rule worked out by hand: the joints' box, x1.25 about its centre, clipped."""
    lo, hi = kp.min(0), kp.max(0)
    c, half = (lo + hi) / 2, (hi - lo) * scale / 2
    return np.array([max(c[0] - half[0], 0), max(c[1] - half[1], 0),
                     min(c[0] + half[0], w), min(c[1] + half[1], h)])


def test_detector_every_k_frames_and_boxes_follow_poses():
    toy = render_toy_frames([ToyActor('sit down', (0.5, 0.5))], 7, seed=5)
    calls = []

    def det(images):
        calls.append(len(images))
        b = _xyxy(toy.boxes[:, len(calls) and [0, 3, 6][len(calls) - 1]])
        return [np.concatenate([b, np.full((len(b), 1), 0.95, np.float32)], 1)]

    rec = ActionStream(det, TruthPose(toy), det_every=3)
    events = list(rec(toy.frames))
    assert len(calls) == 3 and rec.stats['detections'] == 3  # frames 0, 3, 6
    for prev, ev in zip(events, events[1:]):
        if ev['frame'] % 3:
            want = _follow_box(np.array(prev['tracks'][0]['keypoints']), 320, 240)
            np.testing.assert_allclose(ev['tracks'][0]['bbox'], want, atol=1e-3)
        else:  # the detection wins the NMS against the followed box (0.95 > 0.9)
            np.testing.assert_allclose(ev['tracks'][0]['bbox'],
                                       _xyxy(toy.boxes[0, ev['frame']]), atol=1e-4)
    assert len({t['id'] for e in events for t in e['tracks']}) == 1


def test_boxes_from_keypoints_hand_worked():
    kp = np.array([[[10, 20], [30, 60], [300, 5], [50, 40]],
                   [[0, 0], [1, 1], [2, 2], [3, 3]]], np.float32)
    sc = np.array([[0.9, 0.6, 0.4, 0.8],     # joint 2 is not confident: left out
                   [0.9, 0.1, 0.2, 0.3]], np.float32)  # 1 of 4 confident: no box
    boxes, ok = boxes_from_keypoints(kp, sc, (50, 55))
    assert ok.tolist() == [True, False]
    # joints 0, 1, 3: x 10..50, y 20..60; centre (30, 40), half (25, 25) -> clipped to w 55, h 50
    np.testing.assert_allclose(boxes[0], [5, 15, 55, 50, (0.9 + 0.6 + 0.8) / 3], rtol=1e-6)
    assert (boxes[1] == 0).all()


def test_weak_pose_triggers_detection_on_the_next_frame():
    toy = render_toy_frames([ToyActor('drink', (0.5, 0.5))], 9, seed=3)
    calls = []

    def det(images):
        i = [0, 3, 5][len(calls)]
        calls.append(i)
        b = _xyxy(toy.boxes[:, i])
        return [np.concatenate([b, np.ones((len(b), 1), np.float32)], 1)]

    # confident except on frame 2: no box follows it, so frame 3 detects, then frame 5 (3 + 2)
    pose = TruthPose(toy, scores=lambda f, p: 0.1 if f == 2 else 0.9)
    events = list(ActionStream(det, pose, det_every=5)(toy.frames[:6]))
    assert len(calls) == 3 and [e['frame'] for e in events] == list(range(6))
    assert len({t['id'] for e in events for t in e['tracks']}) == 1


def test_person_walking_in_is_found_within_det_every():
    # person 1 enters at frame 3; the detector sees whoever is in the frame
    toy = render_toy_frames([ToyActor('drink', (0.25, 0.25)), ToyActor('jump', (0.75, 0.75))],
                            12, seed=9)
    enter, k = 3, 5

    def det(images):
        b = _xyxy(toy.boxes[:, det.frame])
        b = b[:1] if det.frame < enter else b
        return [np.concatenate([b, np.full((len(b), 1), 0.95, np.float32)], 1)]

    pose = TruthPose(toy)

    def frames():
        for i, f in enumerate(toy.frames):
            det.frame = i
            yield f
    events = list(ActionStream(det, pose, det_every=k)(frames()))
    counts = [len(e['tracks']) for e in events]
    first = counts.index(2)
    assert counts[:enter] == [1] * enter and enter <= first < enter + k
    assert first == 5  # the next scheduled detection (frame 5)
    assert all(c == 2 for c in counts[first:])  # then followed, not lost


def test_detections_and_followed_boxes_merge_by_nms():
    toy = render_toy_frames([ToyActor('drink', (0.25, 0.25)), ToyActor('jump', (0.75, 0.75))],
                            4, seed=2)

    def det(images):
        # frame 0: both people; frame 2: only person 0, 2 px off its followed box
        if det.calls == 0:
            b = _xyxy(toy.boxes[:, 0])
        else:
            b = _follow_box(toy.keypoints[0, 1], 320, 240)[None].astype(np.float32) + 2
        det.calls += 1
        return [np.concatenate([b, np.full((len(b), 1), 0.95, np.float32)], 1)]
    det.calls = 0
    events = list(ActionStream(det, TruthPose(toy), det_every=2)(toy.frames[:3]))
    assert det.calls == 2
    # frame 2: the detection of person 0 replaces its followed box, person 1 keeps its own
    assert len(events[2]['tracks']) == 2
    ids = {t['id'] for e in events for t in e['tracks']}
    assert len(ids) == 2
    np.testing.assert_allclose(events[2]['tracks'][0]['bbox'],
                               _follow_box(toy.keypoints[0, 1], 320, 240) + 2, atol=1e-3)


def test_nms_hand_worked():
    from lowlight_mm.apis.stream import nms
    b = np.array([[0, 0, 10, 10, 0.5], [1, 0, 11, 10, 0.9], [20, 20, 30, 30, 0.7],
                  [0, 0, 10, 10, 0.9]], np.float32)
    # box 1 (0.9) first; box 3 ties it (0.9) and overlaps it by IoU 90/110 = 0.82: dropped;
    # box 0 the same; box 2 is apart
    assert nms(b, 0.5).tolist() == [1, 2]
    assert nms(b, 0.85).tolist() == [1, 3, 2]  # 0.82 <= 0.85: kept; box 0 vs 3 IoU 1


def test_max_persons_keeps_the_best_scoring():
    toy = render_toy_frames([ToyActor('drink', (0.2, 0.2)), ToyActor('jump', (0.5, 0.5)),
                             ToyActor('pickup', (0.8, 0.8))], 6, seed=1)
    hook = _hook(toy)

    def boxes(i, _):  # unsorted, as a user's hook may give them
        b = hook(i, None)
        b[:, 4] = [0.5, 0.9, 0.8]
        return b
    rec = ActionStream(None, TruthPose(toy), det_every=3, boxes_hook=boxes, max_persons=2)
    for ev in rec(toy.frames):  # persons 1 and 2 (x 0.5 and 0.8), detection and follow frames
        xs = sorted(np.mean(np.array(t['keypoints'])[:, 0]) / 320 for t in ev['tracks'])
        assert len(xs) == 2 and xs[0] > 0.35, (ev['frame'], xs)


def test_interleaved_streams_equal_sequential():
    a = render_toy_frames([ToyActor('drink', (0.3, 0.5))], 8, seed=11)
    b = render_toy_frames([ToyActor('jump', (0.7, 0.5)), ToyActor('pickup', (0.2, 0.4))], 8,
                          seed=12)

    def run(interleave):
        pa, pb = TruthPose(a), TruthPose(b)

        def pose(images, boxes):  # the pose of whichever stream the image belongs to
            return (pa if pose.who == 'a' else pb)(images, boxes)
        pose.num_keypoints = 17
        rec = ActionStream(None, pose, boxes_hook=lambda i, _: _hook(pose.src)(i, None),
                           det_every=2)

        def tagged(toy, who):
            for f in toy.frames:
                pose.who, pose.src = who, toy
                yield f
        ga, gb = rec(tagged(a, 'a')), rec(tagged(b, 'b'))
        if not interleave:
            return [_strip(e) for e in ga], [_strip(e) for e in gb]
        ea, eb = [], []
        for x, y in zip(ga, gb):
            ea.append(_strip(x))
            eb.append(_strip(y))
        return ea, eb
    assert run(True) == run(False)


def _strip(ev):
    return ev['frame'], [(t['id'], [round(v, 3) for v in t['bbox']]) for t in ev['tracks']]


def test_apis_exports_the_stream():
    import lowlight_mm.apis as apis
    from lowlight_mm.apis import ActionModel as AM
    from lowlight_mm.apis import ActionStream as AS
    assert AS is ActionStream and AM is ActionModel
    assert {'ActionStream', 'ActionModel'} <= set(apis.__all__)


def test_missing_and_corrupt_frames_are_skipped(models):
    toy = render_toy_frames([ToyActor('drink', (0.4, 0.5))], 8, seed=6)
    frames = list(toy.frames)
    frames[2] = None                       # a corrupt frame
    frames[5] = np.zeros((3, 3), np.uint8)  # not an image either
    rec = ActionStream(None, models['pose'], boxes_hook=_hook(toy), max_gap=2, det_every=1,
                       merge_iou=None)
    events = list(rec(frames))
    assert [e['frame'] for e in events] == [0, 1, 3, 4, 6, 7]
    assert rec.stats['missing_frames'] == 2
    assert {t['id'] for e in events for t in e['tracks']} == {0}  # bridged the gaps
    # times stay the frames' own (index / fps), not the count of frames seen
    assert events[2]['time'] == pytest.approx(3 / 30)


def test_labels_equal_the_offline_path(models, tmp_path, capsys):
    """extract_poses + bridge + tools/test.py on the clip give the stream's scores."""
    T, thr = 16, 0.5
    toy = render_toy_frames([ToyActor('jump', (0.45, 0.55))], T, seed=7)
    video = write_video(str(tmp_path / 'clip.avi'), toy.frames)
    boxes = tmp_path / 'boxes.json'
    boxes.write_text(json.dumps(boxes_records('clip', toy.boxes)))
    # offline: the tools
    ann = tmp_path / 'ann.pkl'
    ext = load_tool('dataset_converters/extract_poses.py')
    assert ext.main([video, '--boxes', str(boxes), '--pose-config', TOY_POSE_CONFIG,
                     '--pose-checkpoint', models['pose_ckpt'], '--out', str(ann),
                     '--label', '1', '--no-progress']) == 0
    cfg = tmp_path / 'stgcn_toy_filtered.py'
    cfg.write_text(
        f"_base_ = [{TOY_ACTION_CONFIG!r}]\n"
        f"test_pipeline = [dict(type='PreNormalize2D'),\n"
        f"    dict(type='KeypointScoreFilter', threshold={thr}),\n"
        f"    *_base_.val_pipeline[1:]]\n"
        f"test_dataloader = dict(dataset=dict(ann_file={str(ann)!r}, split='test',\n"
        f"    pipeline=test_pipeline))\n"
        f"test_evaluator = [dict(type='AccMetric')]\n")
    dump = tmp_path / 'preds.pkl'
    test = load_tool('test.py')
    test.main([str(cfg), models['act_ckpt'], '--work-dir', str(tmp_path / 'wd'),
               '--dump', str(dump)])
    with open(dump, 'rb') as f:
        offline = np.asarray(pickle.load(f)[0]['pred_score'], np.float32)
    # online: the stream on the same video, one window of the whole clip
    rec = ActionStream(None, models['pose'], ActionModel((TOY_ACTION_CONFIG, models['act_ckpt']),
                                                         thresholds=thr),
                       boxes_hook=lambda i, _: _hook(toy)(i, None), det_every=1,
                       merge_iou=None, window=T, stride=T,
                       min_frames=T, smoothing=1.0, labels=['d', 'j', 'p', 's', 'u'])
    events = list(rec(video))
    last = events[-1]['tracks'][0]
    assert all(t['action'] is None for e in events[:-1] for t in e['tracks'])
    np.testing.assert_allclose(rec.probabilities(last['id']), offline, atol=1e-5)
    assert last['action'] == 'djpsu'[int(np.argmax(offline))]
    assert last['action_age'] == 0
    # and the comparison can fail: without the filter the same window scores otherwise
    with open(ann, 'rb') as f:
        a = pickle.load(f)['annotations'][0]
    unfiltered = ActionModel(rec.action.model)([(a['keypoint'], a['keypoint_score'])],
                                               a['img_shape'])[0]
    assert np.abs(unfiltered - offline).max() > 1e-4
    capsys.readouterr()


def test_action_model_adds_the_filter_after_prenormalize(models):
    am = ActionModel((TOY_ACTION_CONFIG, models['act_ckpt']), thresholds=0.3)
    assert [t['type'] for t in am.pipeline_cfg][:3] == \
        ['PreNormalize2D', 'KeypointScoreFilter', 'GenSkeFeat']
    assert am.pipeline_cfg[1]['threshold'] == 0.3
    plain = ActionModel(am.model)  # no threshold: the config's own pipeline
    assert 'KeypointScoreFilter' not in [t['type'] for t in plain.pipeline_cfg]


LIT_CONFIG = osp.join(ROOT, 'configs', 'action', 'stgcn_toy5-lit-keypoint-2d.py')


def test_a_given_threshold_overrides_the_configs_filter(models):
    """The shipped configs hold KeypointScoreFilter(threshold=0.0): a threshold must replace it."""
    rng = np.random.default_rng(0)
    h, w = 240, 320
    kp = (rng.random((1, 24, 17, 2)) * [w, h]).astype(np.float32)
    sc = rng.random((1, 24, 17)).astype(np.float32)
    am = ActionModel((LIT_CONFIG, save_random_action_checkpoint(
        models['dir'] / 'lit.pth', config=LIT_CONFIG)), thresholds=0.5)
    filters = [t for t in am.pipeline_cfg if t['type'] == 'KeypointScoreFilter']
    assert len(filters) == 1 and filters[0]['threshold'] == 0.5
    assert 'threshold 0.5 (given), replacing the config\'s 0.0' in am.filter_note
    got = am([(kp, sc)], (h, w))[0]
    np.testing.assert_array_equal(am([(kp, sc)], (h, w))[0], got)  # the inputs are not altered
    # by hand: drop the joints below 0.5 where the filter does, after PreNormalize2D
    # (normalised 0 = the image centre), and run the config's own threshold-0 filter
    kp2, sc2 = kp.copy(), sc.copy()
    low = sc2 < 0.5
    kp2[low] = [w / 2, h / 2]
    sc2[low] = 0
    plain = ActionModel(am.model)
    assert "the config's threshold 0.0" in plain.filter_note
    np.testing.assert_allclose(got, plain([(kp2, sc2)], (h, w))[0], atol=1e-5)
    # the filter did something (log scale: the random head saturates one class)
    assert np.abs(np.log(got) - np.log(plain([(kp, sc)], (h, w))[0])).max() > 0.05


def test_class_subset_only_on_a_larger_head(models):
    from lowlight_mm.apis.stream import ARID5_NTU60_SUBSET
    am = ActionModel((TOY_ACTION_CONFIG, models['act_ckpt']))
    assert am.num_outputs == 5
    with pytest.raises(ValueError, match='already gives 5 scores'):
        ActionStream(None, models['pose'], am, boxes_hook=lambda i, b: b,
                     class_subset=ARID5_NTU60_SUBSET)
    with pytest.raises(ValueError, match='set on the ActionModel'):
        ActionStream(None, models['pose'], am, 0.5, boxes_hook=lambda i, b: b)
