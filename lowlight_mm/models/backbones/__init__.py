"""lowlight_mm.models.backbones."""
from .fastpose_resnet import FastPoseResNet, SELayer

__all__ = ['FastPoseResNet', 'SELayer']
