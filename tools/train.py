"""Train a pose (MMPose) or action (MMAction2) model from a config.

One script serves both: the config's ``default_scope`` ('mmpose' or
'mmaction') picks the registries. The command line is mmpose's.
"""
import argparse
import os
import os.path as osp

import lowlight_mm  # noqa: F401  (compat work-arounds and registration first)
from lowlight_mm.compat import init_cpu_distributed
from lowlight_mm.utils.cli import cli_main
from mmengine.config import Config, DictAction
from mmengine.runner import Runner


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
    parser.add_argument('--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
                        default='none', help='job launcher')
    # torch.distributed launchers pass --local-rank (torch >= 2.0) or --local_rank.
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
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
    if args.work_dir is not None:
        cfg.work_dir = args.work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs', osp.splitext(osp.basename(args.config))[0])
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


def set_visualization(cfg, show_dir, interval):
    """Turn on the config's visualization hook (mmpose's or mmaction's)."""
    if 'visualization' not in cfg.get('default_hooks', {}):
        raise SystemExit('--show-dir needs a visualization hook in default_hooks '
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
        raise SystemExit(f'--amp does not support the optimizer wrapper {wrapper!r}')
    if torch.cuda.is_available():
        cfg.optim_wrapper.type = 'AmpOptimWrapper'
        cfg.optim_wrapper.setdefault('loss_scale', 'dynamic')
    else:
        cfg.optim_wrapper.type = 'BF16OptimWrapper'
        # mmpose heads end in `final_layer`, and their losses hand its output to numpy.
        if not cfg.optim_wrapper.get('fp32_modules'):
            cfg.optim_wrapper.fp32_modules = ['*final_layer']
        print('--amp: no CUDA device, training with bf16 autocast (BF16OptimWrapper)')


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if not osp.isfile(args.config):
        raise SystemExit(f'config file not found: {args.config}')
    cfg = merge_args(Config.fromfile(args.config), args)
    if 'preprocess_cfg' in cfg:
        cfg.model.setdefault('data_preprocessor', cfg.get('preprocess_cfg', {}))
    init_cpu_distributed(cfg)
    runner = Runner.from_cfg(cfg)
    runner.train()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
