"""lowlight_mm.models.losses."""
from .sikr_loss import SIKRLoss, sikr_l1_loss

__all__ = ['SIKRLoss', 'sikr_l1_loss']
