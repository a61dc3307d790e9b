"""lowlight_mm.models.ops."""
