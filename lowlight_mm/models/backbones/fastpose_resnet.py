"""FastPoseResNet: AlphaPose's SE-ResNet backbone (``layers/SE_Resnet.py``).

The layout and parameter names are torchvision's ResNet (``conv1``, ``bn1``,
``layer{1..4}.{i}.conv{1,2,3}``, ``bn{1,2,3}``, ``downsample.{0,1}``), so
ImageNet weights from ``torchvision://resnetN`` load into it as AlphaPose
loads them. AlphaPose adds a squeeze-excitation block ``se`` (``fc.0``
Linear C->C, ReLU, ``fc.2`` Linear C->C, Sigmoid; no channel reduction) only
in blocks that have a downsample; it rescales the last BN's output before the
residual add.
"""
from typing import Sequence, Tuple

import torch.nn.functional as F
from mmengine.model import BaseModule
from torch import Tensor, nn
from torch.nn.modules.batchnorm import _BatchNorm

from mmpose.registry import MODELS

from ..init_cfgs import conv_bn_init_cfg

__all__ = ['FastPoseResNet', 'SELayer']


class SELayer(nn.Module):
    """Squeeze-excitation without reduction, as in AlphaPose.

    Args:
        channels (int): C.
    """

    def __init__(self, channels: int):
        super().__init__()
        self.fc = nn.Sequential(
            nn.Linear(channels, channels), nn.ReLU(inplace=True),
            nn.Linear(channels, channels), nn.Sigmoid())

    def forward(self, x: Tensor) -> Tensor:
        """x: (B, C, H, W) -> (B, C, H, W)."""
        w = self.fc(x.mean(dim=(2, 3)))
        return x * w[:, :, None, None]


class _BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, inplanes, planes, stride=1, downsample=None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes, momentum=0.1)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes, momentum=0.1)
        self.downsample = downsample
        self.se = SELayer(planes) if downsample is not None else None

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)), inplace=True)
        out = self.bn2(self.conv2(out))
        if self.se is not None:
            out = self.se(out)
        identity = self.downsample(x) if self.downsample is not None else x
        return F.relu(out + identity)


class _Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, inplanes, planes, stride=1, downsample=None):
        super().__init__()
        width = planes * self.expansion
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes, momentum=0.1)
        # Stride on the 3x3 conv, as torchvision and AlphaPose do.
        self.conv2 = nn.Conv2d(planes, planes, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes, momentum=0.1)
        self.conv3 = nn.Conv2d(planes, width, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(width, momentum=0.1)
        self.downsample = downsample
        self.se = SELayer(width) if downsample is not None else None

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)), inplace=True)
        out = F.relu(self.bn2(self.conv2(out)), inplace=True)
        out = self.bn3(self.conv3(out))
        if self.se is not None:
            out = self.se(out)
        identity = self.downsample(x) if self.downsample is not None else x
        return F.relu(out + identity)


