"""SIKRLoss reductions on hand-made tensors."""
import pytest
import torch

from mmpose.registry import MODELS

import lowlight_mm  # noqa: F401


def _tensors():
    pred = torch.tensor([[[0.1, 0.2], [0.5, 0.5]],
                         [[0.9, 0.0], [0.3, 0.7]]])
    target = torch.tensor([[[0.2, 0.2], [0.0, 1.0]],
                           [[0.6, 0.4], [0.3, 0.1]]])
    weights = torch.tensor([[1., 0.], [1., 1.]])
    return pred, target, weights


def test_alphapose_reduction_sums_joints_axes_over_batch():
    pred, target, weights = _tensors()
    loss = MODELS.build(dict(type='SIKRLoss'))(pred, target, weights)
    # visible: (b0,k0): 0.1 + 0; (b1,k0): 0.3 + 0.4; (b1,k1): 0 + 0.6
    assert loss.item() == pytest.approx((0.1 + 0.3 + 0.4 + 0.6) / 2)


def test_mean_and_sum_reductions_and_loss_weight():
    pred, target, weights = _tensors()
    mean = MODELS.build(dict(type='SIKRLoss', reduction='mean'))
    assert mean(pred, target, weights).item() == pytest.approx(1.4 / 8)
    total = MODELS.build(dict(type='SIKRLoss', reduction='sum',
                              loss_weight=2.0))
    assert total(pred, target, weights).item() == pytest.approx(2.8)
    unweighted = MODELS.build(dict(type='SIKRLoss', use_target_weight=False))
    assert unweighted(pred, target, weights).item() == pytest.approx(
        (0.1 + 0.5 + 0.5 + 0.3 + 0.4 + 0.6) / 2)


def test_bad_arguments_are_named():
    pred, target, weights = _tensors()
    with pytest.raises(ValueError, match='reduction must be one of'):
        MODELS.build(dict(type='SIKRLoss', reduction='median'))
    loss = MODELS.build(dict(type='SIKRLoss'))
    with pytest.raises(ValueError, match=r'weights must have shape \(B, K\)'):
        loss(pred, target, weights[:, :1])
    with pytest.raises(ValueError, match=r'\(B, K, 2\)'):
        loss(pred, target[:, :1], weights)
