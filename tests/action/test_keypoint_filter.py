"""filter_keypoints and KeypointScoreFilter, inside the real ST-GCN test pipeline."""
import copy
import os.path as osp

import numpy as np
import pytest

import lowlight_mm  # noqa: F401  (compat first, then registration)
from lowlight_mm.action import KeypointScoreFilter
from lowlight_mm.thresholds import (ThresholdError, ThresholdResult, clip_threshold,
                                    filter_keypoints, filter_pose_instances, save_thresholds)

H, W = 100, 200  # img_shape: x_norm = (x - 100) / 100, y_norm = (y - 50) / 50
T, V = 6, 17


# ---------------------------------------------------------------------------
# the pure function
# ---------------------------------------------------------------------------
def test_zero_mode_values_counts_and_no_mutation():
    kp = np.arange(2 * 3 * 4 * 2, dtype=np.float32).reshape(2, 3, 4, 2) + 1
    sc = np.full((2, 3, 4), 0.9, np.float32)
    sc[0, 1, 2] = 0.3
    sc[1, 0, 0] = 0.5  # equal to T: kept
    sc[1, 2] = 0  # a padded person-frame: zeroed, not counted
    kp0, sc0 = kp.copy(), sc.copy()
    k, s, n = filter_keypoints(kp, sc, 0.5)
    np.testing.assert_array_equal(kp, kp0)
    np.testing.assert_array_equal(sc, sc0)
    assert n == 1
    want_k, want_s = kp0.copy(), sc0.copy()
    want_k[0, 1, 2] = 0
    want_s[0, 1, 2] = 0
    want_k[1, 2] = 0
    np.testing.assert_array_equal(k, want_k)
    np.testing.assert_array_equal(s, want_s)
    assert k.dtype == np.float32 and s.dtype == np.float32
    # Filtering again drops nothing more.
    assert filter_keypoints(k, s, 0.5)[2] == 0


def test_interpolate_mode_fills_in_time():
    # One person, one joint, seven frames; x = 10 t, y = -t.
    t = np.arange(7, dtype=np.float64)
    kp = np.stack([10 * t, -t], -1)[None, :, None, :]
    sc = np.array([0.1, 0.9, 0.2, 0.3, 0.7, 0.2, 0.2])[None, :, None]
    k, s, n = filter_keypoints(kp, sc, 0.5, mode='interpolate')
    assert n == 5
    # Frame 0 holds frame 1; 2-3 lie on the line from 1 to 4; 5-6 hold frame 4.
    np.testing.assert_allclose(k[0, :, 0, 0], [10, 10, 20, 30, 40, 40, 40])
    np.testing.assert_allclose(k[0, :, 0, 1], [-1, -1, -2, -3, -4, -4, -4])
    np.testing.assert_allclose(s[0, :, 0], [0.9, 0.9, 0.9 - 0.2 / 3, 0.9 - 0.4 / 3, 0.7,
                                            0.7, 0.7])


def test_interpolate_mode_zeroes_joints_never_kept_and_keeps_persons_apart():
    kp = np.ones((2, 4, 2, 3), np.float32)
    kp[1] *= 5
    sc = np.full((2, 4, 2), 0.9, np.float32)
    sc[0, :, 1] = 0.1  # person 0, joint 1: never kept
    sc[1, 1:3, 0] = 0.1  # person 1: interpolated from its own frames only
    k, s, n = filter_keypoints(kp, sc, 0.5, 'interpolate')
    assert n == 6
    np.testing.assert_array_equal(k[0, :, 1], 0)
    np.testing.assert_array_equal(s[0, :, 1], 0)
    np.testing.assert_allclose(k[1, :, 0], 5)
    np.testing.assert_allclose(s[1, :, 0], 0.9)
    np.testing.assert_array_equal(k[0, :, 0], 1)


def test_bad_arguments():
    kp, sc = np.zeros((1, 2, 3, 2)), np.zeros((1, 2, 3))
    with pytest.raises(ValueError, match="mode must be one of .*'blur'"):
        filter_keypoints(kp, sc, 0.5, 'blur')
    with pytest.raises(ValueError, match=r'keypoint_score must have shape \(1, 2, 3\)'):
        filter_keypoints(kp, np.zeros((1, 2)), 0.5)
    with pytest.raises(ValueError, match='must be finite'):
        filter_keypoints(kp, sc, float('nan'))
    bad = sc.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match='1 NaN/inf'):
        filter_keypoints(kp, bad, 0.5)
    with pytest.raises(ValueError, match=r'needs keypoint of shape \(M, T, V, C\)'):
        filter_keypoints(np.zeros((3, 2)), np.zeros(3), 0.5, 'interpolate')


