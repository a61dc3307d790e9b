"""Run a callback when a module is imported: the base of lazy registration.

``import lowlight_mm`` must stay cheap and torch-free, so that the pure parts
(:mod:`lowlight_mm.bridge`, :mod:`lowlight_mm.thresholds`, ...) can be used
without the OpenMMLab stack, while ``custom_imports=['lowlight_mm']`` must
still register every module into the mmpose and mmaction registries. Both
hold if the registration and the upstream work-arounds run *when those
upstream modules are imported*: :func:`when_imported` runs a callback at once
if the module is already in ``sys.modules``, or right after its import
completes otherwise. Stdlib only.
"""
import importlib
import importlib.abc
import importlib.util
import sys
import threading

__all__ = ['when_imported', 'lazy_exports']

_callbacks = {}  # module name -> [callback, ...] still to run
_lock = threading.RLock()


class _HookedLoader(importlib.abc.Loader):
    """Wraps a module's real loader; runs the callbacks after it executed."""

    def __init__(self, loader, name):
        self._loader = loader
        self._name = name

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        # The module sees its real loader, as if we were never there.
        module.__loader__ = self._loader
        if getattr(module, '__spec__', None) is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        _fire(self._name, module)


class _PostImportFinder(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps the loader of a watched module."""

    _busy = set()

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in _callbacks or fullname in self._busy:
            return None
        self._busy.add(fullname)
        try:  # the other finders' answer (we return None while busy)
            spec = importlib.util.find_spec(fullname)
        finally:
            self._busy.discard(fullname)
        if spec is None or spec.loader is None:
            return None
        spec.loader = _HookedLoader(spec.loader, fullname)
        return spec


_FINDER = _PostImportFinder()


def _fire(name, module):
    with _lock:
        todo = _callbacks.pop(name, [])
    for cb in todo:
        cb(module)


def when_imported(name, callback):
    """Call ``callback(module)`` once ``name`` is imported (now, if it is).

    Args:
        name (str): the full module name, e.g. ``'mmpose.registry'``.
        callback (callable): takes the imported module. An exception it
            raises propagates to the import that triggered it.
    """
    with _lock:
        module = sys.modules.get(name)
        if module is None:
            _callbacks.setdefault(name, []).append(callback)
            if _FINDER not in sys.meta_path:
                sys.meta_path.insert(0, _FINDER)
            return
    callback(module)


def lazy_exports(package, exports):
    """A module ``__getattr__`` that imports a package's names on first access.

    Lets a package list its registered classes without importing their stack
    until one is used (``lowlight_mm.action.KeypointScoreFilter``).

    Args:
        package (str): the package's ``__name__``.
        exports (dict): name -> submodule, relative (``'.heads'``) or bare
            (``'heads'``).

    Returns:
        callable: to assign to the package's ``__getattr__``.
    """
    def __getattr__(name):
        if name in exports:
            sub = exports[name].lstrip('.')
            return getattr(importlib.import_module(f'{package}.{sub}'), name)
        raise AttributeError(f'module {package!r} has no attribute {name!r}')

    return __getattr__
