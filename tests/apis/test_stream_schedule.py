"""The detection schedule with the zoo's trained models, lit and dark, and the measures of it.

Expected values come from outside the schedule: the rendered boxes of the toy
video, and a run of the same stream that detects on every frame.
"""

import numpy as np
import pytest

from helpers import ZOO_M_A, ZOO_M_B, ZOO_STGCN
from lowlight_mm.apis.stream_eval import action_accuracy, assign_to_truth, compare_runs
from lowlight_mm.testing.videos import ToyActor, darken, render_toy_frames

ZOO_POSE = {'M_b': ZOO_M_B, 'M_a': ZOO_M_A}
ZOO_ACTION = ZOO_STGCN


def _xyxy(xywh):
    return np.concatenate([xywh[..., :2], xywh[..., :2] + xywh[..., 2:]], -1)


def _ev(frame, detected, tracks):
    return dict(frame=frame, detected=detected,
                tracks=[dict(id=i, bbox=list(b), action=a) for i, b, a in tracks])


def test_compare_runs_hand_worked():
    # two people, 3 frames; truth xywh: person 0 at (0, 0, 10, 10), person 1 at (50, 0, 10, 10)
    truth = np.zeros((2, 3, 4), np.float32)
    truth[0] = [0, 0, 10, 10]
    truth[1] = [50, 0, 10, 10]
    ref = [_ev(f, True, [(0, (0, 0, 10, 10), 'a'), (1, (50, 0, 60, 10), 'b')])
           for f in range(3)]
    ours = [_ev(0, True, [(0, (0, 0, 10, 10), 'a'), (1, (50, 0, 60, 10), 'b')]),
            # frame 1 followed: person 0's box 5 px right (IoU 50/150), person 1's exact
            _ev(1, False, [(0, (5, 0, 15, 10), 'a'), (1, (50, 0, 60, 10), 'x')]),
            # frame 2 followed: person 1 gets a new id (a switch), and a box on nobody
            _ev(2, False, [(0, (0, 0, 10, 10), 'a'), (7, (50, 0, 60, 10), 'b'),
                           (8, (100, 100, 110, 110), None)])]
    r = compare_runs(ours, ref, truth)
    assert r['det_runs'] == pytest.approx(1 / 3)
    # followed track-frames: frame 1 (1/3, 1), frame 2 (1, 1, and the nobody box 0)
    assert r['followed'] == 5
    assert r['box_iou'] == pytest.approx((1 / 3 + 1 + 1 + 1 + 0) / 5)
    assert r['id_switches'] == 1 and r['ref_id_switches'] == 0
    # 6 labelled reference track-frames; ours differs on person 1 at frame 1
    assert r['labelled'] == 6 and r['action_agreement'] == pytest.approx(5 / 6)


def test_action_accuracy_hand_worked():
    # the same two people; the true actions are 'a' (person 0) and 'b' (person 1)
    truth = np.zeros((2, 3, 4), np.float32)
    truth[0] = [0, 0, 10, 10]
    truth[1] = [50, 0, 10, 10]
    events = [_ev(0, True, [(0, (0, 0, 10, 10), None), (1, (50, 0, 60, 10), 'b')]),
              _ev(1, False, [(0, (5, 0, 15, 10), 'a'), (1, (50, 0, 60, 10), 'a')]),
              # a box on nobody with an action counts for no one
              _ev(2, False, [(0, (0, 0, 10, 10), 'x'), (7, (50, 0, 60, 10), 'b'),
                             (8, (100, 100, 110, 110), 'b')])]
    r = action_accuracy(events, truth, ['a', 'b'])
    # person 0: labelled at frames 1 ('a', right) and 2 ('x', wrong); person 1: frames 0,
    # 1, 2 with 'b', 'a', 'b': 2 of 3 right
    assert (r['correct'], r['labelled']) == (3, 5)
    assert r['accuracy'] == pytest.approx(3 / 5)
    assert r['per_person'] == pytest.approx([1 / 2, 2 / 3])
    none = action_accuracy(events[:1], truth, ['a', 'b'], min_iou=1.1)
    assert none['labelled'] == 0 and np.isnan(none['accuracy'])


