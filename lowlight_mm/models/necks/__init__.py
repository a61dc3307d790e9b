"""lowlight_mm.models.necks."""
