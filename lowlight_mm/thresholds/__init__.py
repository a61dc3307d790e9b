"""lowlight_mm.thresholds."""