def test_assign_to_truth_takes_the_best_total_and_a_floor():
    truth = np.array([[0, 0, 10, 10], [8, 0, 18, 10]], np.float64)
    boxes = np.array([[0, 0, 12, 10], [3, 0, 13, 10]], np.float64)
    # iou(b0,p0)=100/120, iou(b0,p1)=40/180, iou(b1,p0)=70/130, iou(b1,p1)=50/150
    # pairings: (b0p0, b1p1) = 0.833 + 0.333 = 1.167 > (b0p1, b1p0) = 0.222 + 0.538;
    # at a floor of 0.5 the second pair (0.333) is nobody
    assert assign_to_truth(boxes, truth).tolist() == [0, 1]
    assert assign_to_truth(boxes, truth, min_iou=0.5).tolist() == [0, -1]
    assert assign_to_truth(boxes[:0], truth).tolist() == []


def test_darken_hand_worked():
    img = np.array([[[255, 128, 0]]], np.uint8)
    out = darken([img], noise=0.0)[0]
    # 255 * 0.35 * (x / 255) ** 2: 89.25 -> 89, 22.49 -> 22, 0
    assert out.tolist() == [[[89, 22, 0]]]
    a, b = darken([img], seed=1)[0], darken([img], seed=1)[0]
    assert (a == b).all()  # seeded


@pytest.fixture(scope='module')
def zoo_clip():
    """Two people, 48 frames at 320x240, lit and dark, with their rendered boxes."""
    toy = render_toy_frames([ToyActor('drink', (0.2, 0.45)),
                             ToyActor('jump', (0.8, 0.55), height=0.55)], 48, seed=0)
    return toy, dict(lit=toy.frames, dark=darken(toy.frames, seed=0))


@pytest.fixture(scope='module')
def zoo_action():
    from lowlight_mm.apis.action_model import ActionModel
    return ActionModel(ZOO_ACTION)


@pytest.mark.parametrize('model', ['M_b', 'M_a'])
def test_the_schedule_holds_with_the_zoo_models_lit_and_dark(model, zoo_clip, zoo_action):
    """Detector runs a frame, box IoU with the rendered people, ids and actions against an
    every-frame run, with the zoo's trained pose models (whose joints are weak in the
    dark: M_b's mean joint score there is about 0.13)."""
    from lowlight_mm.apis.inference import BatchTopdownPose
    from lowlight_mm.apis.stream import ActionStream
    toy, videos = zoo_clip
    pose = BatchTopdownPose(*ZOO_POSE[model], backend='torch')
    truth = _xyxy(toy.boxes)

    def hook(i, _):  # the rendered boxes on detection frames (a perfect detector)
        return np.concatenate([truth[:, i], np.ones((len(truth), 1), np.float32)], 1)
    for light, frames in videos.items():
        ref = list(ActionStream(None, pose, zoo_action, boxes_hook=hook,
                                schedule=dict(det_every=1))(frames))
        rec = ActionStream(None, pose, zoo_action, boxes_hook=hook)
        events = list(rec(frames))
        r = compare_runs(events, ref, toy.boxes)
        where = f'{model} {light}: {r}'
        # 48 frames at det_every 5: frames 0, 5, ..., 45, and no re-detection
        assert r['det_runs'] == pytest.approx(10 / 48), where
        assert rec.stats['redetections'] == 0, where
        assert r['followed'] == 2 * 38 and r['box_iou'] >= 0.85, where
        assert r['id_switches'] == 0 == r['ref_id_switches'], where
        assert r['labelled'] > 0 and r['action_agreement'] >= 0.9, where
