"""Test (and evaluate) a pose (MMPose) or action (MMAction2) checkpoint.

One script serves both: the config's ``default_scope`` picks the registries.
``--out`` writes the metrics as JSON, with a ``meta`` entry naming the run
(config, checkpoint and its sha256, date, --cfg-options) for
tools/analysis/leaderboard.py and tools/misc/update_metafile.py; ``--dump``
pickles every prediction.
"""
import argparse
import datetime
import os
import os.path as osp

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.checkpoint import file_sha256
from lowlight_mm.compat import init_cpu_distributed
from lowlight_mm.fileio import atomic_dump_json
from lowlight_mm.utils.cli import cli_main
from mmengine.config import Config, DictAction
from mmengine.hooks import Hook
from mmengine.runner import Runner


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('config', help='test config file path')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('--work-dir', help='the directory to save logs and results')
    parser.add_argument('--out', help='write the metrics to this JSON file')
    parser.add_argument('--dump', help='dump predictions to this .pkl file')
    parser.add_argument(
        '--cfg-options', nargs='+', action=DictAction, default={},
        help='override config settings, xxx=yyy (see mmengine DictAction)')
    parser.add_argument('--show-dir', help='save visualised predictions here')
    parser.add_argument('--interval', type=int, default=1,
                        help='visualise every n-th sample')
    parser.add_argument('--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
                        default='none', help='job launcher')
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def merge_args(cfg, args):
    """Apply the command-line arguments to ``cfg``."""
    # --cfg-options first: they may name test_evaluator fields, which --dump
    # then turns into a list.
    if args.cfg_options:
        cfg.merge_from_dict(args.cfg_options)
    cfg.launcher = args.launcher
    cfg.load_from = args.checkpoint
    if args.work_dir is not None:
        cfg.work_dir = args.work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs', osp.splitext(osp.basename(args.config))[0])
    if args.show_dir is not None:
        from train import set_visualization
        set_visualization(cfg, args.show_dir, args.interval)
    if args.dump is not None:
        if not args.dump.endswith(('.pkl', '.pickle')):
            raise SystemExit(f'--dump must name a .pkl file, got {args.dump}')
        dump = dict(type='DumpResults', out_file_path=args.dump)
        evaluator = cfg.test_evaluator
        cfg.test_evaluator = ([*evaluator, dump] if isinstance(evaluator, (list, tuple))
                              else [evaluator, dump])
    return cfg


def run_meta(args):
    """What names a test run in its metrics JSON (the ``meta`` entry)."""
    return dict(config=args.config, checkpoint=args.checkpoint,
                # cached: the load hashed it already where its name has a hash suffix
                sha256=file_sha256(args.checkpoint) if osp.isfile(args.checkpoint) else None,
                date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
                cfg_options=args.cfg_options or {})


class SaveMetricsHook(Hook):
    """Write the test metrics (and ``meta``: what was tested) to a JSON file."""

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


@cli_main
def main(argv=None):
    args = parse_args(argv)
    for path, what in ((args.config, 'config'), (args.checkpoint, 'checkpoint')):
        if not osp.isfile(path):
            raise SystemExit(f'{what} file not found: {path}')
    cfg = merge_args(Config.fromfile(args.config), args)
    init_cpu_distributed(cfg)
    runner = Runner.from_cfg(cfg)
    if args.out:
        runner.register_hook(SaveMetricsHook(args.out, run_meta(args)), 'LOWEST')
    runner.test()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
