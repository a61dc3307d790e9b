"""lowlight_mm.models.ops: tensor-level cores (the symmetric integral)."""
from .integral import SymmetricIntegral, sikr_coords, symmetric_integral

__all__ = ['SymmetricIntegral', 'sikr_coords', 'symmetric_integral']
