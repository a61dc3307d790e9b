"""DUCNeck: FastPose's pixel-shuffle upsampling neck."""
from typing import Optional, Sequence, Tuple

from mmengine.model import BaseModule
from torch import Tensor, nn

from mmpose.registry import MODELS

from ..init_cfgs import conv_bn_init_cfg

__all__ = ['DUC', 'DUCNeck']


class DUC(nn.Module):
    """Dense upsampling convolution: 3x3 conv (no bias) -> BN -> ReLU -> PixelShuffle.

    Args:
        in_channels (int): C_in.
        out_channels (int): conv channels; the output has
            ``out_channels / upscale_factor**2`` channels.
        upscale_factor (int): r.

    Inputs / outputs: (B, C_in, H, W) -> (B, out_channels / r^2, rH, rW).
    """

    def __init__(self, in_channels: int, out_channels: int,
                 upscale_factor: int = 2):
        super().__init__()
        if out_channels % upscale_factor**2:
            raise ValueError(
                f'DUC out_channels ({out_channels}) must be divisible by '
                f'upscale_factor**2 ({upscale_factor**2})')
        self.conv = nn.Conv2d(
            in_channels, out_channels, 3, padding=1, bias=False)
        self.bn = nn.BatchNorm2d(out_channels, momentum=0.1)
        self.relu = nn.ReLU(inplace=True)
        self.pixel_shuffle = nn.PixelShuffle(upscale_factor)

    def forward(self, x: Tensor) -> Tensor:
        return self.pixel_shuffle(self.relu(self.bn(self.conv(x))))


@MODELS.register_module()
class DUCNeck(BaseModule):
    """FastPose's neck: PixelShuffle(2), then DUC blocks ``duc1``, ``duc2``...

    With the defaults (``in_channels=2048``) it is AlphaPose's FastPose:
    PixelShuffle(2) -> DUC(512->1024, x2) -> DUC(256->512, x2), output 128
    channels at 8x the backbone's resolution. ``conv_dim=256`` gives
    AlphaPose's wide variant, whose last DUC is 256->1024 (output 256).

    Args:
        in_channels (int): channels of the backbone's last feature map.
        duc_channels (sequence[int], optional): conv channels of each DUC.
            Defaults to ``(1024, 4 * conv_dim)``.
        conv_dim (int): output channels when ``duc_channels`` is None
            (AlphaPose's ``CONV_DIM``: 128 or 256).
        upscale_factor (int): r of the leading PixelShuffle and every DUC.
        init_cfg (dict, optional): initialisation config.

    Inputs / outputs: tuple whose last item is (B, in_channels, H, W) ->
    one-item tuple (B, duc_channels[-1] / r^2, H * r^(n+1), W * r^(n+1)).
    """

    def __init__(self,
                 in_channels: int = 2048,
                 duc_channels: Optional[Sequence[int]] = None,
                 conv_dim: int = 128,
                 upscale_factor: int = 2,
                 init_cfg=None):
        super().__init__(conv_bn_init_cfg() if init_cfg is None else init_cfg)
        r2 = upscale_factor**2
        if in_channels % r2:
            raise ValueError(f'DUCNeck in_channels ({in_channels}) must be '
                             f'divisible by upscale_factor**2 ({r2})')
        if duc_channels is None:
            duc_channels = (1024, conv_dim * r2)
        self.suffle1 = nn.PixelShuffle(upscale_factor)
        channels = in_channels // r2
        for i, out in enumerate(duc_channels):
            self.add_module(f'duc{i + 1}', DUC(channels, out, upscale_factor))
            channels = out // r2
        self.num_ducs = len(duc_channels)
        self.out_channels = channels

    def forward(self, inputs: Tuple[Tensor]) -> Tuple[Tensor]:
        x = self.suffle1(inputs[-1])
        for i in range(self.num_ducs):
            x = getattr(self, f'duc{i + 1}')(x)
        return (x, )
