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
                act_ckpt=act_ckpt)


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

    def __init__(self, truth):
        self.truth, self.frame = truth, 0

    def __call__(self, images, boxes):
        from lowlight_mm.apis.inference import PosePrediction
        out = []
        for b in boxes:
            ref = _xyxy(self.truth.boxes[:, self.frame])
            who = [int(np.argmin(np.abs(ref - row[:4]).sum(1))) for row in b]
            out.append(PosePrediction(self.truth.keypoints[who, self.frame],
                                      np.full((len(b), 17), 0.9, np.float32),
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


def test_detector_every_k_frames_and_boxes_follow_poses(models):
    toy = render_toy_frames([ToyActor('sit down', (0.5, 0.5))], 7, seed=5)
    calls = []

    def det(images):
        calls.append(len(images))
        return [np.zeros((0, 5), np.float32)]

    hook = _hook(toy)
    rec = ActionStream(det, models['pose'], det_every=3, boxes_hook=hook)
    events = list(rec(toy.frames))
    assert len(calls) == 3 and rec.stats['detections'] == 3  # frames 0, 3, 6
    for prev, ev in zip(events, events[1:]):
        if ev['frame'] % 3:
            kp = np.array(prev['tracks'][0]['keypoints'], np.float32)[None]
            sc = np.array(prev['tracks'][0]['scores'], np.float32)[None]
            np.testing.assert_allclose(ev['tracks'][0]['bbox'],
                                       boxes_from_keypoints(kp, sc, (240, 320))[0], atol=1e-3)
        else:
            np.testing.assert_allclose(ev['tracks'][0]['bbox'], hook(ev['frame'], None)[0, :4])
    assert len({t['id'] for e in events for t in e['tracks']}) == 1


def test_missing_and_corrupt_frames_are_skipped(models):
    toy = render_toy_frames([ToyActor('drink', (0.4, 0.5))], 8, seed=6)
    frames = list(toy.frames)
    frames[2] = None                       # a corrupt frame
    frames[5] = np.zeros((3, 3), np.uint8)  # not an image either
    rec = ActionStream(None, models['pose'], boxes_hook=_hook(toy), max_gap=2)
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
                       boxes_hook=lambda i, _: _hook(toy)(i, None), window=T, stride=T,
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
