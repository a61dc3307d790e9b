"""Render the procedural toy world as a COCO person-keypoint dataset.

Writes ``images/{train,val}/*.jpg``, ``annotations/toy_{train,val}.json`` and
``annotations/toy_{train,val}_dets.json`` (a person detection file for
top-down testing) under ``--out``. The same ``--seed`` gives the same bytes.
"""
import argparse
import os.path as osp
import sys
import time

from tqdm import tqdm

from lowlight_mm.datasets.toy import make_split
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='data/toy_coco', help='dataset root to write')
    parser.add_argument('--num-train', type=int, default=400, help='training images')
    parser.add_argument('--num-val', type=int, default=100, help='validation images')
    parser.add_argument('--seed', type=int, default=0, help='world seed')
    parser.add_argument('--jpeg-quality', type=int, default=95)
    parser.add_argument('--force', action='store_true',
                        help='render even if the annotation files already exist')
    return parser.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if args.num_train < 1 or args.num_val < 1:
        raise CLIError('--num-train and --num-val must be >= 1')
    if not 1 <= args.jpeg_quality <= 100:
        raise CLIError(f'--jpeg-quality must be in [1, 100], got {args.jpeg_quality}')
    done = [osp.join(args.out, 'annotations', f'toy_{s}.json') for s in ('train', 'val')]
    if not args.force and all(osp.isfile(p) for p in done):
        print(f'toy world already at {args.out} (use --force to render again)')
        return 0
    t0 = time.perf_counter()
    total = args.num_train + args.num_val
    with tqdm(total=total, desc='rendering', unit='img') as bar:
        train = make_split(args.out, 'train', args.num_train, args.seed, 0,
                           args.jpeg_quality, bar.update)
        val = make_split(args.out, 'val', args.num_val, args.seed, args.num_train,
                         args.jpeg_quality, bar.update)
    dt = time.perf_counter() - t0
    print(f'wrote {total} images ({len(train["annotations"])} + {len(val["annotations"])} '
          f'people) to {args.out} in {dt:.1f}s ({total / dt:.0f} img/s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
