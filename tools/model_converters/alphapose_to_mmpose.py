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

import lowlight_mm  # noqa: F401  (compat: weights-only allowlist, registry)
from lowlight_mm.fileio import check_output_location
from lowlight_mm.models.utils.alphapose_keys import (KEYPOINT_DATASETS,
                                                     convert_fastpose_checkpoint)
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('src', help='AlphaPose FastPose checkpoint (.pth)')
    parser.add_argument('dst', help='output mmpose checkpoint (.pth)')
    parser.add_argument(
        '--num-keypoints', type=int, choices=sorted(KEYPOINT_DATASETS),
        help='reject the checkpoint unless it predicts this many keypoints')
    return parser.parse_args(argv)


@cli_main
def main(argv=None) -> int:
    """Entry point; 0 ok, 2 (one stderr line) for a bad checkpoint or path."""
    args = parse_args(argv)
    if not osp.isfile(args.src):
        raise CLIError(f'{args.src}: no such file')
    check_output_location(args.dst, 'dst', error=CLIError)  # before the checkpoint is read
    try:
        arch = convert_fastpose_checkpoint(args.src, args.dst, args.num_keypoints)
    except OSError as e:
        raise CLIError(f'{args.dst}: cannot write: {e}') from None
    print(f'converted FastPose-R{arch["depth"]} '
          f'(K={arch["num_keypoints"]}, conv_dim={arch["conv_dim"]}) '
          f'to {args.dst}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
