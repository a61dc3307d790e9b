"""Train a pose (MMPose) or action (MMAction2) model from a config.

One script serves both: the config's ``default_scope`` ('mmpose' or
'mmaction') picks the registries. The command line is mmpose's.
``load_from`` loads partially (fine-tuning) unless ``--strict-load``; the run
prints which mode is in force.
"""
import argparse

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.checkpoint import check_checkpoint_fits, load_mode_line
from lowlight_mm.engine.runner_utils import (add_launcher_args, apply_amp,  # noqa: F401
                                             build_runner, require_file, set_local_rank,
                                             set_visualization, set_work_dir)
from lowlight_mm.fileio import check_output_location
from lowlight_mm.utils.cli import cli_main
from mmengine.config import Config, DictAction


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('config', help='train config file path')
    parser.add_argument('--work-dir', help='the dir to save logs and models')
    parser.add_argument(
        '--resume', nargs='?', type=str, const='auto',
        help='resume from this checkpoint, or, with no value, from the latest '
        'checkpoint in the work directory')
    parser.add_argument('--amp', action='store_true',
                        help='enable automatic-mixed-precision training')
    parser.add_argument('--no-validate', action='store_true',
                        help='do not evaluate checkpoints during training')
    parser.add_argument('--auto-scale-lr', action='store_true',
                        help='scale the lr by actual / base batch size')
    parser.add_argument('--show-dir', help='save visualised validation samples here')
    parser.add_argument('--interval', type=int, default=1,
                        help='visualise every n-th sample')
    parser.add_argument(
        '--cfg-options', nargs='+', action=DictAction,
        help='override config settings, xxx=yyy (see mmengine DictAction)')
    parser.add_argument(
        '--strict-load', action='store_true',
        help='load_from (or --resume CKPT) must fit the model exactly: a missing or '
        'unexpected key or a shape mismatch is an error. Default: mmengine\'s partial '
        'loading, for fine-tuning into a changed model (the keys that do not fit are '
        'listed and skipped); init_cfg=Pretrained always loads partially')
    add_launcher_args(parser)
    args = parser.parse_args(argv)
    set_local_rank(args)
    return args


def merge_args(cfg, args):
    """Apply the command-line arguments to ``cfg``."""
    # --cfg-options first, so that options naming val_* still merge when
    # --no-validate then drops validation.
    if args.cfg_options is not None:
        cfg.merge_from_dict(args.cfg_options)
    if args.no_validate:
        cfg.val_cfg = None
        cfg.val_dataloader = None
        cfg.val_evaluator = None
    cfg.launcher = args.launcher
    set_work_dir(cfg, args.work_dir, args.config)
    if args.amp:
        apply_amp(cfg)
    if args.resume == 'auto':
        cfg.resume = True
        cfg.load_from = None
    elif args.resume is not None:
        cfg.resume = True
        cfg.load_from = args.resume
    if args.auto_scale_lr:
        cfg.auto_scale_lr.enable = True
    if args.show_dir is not None:
        set_visualization(cfg, args.show_dir, args.interval)
    return cfg


@cli_main
def main(argv=None):
    args = parse_args(argv)
    require_file(args.config, 'config')
    cfg = merge_args(Config.fromfile(args.config), args)
    # logs and checkpoints go there: checked before the model and the data are built
    check_output_location(cfg.work_dir, '--work-dir' if args.work_dir else 'work_dir',
                          folder=True)
    if 'preprocess_cfg' in cfg:
        cfg.model.setdefault('data_preprocessor', cfg.get('preprocess_cfg', {}))
    runner = build_runner(cfg)
    if cfg.get('load_from'):
        print(f'train: {load_mode_line(cfg.load_from, args.strict_load)}', flush=True)
        if args.strict_load:
            check_checkpoint_fits(runner.model, cfg.load_from,
                                  f'the model of {args.config}')
    runner.train()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
