"""The one place for work-arounds in the upstream OpenMMLab stack.

Imported first by :mod:`lowlight_mm`, which stays free of torch and mm*:
each work-around runs when the upstream module it repairs is imported
(:mod:`lowlight_mm.utils.import_hooks`), or at once if it already is. Each
names the upstream defect it answers, and none of them silently changes
upstream behaviour:

1. ``mmaction2 1.2.0``'s wheel and sdist lack ``mmaction/models/localizers/drn/``
   although ``mmaction/models/localizers/__init__.py`` imports ``.drn.drn.DRN``,
   so ``import mmaction.models`` fails. When (and only when) that file is
   missing, a placeholder module is put in its place; building ``DRN`` from it
   raises :class:`MissingUpstreamModuleError` saying so.
2. ``mmengine 0.10.7`` calls ``torch.load`` without ``weights_only``; torch >= 2.6
   defaults it to True and refuses mmengine's own checkpoints, whose ``meta``
   holds ``HistoryBuffer`` objects and numpy arrays/scalars. Instead of turning
   safety off, exactly those types are added to torch's weights-only allowlist
   (:func:`torch.serialization.add_safe_globals`), so every load stays
   ``weights_only=True`` and a pickle that calls anything else is refused.
   ``HistoryBuffer`` pickles its statistics methods as
   ``getattr(HistoryBuffer, 'mean')``; the plain builtin ``getattr`` would
   open every attribute chain to a pickle, so ``builtins.getattr`` is mapped
   to :func:`_history_buffer_getattr`, which resolves only those methods.
3. ``mmengine 0.10.7``'s ``init_dist('pytorch')`` calls
   ``torch.cuda.set_device(local_rank)`` unconditionally, and its default DDP
   wrapper passes ``device_ids=[local_rank]``, so a torchrun job on a machine
   without CUDA dies ("Found no NVIDIA driver", then "device_ids ... only work
   with GPU modules"). :func:`init_cpu_distributed` (called by
   :func:`lowlight_mm.engine.runner_utils.build_runner`) initialises the gloo process group from torchrun's
   environment first, and sets ``device_ids=None`` for the DDP wrapper unless
   the config chose one. Nothing changes where CUDA exists.
4. ``mmengine 0.10.7``'s ``load_from_http`` calls ``load_url`` without
   ``check_hash`` (and torch checks a hash only when it downloads, never a
   cached file); ``mim download`` has ``# TODO: check checkpoint hash``.
   :func:`lowlight_mm.checkpoint.install_checkpoint_verification` wraps
   mmengine's local and http(s) checkpoint loaders so that every file or URL
   named ``..._<YYYYMMDD>-<8+ hex>.pth`` has its sha256 prefix checked before unpickling.
   It reads mmengine's scheme table through :func:`checkpoint_scheme_loader`
   (so :mod:`lowlight_mm.checkpoint` imports this module, not the reverse), and
   :mod:`lowlight_mm` hooks it on ``mmengine.runner.checkpoint``.
5. mmengine has no public way to add a location to a registry, nor to read a
   scheme's loader: :func:`add_registry_location` and
   :func:`checkpoint_scheme_loader` are the only code that touches
   ``Registry._imported``, ``Registry._locations`` and
   ``CheckpointLoader._schemes``. :data:`MMENGINE_PRIVATES` lists every private
   mmengine attribute used here, and :func:`mmengine_privates_problems` says
   which the installed mmengine no longer has as expected (``tests/test_compat.py``
   fails naming it).
6. ``mmengine 0.10.7`` fetches a run's logger, message hub and visualizer
   with ``ManagerMixin.get_instance(name)``, which hands back the instance
   already made under that name and ignores the new ``save_dir`` and
   ``log_file``. The name is the experiment's, to the second, and ``mmpose
   1.3.2``'s ``default_runtime.py`` fixes the visualizer's to ``'visualizer'``:
   a second Runner in one process wrote its ``vis_data`` (config, scalars)
   into the first run's work dir, and its log as well when it started within
   the same second. :func:`own_run_names` (called by
   :func:`lowlight_mm.engine.runner_utils.build_runner`) names each run uniquely.
7. ``numpy 2.4``'s ``np.linalg.inv`` runs every call inside an ``np.errstate``
   block, which costs several times the LAPACK inversion of a 3x3 matrix, and
   the synthesis inverts one per sample. :func:`numpy_inv_gufunc` hands back
   the private gufunc ``np.linalg.inv`` calls (``numpy.linalg._umath_linalg.inv``),
   or None where the installed numpy lacks it (``tests/test_compat.py`` fails
   then, naming it); :func:`lowlight_mm.lowlight.isp._inv` calls it only where
   ``np.linalg.inv`` would not raise, and ``np.linalg.inv`` itself otherwise.
8. ``opencv-python 4.x``'s thread pool does not survive a fork: once a
   process has run a parallel OpenCV call (a large ``cv2.resize`` or
   ``cv2.GaussianBlur``), a child forked from it hangs for ever in its first
   ``cv2.setNumThreads``, which every converter worker calls. A 2-worker
   ``convert_coco_to_night`` from such a process never returned.
   :func:`opencv_fork_safe` holds this process at one OpenCV thread (which
   stops the pool's threads) while workers are forked and run, and gives
   back the caller's thread count after.
"""
import contextlib
import importlib
import importlib.util
import itertools
import os
import os.path as osp
import pickle
import sys
import types

