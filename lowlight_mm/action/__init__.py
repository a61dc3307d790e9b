"""lowlight_mm.action: the MMAction2-side modules (class-subset head, metrics, hooks)."""
from .heads import ClassSubsetGCNHead
from .metrics import ConfusionFigureHook, PerClassAccMetric

__all__ = ['ClassSubsetGCNHead', 'PerClassAccMetric', 'ConfusionFigureHook']
