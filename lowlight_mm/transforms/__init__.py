"""lowlight_mm.transforms."""
