"""Test (and evaluate) a pose (MMPose) or action (MMAction2) checkpoint.

One script serves both: the config's ``default_scope`` picks the registries.
``--out`` writes the metrics as JSON; ``--dump`` pickles every prediction.
The run itself is :func:`lowlight_mm.evaluation.testing.run_test`, shared with
``tools/analysis/threshold_sweep.py``.
"""
import argparse
import os
import os.path as osp

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.evaluation.testing import apply_test_args, run_test
from mmengine.config import Config, DictAction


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
    if args.dump is not None and not args.dump.endswith(('.pkl', '.pickle')):
        raise SystemExit(f'--dump must name a .pkl file, got {args.dump}')
    apply_test_args(cfg, args.checkpoint, config_path=args.config, work_dir=args.work_dir,
                    cfg_options=args.cfg_options, launcher=args.launcher, dump=args.dump)
    if args.show_dir is not None:
        from train import set_visualization
        set_visualization(cfg, args.show_dir, args.interval)
    return cfg


def main(argv=None):
    args = parse_args(argv)
    for path, what in ((args.config, 'config'), (args.checkpoint, 'checkpoint')):
        if not osp.isfile(path):
            raise SystemExit(f'{what} file not found: {path}')
    cfg = merge_args(Config.fromfile(args.config), args)
    run_test(cfg, out=args.out)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
