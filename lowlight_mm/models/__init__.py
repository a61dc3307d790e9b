"""lowlight_mm.models: FastPose (SE-ResNet + DUC neck) with the SIKR head.

Importing this package registers ``FastPoseResNet``, ``DUCNeck``,
``SIKRHead`` and ``SIKRLoss`` into ``mmpose.registry.MODELS``.
"""
from .backbones import FastPoseResNet
from .heads import SIKRHead
from .losses import SIKRLoss
from .necks import DUCNeck
from .ops import sikr_coords

__all__ = ['FastPoseResNet', 'DUCNeck', 'SIKRHead', 'SIKRLoss', 'sikr_coords']
