"""Test (and evaluate) a pose (MMPose) or action (MMAction2) checkpoint.

One script serves both: the config's ``default_scope`` picks the registries.
``--out`` writes the metrics as JSON; ``--dump`` pickles every prediction.
"""
import argparse

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.compat import init_cpu_distributed
from lowlight_mm.engine.runner_utils import (SaveMetricsHook, add_launcher_args,
                                             require_file, set_local_rank,
                                             set_visualization, set_work_dir)
from lowlight_mm.utils.cli import CLIError, cli_main
from mmengine.config import Config, DictAction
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
    add_launcher_args(parser)
    args = parser.parse_args(argv)
    set_local_rank(args)
    return args


def merge_args(cfg, args):
    """Apply the command-line arguments to ``cfg``."""
    # --cfg-options first: they may name test_evaluator fields, which --dump
    # then turns into a list.
    if args.cfg_options:
        cfg.merge_from_dict(args.cfg_options)
    cfg.launcher = args.launcher
    cfg.load_from = args.checkpoint
    set_work_dir(cfg, args.work_dir, args.config)
    if args.show_dir is not None:
        set_visualization(cfg, args.show_dir, args.interval)
    if args.dump is not None:
        if not args.dump.endswith(('.pkl', '.pickle')):
            raise CLIError(f'--dump must name a .pkl file, got {args.dump}')
        dump = dict(type='DumpResults', out_file_path=args.dump)
        evaluator = cfg.test_evaluator
        cfg.test_evaluator = ([*evaluator, dump] if isinstance(evaluator, (list, tuple))
                              else [evaluator, dump])
    return cfg


@cli_main
def main(argv=None):
    args = parse_args(argv)
    require_file(args.config, 'config')
    require_file(args.checkpoint, 'checkpoint')
    cfg = merge_args(Config.fromfile(args.config), args)
    init_cpu_distributed(cfg)
    runner = Runner.from_cfg(cfg)
    if args.out:
        runner.register_hook(SaveMetricsHook(args.out), 'LOWEST')
    runner.test()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
