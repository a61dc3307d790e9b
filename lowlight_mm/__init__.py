"""lowlight_mm: robust skeleton-based action recognition in the dark, for MMPose and MMAction2.

Importing the package registers every plugin module into the mmpose or
mmaction registries, so configs need only::

    custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
"""
from .version import __version__

# First: repairs the upstream stack before any of it is imported (see compat.py).
from . import compat  # noqa: F401,E402

# Registration side effects: pose-side modules into mmpose.registry,
# action-side ones into mmaction.registry.
from . import datasets, lowlight, models, transforms  # noqa: F401,E402

__all__ = ['__version__']
