"""lowlight_mm.models."""
