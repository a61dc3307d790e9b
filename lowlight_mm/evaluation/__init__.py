"""lowlight_mm.evaluation."""
