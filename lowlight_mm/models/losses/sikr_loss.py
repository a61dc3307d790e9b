"""The L1 coordinate loss of Symmetric Integral Keypoint Regression."""
from typing import Optional

from torch import Tensor, nn

from mmpose.registry import MODELS

__all__ = ['SIKRLoss', 'sikr_l1_loss']

_REDUCTIONS = ('alphapose', 'mean', 'sum')


def sikr_l1_loss(pred: Tensor,
                 target: Tensor,
                 weights: Optional[Tensor] = None,
                 reduction: str = 'alphapose') -> Tensor:
    """Weighted L1 distance between coordinates.

    Args:
        pred (Tensor): predicted normalised coordinates, shape (B, K, 2).
        target (Tensor): target normalised coordinates, shape (B, K, 2).
        weights (Tensor, optional): per-joint 0/1 weights, shape (B, K).
            ``None`` weighs every joint 1.
        reduction (str): ``'alphapose'`` sums over joints and both axes and
            divides by B (AlphaPose's ``weighted_l1_loss``); ``'mean'``
            averages over all B*K*2 elements; ``'sum'`` sums them.

    Returns:
        Tensor: scalar loss.
    """
    if reduction not in _REDUCTIONS:
        raise ValueError(
            f'reduction must be one of {_REDUCTIONS}, got {reduction!r}')
    if pred.shape != target.shape or pred.ndim != 3:
        raise ValueError(
            f'pred and target must both have shape (B, K, 2); got '
            f'{tuple(pred.shape)} and {tuple(target.shape)}')
    err = (pred - target.to(pred.dtype)).abs()
    if weights is not None:
        if weights.shape != pred.shape[:2]:
            raise ValueError(
                f'weights must have shape (B, K) = {tuple(pred.shape[:2])}, '
                f'got {tuple(weights.shape)}')
        err = err * weights.to(err.dtype).unsqueeze(-1)
    if reduction == 'alphapose':
        return err.sum() / pred.shape[0]
    if reduction == 'mean':
        return err.mean()
    return err.sum()


@MODELS.register_module()
class SIKRLoss(nn.Module):
    """L1 loss on SIKR coordinates (AlphaPose's ``L1JointRegression``).

    ``L = (1 / B) * sum_{b,k,d} w_{b,k} * |pred - target|`` by default. The
    confidence is not supervised.

    Args:
        reduction (str): ``'alphapose'`` (default), ``'mean'`` or ``'sum'``;
            see :func:`sikr_l1_loss`.
        use_target_weight (bool): multiply by the visibility weights.
            Defaults to True.
        loss_weight (float): scale of the loss. Defaults to 1.0.
    """

    def __init__(self,
                 reduction: str = 'alphapose',
                 use_target_weight: bool = True,
                 loss_weight: float = 1.0):
        super().__init__()
        if reduction not in _REDUCTIONS:
            raise ValueError(
                f'reduction must be one of {_REDUCTIONS}, got {reduction!r}')
        self.reduction = reduction
        self.use_target_weight = use_target_weight
        self.loss_weight = loss_weight

    def forward(self,
                pred_coords: Tensor,
                target_coords: Tensor,
                weights: Optional[Tensor] = None) -> Tensor:
        """Args:
            pred_coords (Tensor): shape (B, K, 2).
            target_coords (Tensor): shape (B, K, 2).
            weights (Tensor, optional): shape (B, K).

        Returns:
            Tensor: scalar loss.
        """
        w = weights if self.use_target_weight else None
        loss = sikr_l1_loss(pred_coords, target_coords, w, self.reduction)
        return loss * self.loss_weight
