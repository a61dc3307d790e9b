"""lowlight_mm.models.backbones."""
