"""Test (and evaluate) a pose (MMPose) or action (MMAction2) checkpoint.

One script serves both: the config's ``default_scope`` picks the registries.
``--out`` writes the metrics as JSON, with a ``meta`` entry naming the run
(config, checkpoint and its sha256, date, --cfg-options) for
tools/analysis/leaderboard.py and tools/misc/update_metafile.py; ``--dump``
pickles every prediction. The checkpoint loads strictly: a file that is no
checkpoint, or one whose keys or shapes do not fit the config's model, is
refused in one line (exit 2) before any metric is written.
The run itself is :func:`lowlight_mm.evaluation.run_test.run_test`, shared with
``tools/analysis/threshold_sweep.py``.
"""
import argparse

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.engine.runner_utils import (add_launcher_args, require_file, set_local_rank,
                                             set_visualization, test_run_meta)
from lowlight_mm.evaluation.run_test import apply_test_args, run_test
from lowlight_mm.fileio import check_output_location
from lowlight_mm.utils.cli import cli_main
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
    add_launcher_args(parser)
    args = parser.parse_args(argv)
    set_local_rank(args)
    return args


def merge_args(cfg, args):
    """Apply the command-line arguments to ``cfg``."""
    apply_test_args(cfg, args.checkpoint, config_path=args.config, work_dir=args.work_dir,
                    cfg_options=args.cfg_options, launcher=args.launcher, dump=args.dump)
    if args.show_dir is not None:
        set_visualization(cfg, args.show_dir, args.interval)
    return cfg


@cli_main
def main(argv=None):
    args = parse_args(argv)
    require_file(args.config, 'config')
    require_file(args.checkpoint, 'checkpoint')
    # every output location before the model is built or a sample is scored
    for option, path, folder in (('--out', args.out, False), ('--dump', args.dump, False),
                                 ('--show-dir', args.show_dir, True),
                                 ('--work-dir', args.work_dir, True)):
        if path:
            check_output_location(path, option, folder=folder)
    cfg = merge_args(Config.fromfile(args.config), args)
    run_test(cfg, out=args.out,
             meta=test_run_meta(args.config, args.checkpoint, args.cfg_options))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
