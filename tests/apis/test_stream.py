"""ActionStream on rendered toy videos: ids across a crossing, the offline path's labels, gaps."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest

from helpers import ROOT, ZOO_M_B, load_tool
from lowlight_mm.apis.stream import ActionModel, ActionStream, boxes_from_keypoints
from lowlight_mm.testing.videos import (ToyActor, boxes_records, render_toy_frames,
                                            write_video)
from toy_models import TOY_ACTION_CONFIG, save_random_action_checkpoint

KEYS = {'id', 'bbox', 'keypoints', 'scores', 'action', 'action_prob', 'velocity', 'action_age'}


@pytest.fixture(scope='module')
def models(tmp_path_factory):
    from lowlight_mm.apis.inference import BatchTopdownPose
    d = tmp_path_factory.mktemp('stream_models')
    # the zoo's trained day model (a random one puts all 17 joints at one point, so
    # nothing of a pose's geometry could be checked)
    pose_cfg, pose_ckpt = ZOO_M_B
    act_ckpt = save_random_action_checkpoint(d / 'act.pth')
    return dict(pose=BatchTopdownPose(pose_cfg, pose_ckpt), pose_cfg=pose_cfg,
                pose_ckpt=pose_ckpt, act_ckpt=act_ckpt, dir=d)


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


def _iou(a, b):
    """IoU of two xyxy boxes, by hand."""
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def _dets(boxes_xywh, score=0.95):
    b = _xyxy(boxes_xywh)
    b = b[(boxes_xywh[:, 2] > 0) & (boxes_xywh[:, 3] > 0)]
    return np.concatenate([b, np.full((len(b), 1), score, np.float32)], 1)


def test_detector_every_k_frames_and_boxes_follow_the_joints():
    toy = render_toy_frames([ToyActor('sit down', (0.3, 0.7))], 7, seed=5)
    calls = []

    def det(images):
        calls.append(len(calls))
        return [_dets(toy.boxes[:, [0, 3, 6][len(calls) - 1]])]

    rec = ActionStream(det, TruthPose(toy), schedule=dict(det_every=3))
    events = list(rec(toy.frames))
    assert len(calls) == 3 and rec.stats['detections'] == 3  # frames 0, 3, 6
    assert rec.stats['redetections'] == 0
    for ev in events:
        got, true = ev['tracks'][0]['bbox'], _xyxy(toy.boxes[0, ev['frame']])
        assert ev['detected'] == (ev['frame'] % 3 == 0)
        if ev['detected']:  # the detection replaces the followed box it overlaps
            np.testing.assert_allclose(got, true, atol=1e-4)
        else:  # the followed box stays on the rendered person (who walks and sits)
            assert _iou(got, true) > 0.8, (ev['frame'], got, true)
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


def test_follow_box_hand_worked():
    from lowlight_mm.apis.follow import FollowRule, follow_box
    rule = FollowRule(min_score=0.5, min_joints=0.5, max_scale_step=0.1)
    box = np.array([0, 0, 40, 80], np.float32)
    last = np.array([[10, 10], [30, 10], [10, 50], [30, 50]], np.float32)
    sc = np.array([0.9, 0.9, 0.9, 0.1], np.float32)  # joint 3 is not confident
    # the confident joints moved by (5, -3): so does the box
    out, moved = follow_box(box, last, sc, last + [5, -3], sc, box + 100, rule)
    assert moved
    np.testing.assert_allclose(out, [5, -3, 45, 77], atol=1e-5)
    # they spread 3x as wide: the box grows by the most a frame allows (x1.1 about their
    # mean (50/3, 70/3) in the last frame, put on their new mean)
    far = (last - last[:3].mean(0)) * 3 + last[:3].mean(0)
    out, _ = follow_box(box, last, sc, far, sc, box, rule)
    c = last[:3].mean(0)
    np.testing.assert_allclose(out, [c[0] - c[0] * 1.1, c[1] - c[1] * 1.1,
                                     c[0] + (40 - c[0]) * 1.1, c[1] + (80 - c[1]) * 1.1],
                               atol=1e-4)
    # 2 of 4 joints confident in both frames < half (ceil(0.5 * 4) = 2 is enough; 1 is not)
    weak = np.array([0.9, 0.1, 0.1, 0.1], np.float32)
    out, moved = follow_box(box, last, weak, last + 7, weak, box + 1, rule)
    assert not moved
    np.testing.assert_allclose(out, box + 1)  # the predicted box stands


def _follow_box_numpy(box, last_kp, last_sc, kp, sc, predicted, rule):
    """The module docstring's step 2 in numpy (mean, std, where, clip): the reference."""
    both = (last_sc >= rule.min_score) & (sc >= rule.min_score)
    if both.sum() < max(2, int(np.ceil(rule.min_joints * len(sc)))):
        return np.asarray(predicted[:4], np.float32), False
    a, b = last_kp[both].astype(np.float64), kp[both].astype(np.float64)
    ca, cb, sa, sb = a.mean(0), b.mean(0), a.std(0), b.std(0)
    step = np.clip(np.where(sa > 2, sb / np.maximum(sa, 1e-9), 1.0),
                   1 - rule.max_scale_step, 1 + rule.max_scale_step)
    return np.concatenate([cb + (box[:2].astype(np.float64) - ca) * step,
                           cb + (box[2:4].astype(np.float64) - ca) * step]).astype(
                               np.float32), True


