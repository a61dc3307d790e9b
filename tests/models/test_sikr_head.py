"""SIKRHead: decoding, real scores, image-space affine, flip test, loss, state dict."""
import numpy as np
import pytest
import torch
from mmengine.structures import InstanceData
from torch import nn

from mmpose.registry import MODELS
from mmpose.structures import PoseDataSample
from mmpose.structures.bbox import get_warp_matrix

import lowlight_mm  # noqa: F401
from lowlight_mm.models.ops import sikr_coords

INPUT = (48, 64)  # (w, h): stride 4 over a 12x16 heatmap
K = 4
FLIP = [0, 2, 1, 3]  # joints 1 and 2 are a left/right pair


def _identity_head(**kw):
    """A head whose 3x3 conv passes K feature channels through unchanged."""
    head = MODELS.build(dict(
        type='SIKRHead', in_channels=K, num_joints=K,
        decoder=dict(type='RegressionLabel', input_size=INPUT), **kw))
    with torch.no_grad():
        head.final_layer.weight.zero_()
        head.final_layer.bias.zero_()
        for k in range(K):
            head.final_layer.weight[k, k, 1, 1] = 1.0
    return head


def _random_head(seed):
    """A head on 8 channels with large random weights, so outputs vary."""
    torch.manual_seed(seed)
    head = MODELS.build(dict(
        type='SIKRHead', in_channels=8, num_joints=K,
        decoder=dict(type='RegressionLabel', input_size=INPUT)))
    nn.init.normal_(head.final_layer.weight, std=0.5)
    return head


def _sample(center=(100., 80.), scale=(60., 80.)):
    s = PoseDataSample(metainfo=dict(
        flip_indices=FLIP, input_size=INPUT,
        input_center=np.array(center, np.float32),
        input_scale=np.array(scale, np.float32)))
    s.gt_instances = InstanceData(bboxes=np.zeros((1, 4), np.float32),
                                  bbox_scores=np.ones(1, np.float32))
    return s


def _peaks(points, peak_logit=2.0, bg=-30.0):
    """Logits (1, K, 16, 12) with one sharp peak per joint at (x, y)."""
    z = torch.full((1, K, 16, 12), bg)
    for k, (x, y) in enumerate(points):
        z[0, k, y, x] = peak_logit
    return z


def test_sharp_peak_decodes_to_input_space_with_sigmoid_score():
    head = _identity_head()
    points = [(3, 5), (0, 0), (11, 15), (6, 7)]
    preds = head.predict((_peaks(points), ), [_sample()], test_cfg={})
    kpts, scores = preds[0].keypoints, preds[0].keypoint_scores
    assert kpts.shape == (1, K, 2) and scores.shape == (1, K)
    # heatmap pixel (x, y) is input pixel (4x, 4y) at stride 4
    np.testing.assert_allclose(kpts[0], np.array(points) * 4.0, atol=1e-4)
    np.testing.assert_allclose(scores[0], 1 / (1 + np.exp(-2.0)), rtol=1e-6)


def test_image_space_through_mmpose_affine():
    head = _identity_head()
    estimator = MODELS.build(dict(
        type='TopdownPoseEstimator',
        backbone=dict(type='FastPoseResNet', depth=18),
        head=dict(type='SIKRHead', in_channels=512, num_joints=K)))
    sample = _sample(center=(100., 80.), scale=(60., 80.))
    points = [(3, 5), (1, 2), (10, 14), (6, 7)]
    preds = head.predict((_peaks(points), ), [sample], test_cfg={})
    out = estimator.add_pred_to_datasample(preds, None, [sample])[0]
    img_kpts = out.pred_instances.keypoints[0]
    # invert the warp TopdownAffine used: input = M @ [img, 1]
    m = get_warp_matrix(sample.input_center, sample.input_scale, 0.,
                        output_size=INPUT)
    m3 = np.vstack([m, [0, 0, 1]])
    inv = np.linalg.inv(m3)
    inp = np.array(points, np.float64) * 4.0
    expected = (inv[:2, :2] @ inp.T).T + inv[:2, 2]
    np.testing.assert_allclose(img_kpts, expected, atol=1e-3)


def test_flip_test_on_symmetric_input_gives_symmetric_keypoints():
    head = _random_head(seed=0)
    feats = torch.randn(2, 8, 16, 12)
    # as TopdownPoseEstimator does for a left-right symmetric image, whose
    # flipped copy is itself
    sym = feats + feats.flip(-1)
    preds, heatmaps = head.predict(
        [(sym, ), (sym, )], [_sample(), _sample()],
        test_cfg=dict(flip_test=True, shift_coords=True,
                      output_heatmaps=True))
    for pred in preds:
        k, s = pred.keypoints[0], pred.keypoint_scores[0]
        for a, b in enumerate(FLIP):
            assert k[a, 0] + k[b, 0] == pytest.approx(INPUT[0] - 1, abs=1e-4)
            assert k[a, 1] == pytest.approx(k[b, 1], abs=1e-4)
            assert s[a] == pytest.approx(s[b], abs=1e-6)
    assert heatmaps[0].heatmaps.shape == (K, 16, 12)
    # the averaged confidence map of a pair mirrors its partner's
    hm = heatmaps[0].heatmaps
    torch.testing.assert_close(hm[1], hm[2].flip(-1))


