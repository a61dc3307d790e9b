"""Render the toy action videos: a well-lit set and a dark set, with boxes and labels.

The well-lit clips stand in for NTU-60 (the toy ST-GCN trains on poses from
them); the dark clips, captured by a dim-light sensor model (shot and read
noise, a 6-bit ADC, motion blur) that is not the ISP twin used for training,
stand in for ARID. Under ``--out``, one folder per set (``lit_train``,
``lit_val``, ``dark_val``, ``dark_test``) with ``videos/*.avi``,
``boxes.json`` (for ``extract_poses.py --boxes``), ``labels.json`` and
``gt.pkl`` (lowlight_mm/datasets/toy_video_sets.py). The same ``--seed``
gives the same clips; a rerun keeps the videos already written.

Example::

    python tools/dataset_converters/make_toy_videos.py --out data/toy_videos \\
        --lit-train 150 --lit-val 50 --dark-val 60 --dark-test 100
"""
import argparse
import sys
import time

from tqdm import tqdm

from lowlight_mm.datasets.toy_video_sets import make_set
from lowlight_mm.utils.cli import CLIError, cli_main

# Disjoint world indices per set.
SETS = (('lit_train', 0, False), ('lit_val', 100_000, False),
        ('dark_val', 200_000, True), ('dark_test', 300_000, True))


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='data/toy_videos', help='root of the sets')
    parser.add_argument('--lit-train', type=int, default=150, help='well-lit training clips')
    parser.add_argument('--lit-val', type=int, default=50, help='well-lit validation clips')
    parser.add_argument('--dark-val', type=int, default=60, help='dark validation clips')
    parser.add_argument('--dark-test', type=int, default=100, help='dark test clips')
    parser.add_argument('--frames', type=int, default=32, help='frames per clip')
    parser.add_argument('--miss-rate', type=float, default=0.1,
                        help='fraction of person-frames without a simulated box')
    parser.add_argument('--box-jitter', type=float, default=0.05,
                        help='std of the simulated box noise, relative to its size')
    parser.add_argument('--seed', type=int, default=0, help='world seed')
    parser.add_argument('--sets', nargs='+', default=[s[0] for s in SETS],
                        choices=[s[0] for s in SETS], help='which sets to render')
    return parser.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    counts = dict(lit_train=args.lit_train, lit_val=args.lit_val,
                  dark_val=args.dark_val, dark_test=args.dark_test)
    if any(counts[s] < 1 for s in args.sets) or args.frames < 2:
        raise CLIError('every set needs >= 1 clip and --frames >= 2')
    if not 0 <= args.miss_rate < 1 or args.box_jitter < 0:
        raise CLIError('--miss-rate must be in [0, 1) and --box-jitter >= 0')
    t0 = time.perf_counter()
    total = sum(counts[s] for s in args.sets)
    with tqdm(total=total, desc='rendering clips', unit='clip') as bar:
        for name, first, dark in SETS:
            if name not in args.sets:
                continue
            out = make_set(args.out, name, counts[name], args.seed, first, dark,
                           num_frames=args.frames, box_jitter=args.box_jitter,
                           miss_rate=args.miss_rate, progress=bar.update)
            tqdm.write(f'{name}: {len(out["videos"])} clips, mean luminance '
                       f'{out["mean_luminance"]:.3f} of full scale')
    print(f'wrote {total} clips to {args.out} in {time.perf_counter() - t0:.1f}s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