__all__ = ['MissingUpstreamModuleError', 'install_drn_placeholder',
           'allow_mmengine_checkpoints', 'CHECKPOINT_SAFE_GLOBALS', 'init_cpu_distributed',
           'own_run_names', 'add_registry_location', 'checkpoint_scheme_loader',
           'MMENGINE_PRIVATES', 'mmengine_privates_problems', 'numpy_inv_gufunc',
           'opencv_fork_safe']


class MissingUpstreamModuleError(ImportError):
    """An upstream module that this environment's package release lacks."""


# ---------------------------------------------------------------------------
# 1. mmaction2 1.2.0: mmaction/models/localizers/drn/ is not packaged.
# ---------------------------------------------------------------------------
_DRN_PKG = 'mmaction.models.localizers.drn'


def _mmaction_dir():
    spec = importlib.util.find_spec('mmaction')
    if spec is None or not spec.submodule_search_locations:
        return None
    return list(spec.submodule_search_locations)[0]


def install_drn_placeholder():
    """Make ``import mmaction.models`` work on mmaction2 releases without DRN.

    Returns:
        bool: True if the placeholder was installed, False if mmaction2 is
        absent, already imported, or ships the real module.
    """
    root = _mmaction_dir()
    if root is None or _DRN_PKG + '.drn' in sys.modules:
        return False
    if osp.exists(osp.join(root, 'models', 'localizers', 'drn', 'drn.py')):
        return False

    class DRN:
        """Placeholder for mmaction2's DRN localizer, missing from this release."""

        def __init__(self, *args, **kwargs):
            raise MissingUpstreamModuleError(
                'DRN is not available: the installed mmaction2 release does not '
                'ship mmaction/models/localizers/drn/ (a packaging defect of '
                'mmaction2 1.2.0). Install mmaction2 from its git source to use DRN.')

    pkg = types.ModuleType(_DRN_PKG)
    pkg.__path__ = []  # a package, so that `.drn.drn` resolves
    pkg.__lowlight_mm_placeholder__ = True
    mod = types.ModuleType(_DRN_PKG + '.drn')
    mod.DRN = DRN
    mod.__lowlight_mm_placeholder__ = True
    pkg.drn = mod
    pkg.DRN = DRN
    sys.modules[_DRN_PKG] = pkg
    sys.modules[_DRN_PKG + '.drn'] = mod

    # Registered like the real one, so a config naming type='DRN' gets the
    # clear error above instead of "DRN is not in the registry".
    from mmaction.registry import MODELS
    # module_dict, not MODELS.get: get() would import all of mmaction.models
    # (and mmdet through it), two seconds at every `import lowlight_mm`.
    if 'DRN' not in MODELS.module_dict:
        MODELS.register_module(name='DRN', module=DRN)
    return True


# ---------------------------------------------------------------------------
# 2. mmengine 0.10.7 + torch >= 2.6: weights-only loading of mmengine checkpoints.
# ---------------------------------------------------------------------------
_HISTORY_BUFFER_STATISTICS = frozenset(('min', 'max', 'current', 'mean'))


