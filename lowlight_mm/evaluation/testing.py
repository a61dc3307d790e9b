"""The test run of ``tools/test.py``, importable: config overrides, Runner, metrics.

``tools/test.py`` and ``tools/analysis/threshold_sweep.py`` both go through
:func:`apply_test_args` and :func:`run_test`, so a row of the sweep is the
same run as ``tools/test.py CONFIG CKPT --cfg-options ...`` with the row's
overrides. This is the Runner side of :mod:`lowlight_mm.evaluation`; the
package's ``__init__`` does not import it.
"""
import os.path as osp
from typing import Optional

from mmengine.hooks import Hook

from ..fileio import atomic_dump_json

__all__ = ['apply_test_args', 'run_test', 'SaveMetricsHook', 'json_default']


def json_default(o):
    """numpy scalars and arrays, tensors -> plain JSON values; anything else -> str."""
    if hasattr(o, 'tolist'):
        return o.tolist()
    return str(o)


def apply_test_args(cfg, checkpoint: str, config_path: Optional[str] = None,
                    work_dir: Optional[str] = None, cfg_options: Optional[dict] = None,
                    launcher: str = 'none', dump: Optional[str] = None):
    """Apply ``tools/test.py``'s command-line arguments to ``cfg`` (in place).

    Args:
        cfg (mmengine.Config): the loaded config.
        checkpoint (str): the weights (``load_from``).
        config_path (str, optional): for the default work dir
            ``./work_dirs/<config name>``.
        work_dir (str, optional): where logs and figures go.
        cfg_options (dict, optional): ``--cfg-options`` (dotted keys).
        launcher (str): ``none``, ``pytorch``, ``slurm`` or ``mpi``.
        dump (str, optional): a ``.pkl`` for every prediction (``DumpResults``).

    Returns:
        mmengine.Config: ``cfg``.
    """
    # --cfg-options first: they may name test_evaluator fields, which --dump
    # then turns into a list.
    if cfg_options:
        cfg.merge_from_dict(cfg_options)
    cfg.launcher = launcher
    cfg.load_from = checkpoint
    if work_dir is not None:
        cfg.work_dir = work_dir
    elif cfg.get('work_dir', None) is None:
        name = osp.splitext(osp.basename(config_path or cfg.filename or 'test'))[0]
        cfg.work_dir = osp.join('./work_dirs', name)
    if dump is not None:
        if not dump.endswith(('.pkl', '.pickle')):
            raise ValueError(f'--dump must name a .pkl file, got {dump}')
        evaluator = cfg.test_evaluator
        entry = dict(type='DumpResults', out_file_path=dump)
        cfg.test_evaluator = ([*evaluator, entry] if isinstance(evaluator, (list, tuple))
                              else [evaluator, entry])
    return cfg


class SaveMetricsHook(Hook):
    """Write the test metrics to a JSON file (atomically, on rank 0).

    Args:
        out (str): the JSON file.
    """

    def __init__(self, out):
        self.out = out

    def after_test_epoch(self, runner, metrics=None):
        if metrics is not None and runner.rank == 0:
            atomic_dump_json(metrics, self.out, indent=2, default=json_default)


def run_test(cfg, out: Optional[str] = None) -> dict:
    """Build the Runner from ``cfg`` and run its test loop.

    Args:
        cfg (mmengine.Config): after :func:`apply_test_args`.
        out (str, optional): write the metrics there as JSON.

    Returns:
        dict: the metrics.
    """
    from mmengine.runner import Runner

    from ..compat import init_cpu_distributed
    init_cpu_distributed(cfg)
    runner = Runner.from_cfg(cfg)
    if out:
        runner.register_hook(SaveMetricsHook(out), 'LOWEST')
    return runner.test()
