"""lowlight_mm.datasets."""
from .coco_night import CocoNightDataset

__all__ = ['CocoNightDataset']
