"""lowlight_mm.datasets: CocoNightDataset and AlphaPose's box augmentation."""
from .coco_night import CocoNightDataset
from .transforms import AlphaPoseBBoxTransform

__all__ = ['CocoNightDataset', 'AlphaPoseBBoxTransform']
