"""lowlight_mm.social."""
