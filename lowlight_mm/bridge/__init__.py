"""lowlight_mm.bridge."""