@MODELS.register_module()
class FastPoseResNet(BaseModule):
    """AlphaPose's SE-ResNet, the FastPose backbone.

    Args:
        depth (int): 18, 34, 50, 101 or 152.
        out_indices (sequence[int]): stages whose outputs are returned
            (0..3). Defaults to ``(3, )``.
        frozen_stages (int): stages (with the stem, from -1 = none) whose
            parameters are frozen and BN put in eval mode.
        norm_eval (bool): keep every BN in eval mode while training.
        base_channels (int): width of the stem and the first stage (64 in
            AlphaPose and torchvision); stage i has ``base_channels * 2**i``
            planes. Smaller widths make CPU-sized models for the toy world.
        strides (sequence[int]): the stride of each of the four stages
            (AlphaPose: ``(1, 2, 2, 2)``, output stride 32). ``(1, 2, 2, 1)``
            keeps stage 4 at stride 16, for inputs so small that a stride-32
            map has only a few cells (the toy world's 64x48).
        init_cfg (dict | list, optional): e.g.
            ``dict(type='Pretrained', checkpoint='torchvision://resnet50')``,
            which fills every weight except the SE blocks'.

    Inputs / outputs: ``x`` (B, 3, H, W) -> tuple of (B, C_i, H/2^(i+2),
    W/2^(i+2)) at the default strides; C_3 = 32 * base_channels for depth
    >= 50, 8 * base_channels otherwise (2048 and 512 at the default width).
    """

    arch_settings = {
        18: (_BasicBlock, (2, 2, 2, 2)),
        34: (_BasicBlock, (3, 4, 6, 3)),
        50: (_Bottleneck, (3, 4, 6, 3)),
        101: (_Bottleneck, (3, 4, 23, 3)),
        152: (_Bottleneck, (3, 8, 36, 3)),
    }

    def __init__(self,
                 depth: int = 50,
                 out_indices: Sequence[int] = (3, ),
                 frozen_stages: int = -1,
                 norm_eval: bool = False,
                 base_channels: int = 64,
                 strides: Sequence[int] = (1, 2, 2, 2),
                 init_cfg=None):
        super().__init__(conv_bn_init_cfg() if init_cfg is None else init_cfg)
        if depth not in self.arch_settings:
            raise KeyError(f'invalid depth {depth} for FastPoseResNet; '
                           f'expected one of {sorted(self.arch_settings)}')
        if not out_indices or any(i not in range(4) for i in out_indices):
            raise ValueError(
                f'out_indices must be a non-empty subset of 0..3, got '
                f'{out_indices!r}')
        self.depth = depth
        self.out_indices = tuple(out_indices)
        self.frozen_stages = frozen_stages
        self.norm_eval = norm_eval
        block, stage_blocks = self.arch_settings[depth]

        if base_channels < 1:
            raise ValueError(f'base_channels must be >= 1, got {base_channels}')
        self.base_channels = int(base_channels)
        if len(strides) != 4 or any(s not in (1, 2) for s in strides):
            raise ValueError(f'strides must be four values of 1 or 2, got {strides!r}')
        self.strides = tuple(int(s) for s in strides)
        c = self.base_channels
        self.conv1 = nn.Conv2d(3, c, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(c, eps=1e-5, momentum=0.1)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        self.inplanes = c
        for i, num_blocks in enumerate(stage_blocks):
            self.add_module(
                f'layer{i + 1}',
                self._make_layer(block, c * 2**i, num_blocks, self.strides[i]))
        self.out_channels = tuple(c * 2**i * block.expansion
                                  for i in range(4))
        self._freeze_stages()

    def _make_layer(self, block, planes, num_blocks, stride):
        downsample = None
        if stride != 1 or self.inplanes != planes * block.expansion:
            downsample = nn.Sequential(
                nn.Conv2d(self.inplanes, planes * block.expansion, 1, stride,
                          bias=False),
                nn.BatchNorm2d(planes * block.expansion, momentum=0.1))
        layers = [block(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes * block.expansion
        layers += [
            block(self.inplanes, planes) for _ in range(1, num_blocks)
        ]
        return nn.Sequential(*layers)

    def _freeze_stages(self):
        if self.frozen_stages < 0:
            return
        mods = [self.conv1, self.bn1] + [
            getattr(self, f'layer{i}') for i in range(1, self.frozen_stages + 1)
        ]
        for m in mods:
            m.eval()
            for p in m.parameters():
                p.requires_grad = False

    def forward(self, x: Tensor) -> Tuple[Tensor, ...]:
        x = self.maxpool(F.relu(self.bn1(self.conv1(x)), inplace=True))
        outs = []
        for i in range(4):
            x = getattr(self, f'layer{i + 1}')(x)
            if i in self.out_indices:
                outs.append(x)
        return tuple(outs)

    def train(self, mode: bool = True):
        super().train(mode)
        self._freeze_stages()
        if mode and self.norm_eval:
            for m in self.modules():
                if isinstance(m, _BatchNorm):
                    m.eval()
        return self