def _history_buffer_getattr(obj, name):
    """``getattr`` restricted to what mmengine's HistoryBuffer pickles need.

    Args:
        obj: the object the pickle asks an attribute of.
        name (str): the attribute name.

    Returns:
        The statistics method ``HistoryBuffer.<name>``.

    Raises:
        pickle.UnpicklingError: for any other object or attribute.
    """
    from mmengine.logging.history_buffer import HistoryBuffer

    # HistoryBuffer fills _statistics_methods only when the first instance is
    # made, so the four built-in statistics are named here as well.
    allowed = _HISTORY_BUFFER_STATISTICS | set(HistoryBuffer._statistics_methods)
    if obj is HistoryBuffer and isinstance(name, str) and name in allowed:
        return getattr(HistoryBuffer, name)
    raise pickle.UnpicklingError(
        f'weights-only load refused getattr({obj!r}, {name!r}): only '
        'HistoryBuffer statistics methods may be resolved from a checkpoint')


def _checkpoint_safe_globals():
    """The non-tensor types that mmengine Runner checkpoints contain.

    Found by saving checkpoints with mmengine's Runner (``meta.message_hub``
    holds ``HistoryBuffer`` objects with numpy arrays, ``meta`` holds numpy
    scalars and dtypes); see ``tests/test_compat.py``.
    """
    import numpy as np
    from mmengine.logging.history_buffer import HistoryBuffer

    np_core = np._core if hasattr(np, '_core') else np.core
    allowed = [
        HistoryBuffer,
        (_history_buffer_getattr, 'builtins.getattr'),
        np.ndarray,
        np.dtype,
        np_core.multiarray._reconstruct,
        np_core.multiarray.scalar,
    ]
    # numpy >= 1.25 pickles dtypes as instances of these classes.
    allowed += [getattr(np.dtypes, n) for n in dir(getattr(np, 'dtypes', object))
                if n.endswith('DType')]
    return allowed


CHECKPOINT_SAFE_GLOBALS = []


def allow_mmengine_checkpoints():
    """Allowlist exactly the types of mmengine checkpoints for weights-only loads.

    Returns:
        list: the globals added to torch's allowlist (empty on torch < 2.4,
        whose ``torch.load`` does not default to ``weights_only=True``).
    """
    import torch.serialization as ts
    if not hasattr(ts, 'add_safe_globals'):
        return []
    if not CHECKPOINT_SAFE_GLOBALS:
        CHECKPOINT_SAFE_GLOBALS.extend(_checkpoint_safe_globals())
        ts.add_safe_globals(CHECKPOINT_SAFE_GLOBALS)
    return list(CHECKPOINT_SAFE_GLOBALS)


# ---------------------------------------------------------------------------
# 3. mmengine 0.10.7: the pytorch launcher needs CUDA.
# ---------------------------------------------------------------------------
def init_cpu_distributed(cfg):
    """Make ``--launcher pytorch`` work on a CPU-only machine.

    Args:
        cfg (mmengine.Config): the run's config, after the tools set
            ``cfg.launcher``; ``model_wrapper_cfg`` is filled in when unset.

    Returns:
        bool: True if the gloo process group was initialised here.
    """
    import torch
    import torch.distributed as dist
    if cfg.get('launcher', 'none') != 'pytorch' or torch.cuda.is_available():
        return False
    if cfg.get('model_wrapper_cfg') is None:
        cfg.model_wrapper_cfg = dict(type='MMDistributedDataParallel', device_ids=None,
                                     broadcast_buffers=False)
    if dist.is_initialized():
        return False
    dist.init_process_group(backend='gloo')
    return True


# ---------------------------------------------------------------------------
# 5. mmengine's private attributes: touched here and nowhere else.
# ---------------------------------------------------------------------------
#: ``(module, object, attribute, type)`` of each private mmengine attribute the
#: package uses; ``object`` is a class, or an instance (a registry) for
#: attributes set in ``__init__``.
MMENGINE_PRIVATES = (
    ('mmengine.registry', 'MODELS', '_imported', bool),
    ('mmengine.registry', 'MODELS', '_locations', list),
    ('mmengine.runner.checkpoint', 'CheckpointLoader', '_schemes', dict),
    ('mmengine.logging.history_buffer', 'HistoryBuffer', '_statistics_methods', dict),
)


