"""lowlight_mm: robust skeleton-based action recognition in the dark, for MMPose and MMAction2.

Importing the package applies the upstream work-arounds (:mod:`.compat`) and
registers every plugin module into the mmpose or mmaction registries, so
configs need only::

    custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)

Registration is lazy, through mmengine's own mechanism: each registry imports
the modules named in its ``locations`` on its first lookup (``get``, ``in``,
``build``), and ``import lowlight_mm`` appends the plugin's modules there. A
lookup of ``'SIKRHead'`` thus imports ``mmpose.models`` and then
``lowlight_mm.models``. Eager imports would cost about 2 s of mmpose.datasets
and mmpose.models that a bridge or threshold user never needs. A registry
that has already imported its locations gets the plugin's modules imported
at once. Subpackages are importable as attributes (``lowlight_mm.bridge``).
"""
import importlib
import os.path as osp

from .version import __version__

# First: repairs the upstream stack before any of it is imported (see compat.py).
from . import compat  # noqa: F401,E402

# (registry module, registry, plugin module whose classes register into it)
REGISTRATIONS = (
    ('mmpose.registry', 'MODELS', 'lowlight_mm.models'),
    ('mmpose.registry', 'DATASETS', 'lowlight_mm.datasets'),
    ('mmpose.registry', 'TRANSFORMS', 'lowlight_mm.lowlight.transforms'),
    ('mmpose.registry', 'TRANSFORMS', 'lowlight_mm.datasets.transforms'),
    ('mmaction.registry', 'TRANSFORMS', 'lowlight_mm.transforms'),
    ('mmpose.registry', 'OPTIM_WRAPPERS', 'lowlight_mm.engine'),
    ('mmpose.registry', 'METRICS', 'lowlight_mm.evaluation.pose_metrics'),
    ('mmaction.registry', 'OPTIM_WRAPPERS', 'lowlight_mm.engine'),
)


def _register():
    for registry_module, name, location in REGISTRATIONS:
        registry = getattr(importlib.import_module(registry_module), name)
        if registry._imported:  # its locations were imported already: so must ours be
            importlib.import_module(location)
        elif location not in registry._locations:
            # A new list: mmengine's default `locations=[]` is shared between registries.
            registry._locations = [*registry._locations, location]


_register()

_SUBPACKAGES = ('bridge', 'compat', 'datasets', 'engine', 'fileio', 'lowlight', 'models',
                'thresholds', 'transforms')


def __getattr__(name):
    if name in _SUBPACKAGES:
        return importlib.import_module(f'{__name__}.{name}')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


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
