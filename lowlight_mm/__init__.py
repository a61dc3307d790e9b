"""lowlight_mm: robust skeleton-based action recognition in the dark, for MMPose and MMAction2.

Importing the package registers every plugin module into the mmpose or
mmaction registries, so configs need only::

    custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
"""
import os.path as osp

from .version import __version__

# First: repairs the upstream stack before any of it is imported (see compat.py).
from . import compat  # noqa: F401,E402

# Registration side effects: pose-side modules into mmpose.registry,
# action-side ones into mmaction.registry.
from . import datasets, lowlight, models, transforms  # noqa: F401,E402



def get_config_path(name):
    """Absolute path of a config shipped with lowlight_mm.

    Configs live in ``configs/`` of a checkout and are installed as
    ``lowlight_mm/.mim/configs`` (a symlink in editable installs).

    Args:
        name (str): path relative to ``configs/``, e.g.
            ``'pose/td-hm_res18_toy-128x96.py'``.

    Returns:
        str: the absolute path.

    Raises:
        FileNotFoundError: if no shipped config has that name.
    """
    path = osp.join(osp.dirname(osp.abspath(__file__)), '.mim', 'configs', name)
    if not osp.isfile(path):
        raise FileNotFoundError(f'lowlight_mm ships no config {name!r} (looked for {path})')
    return path


__all__ = ['__version__', 'get_config_path']
