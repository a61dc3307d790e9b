"""The test run of ``tools/test.py``, importable: config overrides, Runner, metrics.

``tools/test.py`` and ``tools/analysis/threshold_sweep.py`` both go through
:func:`apply_test_args` and :func:`run_test`, so a row of the sweep is the
same run as ``tools/test.py CONFIG CKPT --cfg-options ...`` with the row's
overrides. This is the Runner side of :mod:`lowlight_mm.evaluation`; the
package's ``__init__`` does not import it.
"""
from typing import Optional

from ..checkpoint import check_checkpoint_fits, read_checkpoint
from ..engine.runner_utils import set_work_dir
from ..utils.cli import CLIError

__all__ = ['apply_test_args', 'run_test']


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
    set_work_dir(cfg, work_dir, config_path or cfg.filename or 'test')
    if dump is not None:
        if not dump.endswith(('.pkl', '.pickle')):
            raise CLIError(f'--dump must name a .pkl file, got {dump}')
        evaluator = cfg.test_evaluator
        entry = dict(type='DumpResults', out_file_path=dump)
        cfg.test_evaluator = ([*evaluator, entry] if isinstance(evaluator, (list, tuple))
                              else [evaluator, entry])
    return cfg


def run_test(cfg, out: Optional[str] = None, meta: Optional[dict] = None) -> dict:
    """Build the Runner from ``cfg`` and run its test loop, loading ``load_from`` strictly.

    Args:
        cfg (mmengine.Config): after :func:`apply_test_args`.
        out (str, optional): write the metrics there as JSON.
        meta (dict, optional): written beside the metrics under ``'meta'``
            (:func:`lowlight_mm.engine.runner_utils.test_run_meta`).

    Returns:
        dict: the metrics.

    Raises:
        InputError: ``load_from`` is not a loadable checkpoint.
        lowlight_mm.checkpoint.CheckpointMismatchError: it does not fit the model.
    """
    from ..engine.runner_utils import SaveMetricsHook, build_runner
    # Strict loading: the file is read (a truncated or text file fails in
    # one line) before the Runner prints the config, and must fit the model exactly
    # before any metric carries its sha256 towards the zoo or the leaderboard.
    ckpt = read_checkpoint(cfg.load_from) if cfg.get('load_from') else None
    runner = build_runner(cfg)
    if ckpt is not None:
        n = check_checkpoint_fits(runner.model, ckpt,
                                  f'the model of {cfg.filename or "the config"}',
                                  name=cfg.load_from)
        print(f'test: {cfg.load_from}: strict loading, all {n} tensors fit the model',
              flush=True)
    if out:
        runner.register_hook(SaveMetricsHook(out, meta), 'LOWEST')
    return runner.test()