def mmengine_privates_problems():
    """What of :data:`MMENGINE_PRIVATES` the installed mmengine lacks or has changed.

    Returns:
        list[str]: one line per attribute that is missing or of another type,
        naming it (``mmengine.registry.MODELS._imported: ...``); empty when
        all are as this module expects.
    """
    problems = []
    for module, owner, attr, kind in MMENGINE_PRIVATES:
        name = f'{module}.{owner}.{attr}'
        obj = getattr(importlib.import_module(module), owner)
        if not hasattr(obj, attr):
            problems.append(f'{name}: missing in this mmengine; lowlight_mm.compat relies on it')
        elif not isinstance(getattr(obj, attr), kind):
            problems.append(f'{name}: a {type(getattr(obj, attr)).__name__}, not a '
                            f'{kind.__name__}; lowlight_mm.compat relies on it')
    return problems


@contextlib.contextmanager
def opencv_fork_safe():
    """One OpenCV thread in this process for the block (item 8), so that
    processes forked in it do not hang; the thread count as it was after."""
    import cv2
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)


def numpy_inv_gufunc():
    """numpy's private ``_umath_linalg.inv`` gufunc (item 7), or None.

    Returns:
        numpy.ufunc | None: called as ``f(a, signature='d->d')``, the values
        of ``np.linalg.inv(a)`` for a float64 matrix; no error handling.
    """
    try:
        from numpy.linalg import _umath_linalg
    except ImportError:
        return None
    return getattr(_umath_linalg, 'inv', None)


def add_registry_location(registry, location):
    """Have an mmengine registry import ``location`` on its first lookup.

    mmengine imports a registry's ``locations`` once, on its first ``get``,
    ``in`` or ``build``; it has no public call to add one later.

    Args:
        registry (mmengine.registry.Registry): the registry.
        location (str): a module that registers into it.
    """
    if registry._imported:  # its locations were imported already: so must ours be
        importlib.import_module(location)
    elif location not in registry._locations:
        # A new list: mmengine's default `locations=[]` is shared between registries.
        registry._locations = [*registry._locations, location]


def checkpoint_scheme_loader(prefix):
    """The loader mmengine's ``CheckpointLoader`` has for ``prefix`` (``''``: local), or None.

    ``CheckpointLoader.register_scheme`` is public; reading a scheme's loader is not.
    """
    from mmengine.runner.checkpoint import CheckpointLoader
    return CheckpointLoader._schemes.get(prefix)


# ---------------------------------------------------------------------------
# 6. mmengine 0.10.7 fetches a run's logger, message hub and visualizer with
#    ManagerMixin.get_instance(name), which returns the instance already made
#    under that name and drops the new arguments (save_dir, log_file). The name
#    is the experiment's, '<config>_<YYYYmmdd_HHMMSS>', and mmpose 1.3.2's
#    default_runtime.py fixes the visualizer's to 'visualizer'. A second Runner
#    in one process (a notebook, a test, a sweep) wrote its config.py and
#    scalars into the first run's work_dir always, and its log too when it
#    started within the same second.
# ---------------------------------------------------------------------------
_RUNNERS = itertools.count()


def own_run_names(cfg):
    """Name the run's logger, message hub and visualizer as no earlier Runner in this process.

    Args:
        cfg (mmengine.Config): the run's config, just before ``Runner.from_cfg``.

    Returns:
        mmengine.Config: ``cfg`` with ``experiment_name`` (unless the config
        sets one) and ``visualizer.name`` made unique: ``<name>-<pid>-<n>``,
        to which mmengine appends the timestamp.
    """
    tag = f'{os.getpid()}-{next(_RUNNERS)}'
    if not cfg.get('experiment_name'):
        stem = osp.splitext(osp.basename(cfg.filename))[0] if cfg.filename else 'run'
        cfg.experiment_name = f'{stem}-{tag}'
    vis = cfg.get('visualizer')
    if isinstance(vis, dict):
        vis['name'] = f"{vis.get('name', 'visualizer')}-{tag}"
    return cfg


def _install_hooks():
    """Apply each work-around when the upstream module it repairs is imported.

    Not at ``import lowlight_mm``: that must stay free of torch and mm*, so
    that the pure subpackages work without the stack. ``mmaction.registry``
    is imported before ``mmaction.models`` imports its localizers, and every
    mmengine checkpoint load goes through ``mmengine``.
    """
    from .utils.import_hooks import when_imported
    when_imported('mmaction.registry', lambda _: install_drn_placeholder())
    when_imported('mmengine', lambda _: allow_mmengine_checkpoints())
    # 4. (the checkpoint hash check) is hooked by lowlight_mm/__init__.py:
    # lowlight_mm.checkpoint imports this module.


_install_hooks()
