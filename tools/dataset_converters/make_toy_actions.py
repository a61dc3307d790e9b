"""Write toy-world action clips (drink, jump, pick up, sit down, stand up) as an
MMAction2 skeleton annotation file with ``toy_train`` and ``toy_val`` splits.
"""
import argparse
import os.path as osp
import sys

from lowlight_mm.datasets.toy_actions import ACTIONS, make_annotations
from lowlight_mm.fileio import atomic_dump_pickle
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='data/toy_actions/toy_actions_2d.pkl')
    parser.add_argument('--num-train', type=int, default=40, help='training clips per class')
    parser.add_argument('--num-val', type=int, default=10, help='validation clips per class')
    parser.add_argument('--num-frames', type=int, default=48)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--force', action='store_true', help='overwrite an existing file')
    return parser.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if min(args.num_train, args.num_val) < 1 or args.num_frames < 2:
        raise CLIError('--num-train/--num-val must be >= 1 and --num-frames >= 2')
    if osp.exists(args.out) and not args.force:
        print(f'toy actions already at {args.out} (use --force to write again)')
        return 0
    anns = make_annotations(args.num_train, args.num_val, args.seed, args.num_frames)
    atomic_dump_pickle(anns, args.out)
    print(f'wrote {len(anns["annotations"])} clips ({", ".join(ACTIONS)}) to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
