"""lowlight_mm.models.heads."""
from .sikr_head import SIKRHead

__all__ = ['SIKRHead']
