"""The AP difference of two pose models on the same images, with a paired bootstrap interval.

    python tools/analysis/pose_ap_bootstrap.py --ann data/toy_coco/annotations/toy_val.json \\
        work_dirs/demo/pose/M_b/scores/night.keypoints.json \\
        work_dirs/demo/pose/M_a/scores/night.keypoints.json \\
        --names M_b M_a --out work_dirs/demo/pose/night_gain.json

The inputs are COCO keypoint result files (the day+night test configs write
one per domain). AP is COCO's (xtcocotools, as CocoMetric); the interval
resamples the images with replacement, the same draw for both models, and
recomputes AP on each draw (lowlight_mm/evaluation/pose_bootstrap.py).
"""
import argparse
import os.path as osp
import sys

from lowlight_mm.fileio import atomic_dump_json
from lowlight_mm.utils.cli import CLIError, cli_main


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('results', nargs=2, metavar='RESULTS_JSON', help='model A, then model B')
    p.add_argument('--ann', required=True, help='COCO ground-truth annotation file')
    p.add_argument('--names', nargs=2, default=['A', 'B'], help='names of the two models')
    p.add_argument('--n-boot', type=int, default=1000, help='bootstrap resamples')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', required=True, help='JSON to write')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    for path in [args.ann, *args.results]:
        if not osp.isfile(path):
            raise CLIError(f'{path}: no such file')
    if args.n_boot < 10:
        raise CLIError(f'--n-boot must be >= 10, got {args.n_boot}')
    from lowlight_mm.evaluation.pose_bootstrap import bootstrap_ap_diff, image_matches
    ma, mb = (image_matches(args.ann, r) for r in args.results)
    out = bootstrap_ap_diff(ma, mb, args.n_boot, args.seed)
    out.update(names=list(args.names), results=list(args.results), ann=args.ann,
               cocoeval_ap=[ma['_stats'], mb['_stats']])
    atomic_dump_json(out, args.out, indent=2)
    a, b = args.names
    print(f'AP {a} {out["ap_a"]:.4f}, {b} {out["ap_b"]:.4f}, {b} - {a} {out["diff"]:+.4f} '
          f'[95% CI {out["ci95"][0]:+.4f}, {out["ci95"][1]:+.4f}] over {out["n_images"]} images')
    return 0


if __name__ == '__main__':
    sys.exit(main())
