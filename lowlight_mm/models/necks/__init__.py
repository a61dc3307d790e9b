"""lowlight_mm.models.necks."""
from .duc_neck import DUC, DUCNeck

__all__ = ['DUC', 'DUCNeck']
