"""What ``tools/train.py`` and ``tools/test.py`` share, so neither imports the other.

Both tools build an mmengine ``Runner`` from an MMPose or MMAction2 config
and apply the same command-line conventions: the work directory, the
visualization hook (``--show-dir``), mixed precision (``--amp``) and the
launcher arguments. They live here, in the package, rather than in one tool
that the other imports through ``sys.path``.
"""
import datetime
import os
import os.path as osp

from ..checkpoint import file_sha256
from ..utils.cli import CLIError

__all__ = ['require_file', 'set_work_dir', 'set_visualization', 'apply_amp',
           'add_launcher_args', 'set_local_rank', 'build_runner', 'SaveMetricsHook',
           'test_run_meta']


def require_file(path, what):
    """Raise :class:`CLIError` unless ``path`` is a file (``what``: 'config', ...)."""
    if not osp.isfile(path):
        raise CLIError(f'{path}: {what} file not found')


def add_launcher_args(parser):
    """``--launcher`` and the ``--local-rank`` that torch launchers pass."""
    parser.add_argument('--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
                        default='none', help='job launcher')
    # torch.distributed launchers pass --local-rank (torch >= 2.0) or --local_rank.
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)


def set_local_rank(args):
    """Export ``LOCAL_RANK`` from ``--local-rank`` unless a launcher did."""
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)


def build_runner(cfg):
    """``Runner.from_cfg(cfg)`` with the work-arounds every run needs.

    :func:`lowlight_mm.compat.init_cpu_distributed` (``--launcher pytorch``
    without CUDA) and :func:`lowlight_mm.compat.own_run_names` (a second
    Runner in one process logs into its own work dir) first.
    """
    from mmengine.runner import Runner

    from ..compat import init_cpu_distributed, own_run_names
    init_cpu_distributed(cfg)
    return Runner.from_cfg(own_run_names(cfg))


def set_work_dir(cfg, work_dir, config_path):
    """``--work-dir``, else the config's, else ``./work_dirs/<config name>``."""
    if work_dir is not None:
        cfg.work_dir = work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs', osp.splitext(osp.basename(config_path))[0])


def set_visualization(cfg, show_dir, interval):
    """Turn on the config's visualization hook (mmpose's or mmaction's)."""
    if 'visualization' not in cfg.get('default_hooks', {}):
        raise CLIError('--show-dir needs a visualization hook in default_hooks '
                       '(PoseVisualizationHook for mmpose, VisualizationHook for mmaction)')
    vis = cfg.default_hooks.visualization
    vis.enable = True
    vis.out_dir = show_dir
    vis.interval = interval


def apply_amp(cfg):
    """--amp: fp16 with dynamic loss scaling on a GPU (mmpose's behaviour), bf16
    autocast without one (mmengine's AmpOptimWrapper refuses the CPU)."""
    import torch
    wrapper = cfg.optim_wrapper.get('type', 'OptimWrapper')
    wrapper = getattr(wrapper, '__name__', wrapper)
    if wrapper in ('AmpOptimWrapper', 'BF16OptimWrapper'):
        print(f'--amp: the config already trains in mixed precision ({wrapper})')
        return
    if wrapper != 'OptimWrapper':
        raise CLIError(f'--amp does not support the optimizer wrapper {wrapper!r}')
    if torch.cuda.is_available():
        cfg.optim_wrapper.type = 'AmpOptimWrapper'
        cfg.optim_wrapper.setdefault('loss_scale', 'dynamic')
    else:
        cfg.optim_wrapper.type = 'BF16OptimWrapper'
        # mmpose heads end in `final_layer`, and their losses hand its output to numpy.
        if not cfg.optim_wrapper.get('fp32_modules'):
            cfg.optim_wrapper.fp32_modules = ['*final_layer']
        print('--amp: no CUDA device, training with bf16 autocast (BF16OptimWrapper)')


def test_run_meta(config, checkpoint, cfg_options=None):
    """What names a test run in its metrics JSON: the ``meta`` entry.

    Read by tools/analysis/leaderboard.py and tools/misc/update_metafile.py.

    Returns:
        dict: ``config``, ``checkpoint`` (as given), ``sha256`` (of a local
        file; cached, so a hash-suffixed file the load checks is read once),
        ``date`` (UTC, ISO 8601) and ``cfg_options``.
    """
    return dict(config=config, checkpoint=checkpoint,
                sha256=file_sha256(checkpoint) if osp.isfile(checkpoint) else None,
                date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
                cfg_options=dict(cfg_options or {}))


def _make_save_metrics_hook():
    from mmengine.hooks import Hook

    from ..fileio import atomic_dump_json

    class SaveMetricsHook(Hook):
        """Write the test metrics to a JSON file (atomically, rank 0 only).

        ``meta`` (see :func:`test_run_meta`), when given, is written beside them
        under the key ``'meta'``.
        """

        def __init__(self, out, meta=None):
            self.out = out
            self.meta = meta

        def after_test_epoch(self, runner, metrics=None):
            if metrics is not None and runner.rank == 0:
                # Metric names are '<prefix>/<name>'; 'meta' cannot collide with one.
                out = dict(metrics, meta=self.meta) if self.meta else metrics
                # numpy scalars in metrics become plain numbers
                atomic_dump_json(out, self.out, indent=2,
                                 default=lambda o: o.item() if hasattr(o, 'item') else str(o))

    return SaveMetricsHook


def __getattr__(name):
    # mmengine is imported only when the hook is asked for.
    if name == 'SaveMetricsHook':
        cls = _make_save_metrics_hook()
        globals()[name] = cls
        return cls
    raise AttributeError(name)
