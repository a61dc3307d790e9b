"""Symmetric Integral Keypoint Regression (SIKR), the functional core.

This reproduces AlphaPose's sigmoid-mode integral (``_integral_tensor`` in
``alphapose/utils/transforms.py``) and its symmetric backward
(``IngetralCoordinate`` in ``alphapose/models/criterion.py``):

* ``c = sigmoid(z)``; the joint confidence is ``max_pixels c``;
* ``p = c / sum_pixels c``; marginals ``p_x(x) = sum_y p(y, x)``;
* ``J_x = sum_x x * p_x(x)``; the coordinate is ``J_x / W`` (and ``J_y / H``);
* backward: ``dJ_x / dp_x(x)`` is replaced by ``A * sgn(x - J_x)`` with
  ``sgn(0) = +1`` (``A = 2`` in AlphaPose); everything else is plain autograd.
"""
from typing import Optional, Tuple

import torch
from torch import Tensor

__all__ = ['SymmetricIntegral', 'symmetric_integral', 'sikr_coords']


class SymmetricIntegral(torch.autograd.Function):
    """``J = sum_x x * p(x)`` over the last axis, with the symmetric gradient.

    Forward is the exact expectation. Backward returns
    ``grad_J * A * s(x)`` with ``s(x) = -1`` where ``x < J`` and ``+1``
    elsewhere (so ``sgn(0) = +1``). AlphaPose also forces ``s = +1`` where
    ``J > W``; that cannot happen for a normalised ``p`` but is kept so the
    two implementations agree on any input.
    """

    @staticmethod
    def forward(ctx, marginal: Tensor, amplitude: float) -> Tensor:
        """Args:
            marginal (Tensor): marginal distribution, shape (..., W).
            amplitude (float): the gradient amplitude A.

        Returns:
            Tensor: the expectation J, shape (...).
        """
        width = marginal.shape[-1]
        pos = torch.arange(width, dtype=marginal.dtype, device=marginal.device)
        coord = (marginal * pos).sum(dim=-1)
        ctx.save_for_backward(coord)
        ctx.amplitude = amplitude
        ctx.width = width
        return coord

    @staticmethod
    def backward(ctx, grad_coord: Tensor):
        (coord, ) = ctx.saved_tensors
        pos = torch.arange(ctx.width, dtype=coord.dtype, device=coord.device)
        coord = coord.unsqueeze(-1)
        below = (pos < coord) & ~(coord > ctx.width)
        sign = torch.where(below, -1.0, 1.0).to(grad_coord.dtype)
        return grad_coord.unsqueeze(-1) * (ctx.amplitude * sign), None


def symmetric_integral(marginal: Tensor,
                       amplitude: Optional[float] = 2.0) -> Tensor:
    """Expectation of positions ``0..W-1`` under ``marginal``.

    Args:
        marginal (Tensor): marginal distribution, shape (..., W).
        amplitude (float, optional): symmetric-gradient amplitude A; ``None``
            keeps the true gradient ``x``.

    Returns:
        Tensor: the expectation, shape (...).
    """
    if amplitude is None:
        pos = torch.arange(
            marginal.shape[-1], dtype=marginal.dtype, device=marginal.device)
        return (marginal * pos).sum(dim=-1)
    return SymmetricIntegral.apply(marginal, float(amplitude))


def sikr_coords(logits: Tensor,
                amplitude: Optional[float] = 2.0) -> Tuple[Tensor, Tensor]:
    """Normalised keypoint coordinates and confidences from SIKR logits.

    Computed in fp32 whatever the input dtype, with autocast off, because the
    normalisation sums H*W sigmoids and fp16 loses the sub-pixel expectation.

    Args:
        logits (Tensor): raw head output z, shape (B, K, H, W).
        amplitude (float, optional): symmetric-gradient amplitude A (AlphaPose
            uses 2). ``None`` gives the plain gradient, for ablations.

    Returns:
        tuple:
        - coords (Tensor): (J_x / W, J_y / H), shape (B, K, 2), fp32.
        - scores (Tensor): max-pixel sigmoid confidence, shape (B, K), fp32.
    """
    if logits.ndim != 4:
        raise ValueError(
            f'sikr_coords expects logits of shape (B, K, H, W), got '
            f'{tuple(logits.shape)}')
    B, K, H, W = logits.shape
    with torch.autocast(device_type=logits.device.type, enabled=False):
        conf = logits.float().sigmoid()
        scores = conf.reshape(B, K, H * W).amax(dim=-1)
        # Marginalise first, normalise after: the same p_x, p_y (and the same
        # gradients) without materialising p over all H*W pixels.
        c_x = conf.sum(dim=2)  # (B, K, W)
        c_y = conf.sum(dim=3)  # (B, K, H)
        total = c_x.sum(dim=-1, keepdim=True)
        p_x = c_x / total
        p_y = c_y / total
        j_x = symmetric_integral(p_x, amplitude)
        j_y = symmetric_integral(p_y, amplitude)
        coords = torch.stack([j_x / W, j_y / H], dim=-1)
    return coords, scores