def test_filter_pose_instances_on_mmpose_predictions():
    from mmengine.structures import InstanceData
    kp = np.full((2, 3, 2), 7.0, np.float32)
    sc = np.array([[0.9, 0.2, 0.8], [0.1, 0.6, 0.95]], np.float32)
    inst = InstanceData(keypoints=kp, keypoint_scores=sc, bboxes=np.zeros((2, 4)))
    out, n = filter_pose_instances(inst, 0.5)
    assert n == 2 and isinstance(out, InstanceData)
    np.testing.assert_array_equal(out.keypoint_scores,
                                  np.array([[0.9, 0, 0.8], [0, 0.6, 0.95]], np.float32))
    assert out.keypoints[0, 1].tolist() == [0, 0] and out.keypoints[0, 0].tolist() == [7, 7]
    np.testing.assert_array_equal(inst.keypoint_scores, sc)  # the input is untouched
    assert out.bboxes.shape == (2, 4)
    d, n = filter_pose_instances(dict(keypoints=kp, keypoint_scores=sc), 0.5)
    np.testing.assert_array_equal(d['keypoint_scores'], out.keypoint_scores)


# ---------------------------------------------------------------------------
# the transform in MMAction2's ST-GCN test pipeline
# ---------------------------------------------------------------------------
STGCN_CFG = 'configs/skeleton/stgcn/stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py'


def stgcn_pipeline(filter_cfg):
    """The config's test pipeline with the filter after PreNormalize2D, built for real."""
    import mmaction
    from mmaction.registry import TRANSFORMS
    from mmengine.config import Config
    from mmengine.dataset import Compose
    from mmengine.registry import DefaultScope
    cfg = Config.fromfile(osp.join(osp.dirname(mmaction.__file__), '.mim', STGCN_CFG))
    steps = copy.deepcopy(cfg.test_pipeline)
    assert [s['type'] for s in steps] == ['PreNormalize2D', 'GenSkeFeat',
                                          'UniformSampleFrames', 'PoseDecode',
                                          'FormatGCNInput', 'PackActionInputs']
    steps.insert(1, dict(type='KeypointScoreFilter', **filter_cfg))
    steps[3]['clip_len'] = T  # the clip is T frames: every test clip is frames 0..T-1
    # Build in mmaction's scope, as an action config's default_scope does, even
    # when an earlier test left mmpose's scope current.
    with DefaultScope.overwrite_default_scope('mmaction'):
        return Compose([TRANSFORMS.build(s) for s in steps]), steps[3]['num_clips']


def make_clip(scores):
    """One person whose normalised x = 0.1 t + 0.01 v and y = -0.05 t (linear in t)."""
    t = np.arange(T)[:, None]
    v = np.arange(V)[None, :]
    xn = 0.1 * t + 0.01 * v - 0.5
    yn = np.broadcast_to(-0.05 * t, (T, V))
    norm = np.stack([xn, yn], -1)[None].astype(np.float32)  # (1, T, V, 2)
    pix = np.stack([norm[..., 0] * (W / 2) + W / 2, norm[..., 1] * (H / 2) + H / 2], -1)
    results = dict(keypoint=pix.astype(np.float32), keypoint_score=scores.astype(np.float32),
                   img_shape=(H, W), total_frames=T, start_index=0, label=3,
                   frame_dir='clip')
    return results, norm


def expected_inputs(kp_norm, scores, num_clips):
    x = np.concatenate([kp_norm, scores[..., None]], -1)  # (1, T, V, 3)
    x = np.concatenate([x, np.zeros_like(x)], 0)  # FormatGCNInput pads to 2 persons
    return np.broadcast_to(x[None], (num_clips,) + x.shape)


@pytest.fixture
def scores():
    s = np.full((1, T, V), 0.9, np.float32)
    s[0, 0, 3] = 0.1  # dropped at the first frame: holds frame 1
    s[0, 2:4, 5] = [0.2, 0.3]  # dropped inside: interpolated
    s[0, 5, 16] = 0.05  # dropped at the last frame: holds frame 4
    s[0, :, 8] = 0.15  # never kept: zeroed
    return s


def test_zero_mode_in_the_stgcn_pipeline(scores):
    pipe, nc = stgcn_pipeline(dict(threshold=0.5))
    results, norm = make_clip(scores)
    out = pipe(results)
    dropped = scores < 0.5
    kp = np.where(dropped[..., None], 0, norm)
    want = expected_inputs(kp, np.where(dropped, 0, scores), nc)
    got = out['inputs'].numpy()
    assert got.shape == (nc, 2, T, V, 3)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert out['data_samples'].gt_label.item() == 3


