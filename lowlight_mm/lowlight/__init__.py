"""lowlight_mm.lowlight."""
