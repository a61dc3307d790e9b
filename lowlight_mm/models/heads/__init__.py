"""lowlight_mm.models.heads."""