def test_interpolate_mode_in_the_stgcn_pipeline(scores):
    pipe, nc = stgcn_pipeline(dict(threshold=0.5, mode='interpolate'))
    results, norm = make_clip(scores)
    got = pipe(results)['inputs'].numpy()
    kp = norm.copy()
    s = np.full((1, T, V), 0.9, np.float32)
    # The path is linear in time, so interior joints come back exactly.
    kp[0, 0, 3] = norm[0, 1, 3]
    kp[0, 5, 16] = norm[0, 4, 16]
    kp[0, :, 8] = 0
    s[0, :, 8] = 0
    np.testing.assert_allclose(got, expected_inputs(kp, s, nc), atol=1e-6)


def test_transform_records_what_it_dropped(scores):
    f = KeypointScoreFilter(threshold=0.5)
    results, _ = make_clip(scores)
    out = f(results)
    assert out['num_dropped_keypoints'] == int((scores < 0.5).sum()) == 10
    assert out['keypoint_threshold'] == 0.5 and out['keypoint_threshold_source'] == 'fixed'
    assert 'threshold=0.5' in repr(f)


def test_per_clip_threshold_adapts_to_the_clip():
    rng = np.random.default_rng(0)
    s = rng.uniform(0.85, 0.97, (1, T, V))
    low = rng.random((1, T, V)) < 0.3
    s[low] = rng.uniform(0.05, 0.2, int(low.sum()))
    pipe, nc = stgcn_pipeline(dict(threshold=dict(method='otsu', scope='clip', default=0.5)))
    results, norm = make_clip(s)
    got = pipe(copy.deepcopy(results))['inputs'].numpy()
    # Any threshold between the two modes drops exactly the low joints.
    want = expected_inputs(np.where(low[..., None], 0, norm), np.where(low, 0, s), nc)
    np.testing.assert_allclose(got, want, atol=1e-6)
    out = KeypointScoreFilter(dict(method='gmm', scope='clip', default=0.99))(results)
    assert out['keypoint_threshold_source'] == 'clip'
    assert 0.2 < out['keypoint_threshold'] < 0.85
    assert out['num_dropped_keypoints'] == int(low.sum())


def test_per_clip_threshold_falls_back_to_the_default():
    f = KeypointScoreFilter(dict(method='gmm', scope='clip', default=0.95))
    results, _ = make_clip(np.full((1, T, V), 0.9))  # degenerate: one value
    out = f(results)
    assert out['keypoint_threshold'] == 0.95
    assert out['keypoint_threshold_source'].startswith('default: all 102 scores equal 0.9')
    assert out['num_dropped_keypoints'] == T * V  # the default was really applied
    # A unimodal (well-lit) clip keeps its joints instead of losing half of them.
    rng = np.random.default_rng(1)
    results, _ = make_clip(rng.uniform(0.6, 0.95, (1, T, V)))
    out = KeypointScoreFilter(dict(method='otsu', scope='clip', default=0.3))(results)
    assert out['keypoint_threshold'] == 0.3 and out['num_dropped_keypoints'] == 0
    assert 'not bimodal' in out['keypoint_threshold_source']
    with pytest.raises(ValueError, match='no default was given'):
        clip_threshold(np.full((1, 2, 3), 0.9), 'otsu', require_bimodal=True)


def test_threshold_from_a_file(tmp_path, scores):
    path = tmp_path / 'thresholds.json'
    r = ThresholdResult(0.25, 'gmm', dict(weights=[0.5, 0.5], means=[0.1, 0.4],
                                          stds=[0.1, 0.1]), -1.0, True, 10, True)
    save_thresholds(str(path), dict(gmm=r))
    f = KeypointScoreFilter(dict(file=str(path), method='gmm'))
    results, _ = make_clip(scores)
    out = f(results)
    assert out['keypoint_threshold'] == 0.25 and out['keypoint_threshold_source'] == 'file'
    assert out['num_dropped_keypoints'] == int((scores < 0.25).sum()) == 9
    with pytest.raises(ThresholdError, match="no 'otsu' threshold"):
        KeypointScoreFilter(dict(file=str(path), method='otsu'))


def test_bad_configs():
    with pytest.raises(ValueError, match="needs 'file' or scope='clip'"):
        KeypointScoreFilter(dict(method='otsu'))
    with pytest.raises(ValueError, match='mode must be one of'):
        KeypointScoreFilter(0.5, mode='drop')
    with pytest.raises(TypeError, match='threshold must be a real number'):
        KeypointScoreFilter('high')
    with pytest.raises(KeyError, match='put it before GenSkeFeat'):
        KeypointScoreFilter(0.5)(dict(keypoint=np.zeros((1, 2, 3, 3))))
