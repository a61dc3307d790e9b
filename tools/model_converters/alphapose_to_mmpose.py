"""Convert an AlphaPose FastPose checkpoint into an mmpose checkpoint.

    python tools/model_converters/alphapose_to_mmpose.py IN.pth OUT.pth

The output is mmengine-style (``state_dict`` + ``meta.dataset_meta``) and
loads with ``tools/test.py`` and ``mmpose.apis.init_model`` into the
FastPose model of this package (FastPoseResNet + DUCNeck + SIKRHead). Every
key and shape is checked; anything that does not map is listed and nothing
is written.
"""
import argparse
import os.path as osp
import sys

import torch

import lowlight_mm  # noqa: F401  (compat: weights-only allowlist, registry)
from lowlight_mm.checkpoint import verify_checkpoint_file
from lowlight_mm.fileio import atomic_path, check_output_location
from lowlight_mm.models.utils.alphapose_keys import (KEYPOINT_DATASETS,
                                          AlphaPoseConversionError,
                                          convert_fastpose_state_dict)
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('src', help='AlphaPose FastPose checkpoint (.pth)')
    parser.add_argument('dst', help='output mmpose checkpoint (.pth)')
    parser.add_argument(
        '--num-keypoints', type=int, choices=sorted(KEYPOINT_DATASETS),
        help='reject the checkpoint unless it predicts this many keypoints')
    return parser.parse_args(argv)


def _dataset_meta(num_keypoints: int) -> dict:
    from mmpose.datasets.datasets.utils import parse_pose_metainfo
    name = KEYPOINT_DATASETS[num_keypoints]
    return parse_pose_metainfo(
        dict(from_file=f'configs/_base_/datasets/{name}.py'))


def _load_state_dict(path: str) -> dict:
    # AlphaPose saves a bare state dict of tensors: weights-only is enough.
    verify_checkpoint_file(path)  # a '-<sha8>.pth' name is checked before unpickling
    try:
        ckpt = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as e:  # a bad file fails with many exception types
        first = (str(e).strip().splitlines() or [''])[0]
        raise AlphaPoseConversionError(
            f'cannot read as a torch checkpoint: {type(e).__name__}: '
            f'{first}') from None
    if isinstance(ckpt, dict) and isinstance(ckpt.get('state_dict'), dict):
        ckpt = ckpt['state_dict']
    if not isinstance(ckpt, dict):
        raise AlphaPoseConversionError(
            f'expected a dict of tensors, got a {type(ckpt).__name__}')
    return ckpt


def convert(src: str, dst: str, num_keypoints: int = None) -> dict:
    """Convert ``src`` to ``dst``; returns the detected architecture.

    Raises:
        AlphaPoseConversionError: naming ``src`` and every problem found.
    """
    try:
        state_dict = _load_state_dict(src)
        converted, arch = convert_fastpose_state_dict(state_dict,
                                                      num_keypoints)
    except AlphaPoseConversionError as e:
        raise AlphaPoseConversionError(f'{src}: {e}') from None
    ckpt = dict(
        state_dict=converted,
        meta=dict(
            dataset_meta=_dataset_meta(arch['num_keypoints']),
            converted_from=dict(
                source='AlphaPose FastPose', file=osp.basename(src),
                **{k: (list(v) if isinstance(v, tuple) else v)
                   for k, v in arch.items()})))
    with atomic_path(dst) as tmp:
        torch.save(ckpt, tmp)
    return arch


@cli_main
def main(argv=None) -> int:
    """Entry point; 0 ok, 2 (one stderr line) for a bad checkpoint or path."""
    args = parse_args(argv)
    if not osp.isfile(args.src):
        raise CLIError(f'{args.src}: no such file')
    check_output_location(args.dst, 'dst', error=CLIError)  # before the checkpoint is read
    try:
        arch = convert(args.src, args.dst, args.num_keypoints)
    except OSError as e:
        raise CLIError(f'{args.dst}: cannot write: {e}') from None
    print(f'converted FastPose-R{arch["depth"]} '
          f'(K={arch["num_keypoints"]}, conv_dim={arch["conv_dim"]}) '
          f'to {args.dst}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