def test_follow_box_same_bits_as_numpy():
    """follow_box's float math gives numpy's mean/std result bit for bit, and compares scores
    with the threshold as numpy does (rounded to float32: 0.3 is not a float32)."""
    from lowlight_mm.apis.follow import FollowRule, follow_box
    rng = np.random.default_rng(0)
    moved_any = 0
    for it in range(1500):
        v = int(rng.choice([5, 17, 133]))
        rule = FollowRule(min_score=float(rng.choice([0.5, 0.3, 0.1, 0.7])),
                          min_joints=float(rng.uniform(0, 0.6)),
                          max_scale_step=float(rng.uniform(0, 0.3)))
        c, spread = rng.uniform(0, 640, 2), float(rng.choice([1.5, 3, 30, 200]))
        last = (c + rng.normal(0, spread, (v, 2))).astype(np.float32)
        kp = ((last + rng.normal(rng.normal(0, 5), spread * 0.1, (v, 2)))
              * rng.uniform(0.8, 1.2)).astype(np.float32)
        ls, cs = rng.uniform(0, 1, (2, v)).astype(np.float32)
        if it % 3 == 0:  # scores on the float32 threshold and just under it
            ls[:v // 2] = np.float32(rule.min_score)
            cs[:v // 3] = np.nextafter(np.float32(rule.min_score), np.float32(0))
        box = (np.r_[c - 50, c + 50] + rng.normal(0, 3, 4)).astype(np.float32)
        pred = (box + rng.normal(0, 2, 4)).astype(np.float32)
        want, w_moved = _follow_box_numpy(box, last, ls, kp, cs, pred, rule)
        got, g_moved = follow_box(box, last, ls, kp, cs, pred, rule)
        assert g_moved == w_moved and got.dtype == np.float32
        assert got.tobytes() == want.tobytes(), (it, got, want)
        moved_any += g_moved
    assert 300 < moved_any < 1400  # both branches taken


def test_weak_poses_keep_the_schedule_and_boxes_move_by_velocity():
    """The night case: no joint is confident; the detector still runs 1 frame in k only."""
    # 30 frames across 0.6 of the width: 6.4 px a frame; the first 7 are run
    toy = render_toy_frames([ToyActor('drink', (0.2, 0.8))], 30, seed=3)
    calls = []

    def det(images):
        calls.append(len(calls))
        return [_dets(toy.boxes[:, [0, 3, 6][len(calls) - 1]])]

    rec = ActionStream(det, TruthPose(toy, scores=0.1), schedule=dict(det_every=3))
    events = list(rec(toy.frames[:7]))
    assert len(calls) == 3 and rec.stats['redetections'] == 0
    box = {e['frame']: np.array(e['tracks'][0]['bbox']) for e in events}
    t = _xyxy(toy.boxes[0])
    # frames 1, 2: no velocity yet (one measured box): frame 0's box stands
    np.testing.assert_allclose(box[1], t[0], atol=1e-4)
    np.testing.assert_allclose(box[2], t[0], atol=1e-4)
    # frame 3's detection gives the velocity: half (smoothing 0.5) of the centre's
    # move from frame 0 over 3 / 30 s; frames 4 and 5 move frame 3's box by it
    c = (t[:, :2] + t[:, 2:]) / 2
    v = 0.5 * (c[3] - c[0]) / (3 / 30)
    for f in (4, 5):
        np.testing.assert_allclose(box[f], t[3] + np.r_[v, v] * (f - 3) / 30, atol=1e-3)
    assert len({t['id'] for e in events for t in e['tracks']}) == 1


def test_a_box_leaving_the_frame_asks_for_a_detection():
    # the person walks out to the right; only the first frame is on schedule
    toy = render_toy_frames([ToyActor('drink', (0.6, 1.5))], 16, seed=8)
    calls = []

    def det(images):
        calls.append(det.frame)
        return [_dets(toy.boxes[:, det.frame])]

    def frames():
        for i, f in enumerate(toy.frames):
            det.frame = i
            yield f
    rec = ActionStream(det, TruthPose(toy), schedule=dict(det_every=1000))
    events = list(rec(frames()))
    # by hand: the first frame whose box has less than half its area inside (w 320)
    out = next(e['frame'] for e in events for tr in e['tracks']
               if (min(tr['bbox'][2], 320) - max(tr['bbox'][0], 0)) <
               0.5 * (tr['bbox'][2] - tr['bbox'][0]))
    assert calls[:2] == [0, out + 1]
    assert rec.stats['redetections'] == len(calls) - 1 >= 1


def test_an_unmatched_track_asks_for_a_detection():
    toy = render_toy_frames([ToyActor('drink', (0.3, 0.4))], 6, seed=2)
    calls = []

    def det(images):
        calls.append(det.frame)
        return [_dets(toy.boxes[:, det.frame])]
    pose = TruthPose(toy)
    inner = pose.__call__

    class Jumpy:  # on frame 2 the pose lands 150 px away: the box follows it off its person
        num_keypoints = 17

        def __call__(self, images, boxes):
            f = pose.frame
            out = inner(images, boxes)
            if f == 2:
                out[0].keypoints[:] += 150
            return out

    def frames():
        for i, f in enumerate(toy.frames):
            det.frame = i
            yield f
    rec = ActionStream(det, Jumpy(), schedule=dict(det_every=5))
    events = list(rec(frames()))
    # frame 2's box matches no track (a new id); the old track went unmatched: frame 3 detects
    assert calls == [0, 3, 5]
    assert rec.stats['redetections'] == 1
    assert events[2]['tracks'][0]['id'] != events[1]['tracks'][0]['id']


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
    events = list(ActionStream(det, pose, schedule=dict(det_every=k))(frames()))
    counts = [len(e['tracks']) for e in events]
    first = counts.index(2)
    assert counts[:enter] == [1] * enter and enter <= first < enter + k
    assert first == 5  # the next scheduled detection (frame 5)
    assert all(c == 2 for c in counts[first:])  # then followed, not lost


@pytest.mark.parametrize('score1, kept', [(0.9, True), (0.1, False)])
def test_a_missed_person_keeps_a_confident_followed_box_only(score1, kept):
    toy = render_toy_frames([ToyActor('drink', (0.25, 0.25)), ToyActor('jump', (0.75, 0.75))],
                            4, seed=2)
    shifted = _xyxy(toy.boxes[0, 2]) + 2

    def det(images):
        # frame 0: both people; frame 2: only person 0, 2 px off its rendered box
        b = _xyxy(toy.boxes[:, 0]) if det.calls == 0 else shifted[None]
        det.calls += 1
        return [np.concatenate([b, np.full((len(b), 1), 0.95, np.float32)], 1)]
    det.calls = 0
    pose = TruthPose(toy, scores=[0.9, score1])
    events = list(ActionStream(det, pose, schedule=dict(det_every=2))(toy.frames[:3]))
    assert det.calls == 2
    # frame 2: the detection of person 0 replaces its followed box; person 1, missed,
    # keeps its followed box when its pose is confident, and is dropped when weak
    tr = events[2]['tracks']
    assert len(tr) == (2 if kept else 1)
    np.testing.assert_allclose(tr[0]['bbox'], shifted, atol=1e-3)
    assert tr[0]['id'] == events[0]['tracks'][0]['id']
    if kept:
        # (a jumping figure's box changes shape faster than the 10 % a frame the
        # follow rule lets a box scale)
        assert _iou(tr[1]['bbox'], _xyxy(toy.boxes[1, 2])) > 0.65
        assert tr[1]['id'] == events[0]['tracks'][1]['id']


def test_merge_detections_and_visible_fraction_hand_worked():
    from lowlight_mm.apis.follow import merge_detections, visible_fraction
    dets = np.array([[0, 0, 10, 10, 0.9]], np.float32)
    followed = np.array([[1, 0, 11, 10, 0.9],     # IoU 90/110 = 0.82 with the detection
                         [50, 50, 60, 60, 0.9],   # apart, confident: kept
                         [60, 60, 70, 70, 0.9]], np.float32)  # apart, weak: dropped
    conf = np.array([True, True, False])
    assert merge_detections(dets, followed, conf, 0.5).tolist() == [False, True, False]
    assert merge_detections(dets, followed, conf, 0.85).tolist() == [True, True, False]
    assert merge_detections(dets, followed, conf, None).tolist() == [False] * 3
    # one to one: two followed boxes on one detection, the better pair (IoU 0.82 against
    # 0.05: x 0..10 against 9..19) gives way, the other (confident) stays
    two = np.array([[1, 0, 11, 10, 0.9], [9, 0, 19, 10, 0.9]], np.float32)
    assert merge_detections(dets, two, np.array([True, True]), 0.1).tolist() == [False, True]
    assert merge_detections(dets[:0], followed, conf, 0.5).tolist() == conf.tolist()
    # a 20 x 10 box with its right 5 px out of a 100-wide image: 15 / 20 inside
    assert visible_fraction(np.array([85, 0, 105, 10]), (50, 100)) == pytest.approx(0.75)
    assert visible_fraction(np.array([-30, -5, -10, 5]), (50, 100)) == 0.0


def test_schedule_refuses_unknown_keys_and_bad_values():
    from lowlight_mm.apis.follow import Schedule
    with pytest.raises(ValueError, match='unknown key'):
        Schedule.of(dict(det_evry=3))
    with pytest.raises(ValueError, match='det_every'):
        Schedule.of(dict(det_every=0))
    with pytest.raises(ValueError, match='min_visible'):
        Schedule.of(dict(follow=dict(min_visible=2)))
    assert Schedule.of(dict(follow=dict(min_score=0.3))).follow.min_score == 0.3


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
    rec = ActionStream(None, TruthPose(toy), boxes_hook=boxes,
                       schedule=dict(det_every=3, max_persons=2))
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
                           schedule=dict(det_every=2))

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
    rec = ActionStream(None, models['pose'], boxes_hook=_hook(toy), tracker=dict(max_gap=2),
                       schedule=dict(det_every=1, merge_iou=None))
    events = list(rec(frames))
    assert [e['frame'] for e in events] == [0, 1, 3, 4, 6, 7]
    assert rec.stats['missing_frames'] == 2
    assert {t['id'] for e in events for t in e['tracks']} == {0}  # bridged the gaps
    # times stay the frames' own (index / fps), not the count of frames seen
    assert events[2]['time'] == pytest.approx(3 / 30)
    # each frame's pose is the one mmpose's inference_topdown gives on that frame and
    # rendered box (the frame after a gap is the right frame), and it is the rendered
    # person's: the trained model's joints lie near the drawn ones
    from mmpose.apis import inference_topdown
    for ev in events:
        f = ev['frame']
        box = _xyxy(toy.boxes[:, f])
        ref = inference_topdown(models['pose'].model, toy.frames[f], box, bbox_format='xyxy')
        kp = np.asarray(ev['tracks'][0]['keypoints'])
        assert np.abs(kp - ref[0].pred_instances.keypoints[0]).max() < 1e-2
        np.testing.assert_allclose(ev['tracks'][0]['scores'],
                                   ref[0].pred_instances.keypoint_scores[0], atol=1e-5)
        height = box[0, 3] - box[0, 1]
        assert np.median(np.linalg.norm(kp - toy.keypoints[0, f], axis=1)) < 0.1 * height
        assert kp.std(0).min() > 0.1 * (box[0, 2:] - box[0, :2]).min()  # spread out


def test_a_video_decoded_ahead_gives_the_events_of_its_frames_read_by_hand(models, tmp_path):
    """The stream's video source decodes frames in a background thread (prefetch): its
    events equal the stream's on the frames a plain cv2 loop reads, at every depth."""
    import cv2
    toy = render_toy_frames([ToyActor('drink', (0.3, 0.5)), ToyActor('jump', (0.7, 0.55))],
                            12, seed=5)
    video = write_video(str(tmp_path / 'two.avi'), toy.frames)
    cap = cv2.VideoCapture(video)
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    assert len(frames) == 12

    def events(source, **kw):
        rec = ActionStream(None, models['pose'], boxes_hook=_hook(toy), fps=25,
                           schedule=dict(det_every=3))
        return [(e['frame'], e['time'], e['detected'], e['tracks']) for e in rec(source, **kw)]
    want = events(frames)
    assert [e[2] for e in want] == [i % 3 == 0 for i in range(12)]
    assert all(len(e[3]) == 2 for e in want)
    for kw in ({}, dict(prefetch=0), dict(prefetch=1), dict(prefetch=4)):
        assert events(video, **kw) == want, kw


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
    assert ext.main([video, '--boxes', str(boxes), '--pose-config', models['pose_cfg'],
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
                       boxes_hook=lambda i, _: _hook(toy)(i, None),
                       schedule=dict(det_every=1, merge_iou=None),
                       recognition=dict(window=T, stride=T, min_frames=T, smoothing=1.0),
                       labels=['d', 'j', 'p', 's', 'u'])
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
    from lowlight_mm.datasets.arid import ARID5_NTU60
    am = ActionModel((TOY_ACTION_CONFIG, models['act_ckpt']))
    assert am.num_outputs == 5
    with pytest.raises(ValueError, match='already gives 5 scores'):
        ActionStream(None, models['pose'], am, boxes_hook=lambda i, b: b,
                     class_subset=ARID5_NTU60)
    with pytest.raises(ValueError, match='set on the ActionModel'):
        ActionStream(None, models['pose'], am, 0.5, boxes_hook=lambda i, b: b)


def _with_classes(src, dst, classes):
    """A copy of a checkpoint with mmengine's ``meta['dataset_meta']['classes']`` set."""
    import torch
    ckpt = torch.load(src, map_location='cpu', weights_only=False)
    ckpt['meta'] = dict(ckpt.get('meta') or {}, dataset_meta=dict(classes=list(classes)))
    torch.save(ckpt, str(dst))
    return str(dst)


def test_class_names_travel_in_the_checkpoint(models, tmp_path):
    from lowlight_mm.apis.action_model import checkpoint_classes
    names = ['drink', 'jump', 'pickup', 'sit down', 'stand up']
    ckpt = _with_classes(models['act_ckpt'], tmp_path / 'named.pth', names)
    assert checkpoint_classes(ckpt) == names
    assert checkpoint_classes(models['act_ckpt']) is None  # meta without dataset_meta
    am = ActionModel((TOY_ACTION_CONFIG, ckpt))
    assert am.classes == names
    toy = render_toy_frames([ToyActor('jump', (0.45, 0.55))], 8, seed=7)
    # the default schedule: the person keeps its one track, and its followed boxes
    # (frames 1-4, 6-7) stay on the rendered one
    rec = ActionStream(None, models['pose'], am, boxes_hook=_hook(toy),
                       recognition=dict(window=8, stride=8, min_frames=8, smoothing=1.0))
    assert rec.labels == names and rec.labels_from == 'the checkpoint'
    events = list(rec(toy.frames))
    assert [e['detected'] for e in events] == [True, False, False, False, False, True,
                                                False, False]
    assert {t['id'] for e in events for t in e['tracks']} == {0}
    for e in events:
        iou = _iou(e['tracks'][0]['bbox'], _xyxy(toy.boxes[0, e['frame']]))
        # frames 6-7 follow confident joints; on frames 1-4 the 8-frame clip's jump raises
        # the arms at once (the drawn box 67 px wide on frame 0, 119 px on frame 1), more
        # than a followed box may grow in a frame (max_scale_step), yet it stays on them
        assert iou > (0.9 if e['frame'] >= 5 else 0.35), (e['frame'], iou)
    last = events[-1]['tracks'][0]
    # the name is the checkpoint's name of the highest of the recogniser's own scores
    assert last['action'] == names[int(np.argmax(rec.probabilities(last['id'])))]
    # labels given win; without names the classes are numbered
    given = ActionStream(None, models['pose'], am, boxes_hook=_hook(toy), labels=list('abcde'))
    assert given.labels == list('abcde') and given.labels_from == 'given'
    plain = ActionStream(None, models['pose'], ActionModel((TOY_ACTION_CONFIG,
                                                            models['act_ckpt'])),
                         boxes_hook=_hook(toy))
    assert plain.labels is None and plain.label(3) == 'class 3'


def test_the_recogniser_on_onnxruntime_equals_its_test_step():
    """backend='onnxruntime' (the online default with the ONNX back-ends) gives mmaction's
    own ``test_step`` probabilities: the zoo's ST-GCN, windows of several lengths, with and
    without a threshold."""
    from mmaction.apis import init_recognizer
    from mmengine.dataset import pseudo_collate
    from helpers import ZOO_STGCN
    model = init_recognizer(*ZOO_STGCN, device='cpu')
    rng = np.random.default_rng(3)
    h, w = 240, 320
    windows = [((rng.random((1, t, 17, 2)) * [w, h]).astype(np.float32),
                rng.random((1, t, 17)).astype(np.float32)) for t in (48, 30, 24, 9)]
    for thr in (None, 0.4):
        ort_model = ActionModel(model, thresholds=thr, backend='onnxruntime', threads=1)
        assert ort_model.net is not None and ort_model.backend == 'onnxruntime'
        got = ort_model(windows, (h, w))
        # the reference: mmaction's data path and test_step on the same pipeline's items
        items = [ort_model.pipeline(dict(
            frame_dir='', label=-1, img_shape=(h, w), original_shape=(h, w), start_index=0,
            modality='Pose', total_frames=k.shape[1], keypoint=k.copy(),
            keypoint_score=s.copy())) for k, s in windows]
        import torch
        with torch.no_grad():
            ref = np.stack([o.pred_score.numpy() for o in model.test_step(pseudo_collate(items))])
        assert got.shape == (4, 5)
        np.testing.assert_allclose(got, ref, atol=1e-5)
        np.testing.assert_allclose(got.sum(1), 1, atol=1e-5)
        assert np.abs(ref[0] - ref[1]).max() > 1e-3  # the windows score differently
    with pytest.raises(ValueError, match='backend must be one of'):
        ActionModel(model, backend='tensorrt')


def test_the_onnx_stream_builds_its_recogniser_on_onnxruntime():
    from helpers import ZOO_M_B, ZOO_STGCN
    rec = ActionStream(None, ZOO_M_B, ZOO_STGCN, boxes_hook=lambda i, b: b,
                       build=dict(backend='onnxruntime', threads=1))
    assert rec.action.backend == 'onnxruntime' and rec.pose.backend == 'onnxruntime'
    assert ActionStream(None, ZOO_M_B, ZOO_STGCN,
                        boxes_hook=lambda i, b: b).action.backend == 'torch'
    with pytest.raises(ValueError, match='unknown key'):
        ActionStream(None, ZOO_M_B, ZOO_STGCN, boxes_hook=lambda i, b: b,
                     build=dict(thread=1))