def test_flip_average_matches_manual_combination():
    head = _random_head(seed=1)
    f, g = torch.randn(1, 8, 16, 12), torch.randn(1, 8, 16, 12)
    preds = head.predict([(f, ), (g, )], [_sample()],
                         test_cfg=dict(flip_test=True, shift_coords=False))
    with torch.no_grad():
        c1, s1 = sikr_coords(head((f, )))
        c2, s2 = sikr_coords(head((g, )))
    c2 = c2[:, FLIP]
    c2[..., 0] = 1 - c2[..., 0]
    expected = (c1 + c2)[0].numpy() / 2 * np.array(INPUT)
    np.testing.assert_allclose(preds[0].keypoints[0], expected, atol=1e-4)
    np.testing.assert_allclose(preds[0].keypoint_scores[0],
                               ((s1 + s2[:, FLIP]) / 2)[0].numpy(), atol=1e-6)


def test_loss_uses_codec_labels_and_weights():
    torch.manual_seed(2)
    head = MODELS.build(dict(type='SIKRHead', in_channels=8, num_joints=K))
    feats = (torch.randn(3, 8, 16, 12), )
    samples = []
    labels = torch.rand(3, K, 2)
    weights = torch.tensor([[1., 0., 1., 1.]] * 3)
    for b in range(3):
        s = PoseDataSample()
        s.gt_instance_labels = InstanceData(
            keypoint_labels=labels[b:b + 1], keypoint_weights=weights[b:b + 1])
        samples.append(s)
    losses = head.loss(feats, samples)
    with torch.no_grad():
        coords, _ = sikr_coords(head(feats))
    # AlphaPose's weighted L1, written out: visible joints, both axes, / B.
    c, lab, w = coords.numpy(), labels.numpy(), weights.numpy()
    expected = (np.abs(c - lab) * w[..., None]).sum() / 3
    assert losses['loss_kpt'].item() == pytest.approx(expected, rel=1e-5)
    assert 0.0 <= losses['acc_pose'].item() <= 1.0
    losses['loss_kpt'].backward()
    assert head.final_layer.weight.grad.abs().sum() > 0


def test_loss_on_a_hand_worked_case():
    """Logits that peak at one pixel give coords (x / W, y / H); the L1 by hand."""
    head = _identity_head()
    H, W = 16, 12
    peaks = [[(3, 4), (6, 8), (0, 0), (11, 15)],   # (x, y) per joint, sample 0
             [(9, 2), (6, 8), (4, 12), (2, 1)]]    # sample 1
    feats = torch.full((2, K, H, W), -30.0)  # sigmoid(-30) ~ 1e-13: the rest is ~0
    for b, row in enumerate(peaks):
        for k, (x, y) in enumerate(row):
            feats[b, k, y, x] = 30.0
    labels = torch.tensor([[[3 / W, 6 / H], [0.5, 0.5], [0.25, 0.0], [0.0, 0.0]],
                           [[9 / W, 2 / H], [1.0, 1.0], [4 / W, 12 / H], [0.5, 0.5]]])
    weights = torch.tensor([[1., 1., 1., 0.], [1., 1., 0., 1.]])
    samples = []
    for b in range(2):
        s = PoseDataSample()
        s.gt_instance_labels = InstanceData(
            keypoint_labels=labels[b:b + 1], keypoint_weights=weights[b:b + 1])
        samples.append(s)
    # sample 0: k0 |4-6|/16 = 1/8; k1 0 + 0; k2 1/4 + 0; k3 weight 0.
    # sample 1: k0 0; k1 |0.5-1| + |0.5-1| = 1; k2 weight 0; k3 |2/12-.5| + |1/16-.5|.
    expected = (1 / 8 + 1 / 4 + 1 + (0.5 - 2 / 12) + (0.5 - 1 / 16)) / 2
    loss = head.loss((feats, ), samples)['loss_kpt'].item()
    assert loss == pytest.approx(expected, abs=1e-6)


def test_init_and_state_dict_load_verbatim():
    head = MODELS.build(dict(type='SIKRHead', in_channels=128, num_joints=17))
    head.init_weights()
    w = head.final_layer.weight
    assert abs(w.std().item() - 0.001) < 2e-4
    assert head.final_layer.bias.abs().max().item() == 0.0
    assert set(head.state_dict()) == {'final_layer.weight', 'final_layer.bias'}
    # IntegralRegressionHead's pre-hook lstrips the prefix's characters and
    # re-routes 'final_layer' keys; this head must load its keys unchanged.
    parent = nn.Module()
    parent.head = MODELS.build(
        dict(type='SIKRHead', in_channels=128, num_joints=17))
    sd = {'head.' + k: torch.randn_like(v) for k, v in head.state_dict().items()}
    result = parent.load_state_dict(sd, strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    torch.testing.assert_close(parent.head.final_layer.weight,
                               sd['head.final_layer.weight'])


def test_rejects_multiple_input_features():
    with pytest.raises(ValueError, match='in_channels must be an int'):
        MODELS.build(dict(type='SIKRHead', in_channels=[64, 128],
                          num_joints=17))
