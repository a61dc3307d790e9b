"""Evaluation pieces: metafile writer and model-zoo renderer, leaderboard.

Submodules are imported on use (``from lowlight_mm.evaluation import
metafile``); importing this package costs nothing.
"""
