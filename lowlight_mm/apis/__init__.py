"""lowlight_mm.apis."""
