"""lowlight_mm.datasets."""
