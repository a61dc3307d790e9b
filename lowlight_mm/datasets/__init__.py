"""lowlight_mm.datasets: CocoNightDataset, the online toy world and AlphaPose's box augmentation."""
from .coco_night import CocoNightDataset
from .toy_online import ToyOnlineDataset
from .transforms import AlphaPoseBBoxTransform

__all__ = ['CocoNightDataset', 'ToyOnlineDataset', 'AlphaPoseBBoxTransform']
