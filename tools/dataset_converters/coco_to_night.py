"""Make a low-light twin of a COCO-format dataset, image by image.

A thin CLI over :func:`lowlight_mm.lowlight.convert.convert_coco_to_night`
(read its module doc for the outputs: same file names, sizes and
annotations; ``manifest.jsonl``, ``failures.jsonl`` and the journal that
``--resume`` and ``--merge`` read). With the ``isp`` backend an image's
result depends only on ``(--seed, image id)``, so outputs are byte-identical
across ``--workers``, ``--shard`` and a ``kill -9`` followed by ``--resume``.

Examples::

    python tools/dataset_converters/coco_to_night.py \\
        --ann data/coco/annotations/person_keypoints_train2017.json \\
        --img-dir data/coco/train2017 --out-img-dir data/coco/train2017_night \\
        --out-ann data/coco/annotations/person_keypoints_train2017_night.json \\
        --workers 8 --seed 0

    # twins that match one's own night footage (tools/analysis/image_stats.py):
    ... --calibrate-to work_dirs/robot_stats.json

    # two machines, then merge:
    ... --shard 0/2   and   ... --shard 1/2   then   ... --merge

Exit status (:mod:`lowlight_mm.utils.cli`): 0 on success, 2 on bad
arguments or input files, 3 when some images failed (the rest were converted
and listed).
"""
import argparse
import sys

from lowlight_mm.lowlight.convert import convert_coco_to_night, parse_ranges
from lowlight_mm import jobs
from lowlight_mm.utils.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_PARTIAL, cli_main

EXIT_USAGE, EXIT_FAILED = EXIT_BAD_INPUT, EXIT_PARTIAL  # the names tests use


def parse_shard(text):
    """'I/N' (0-based I) -> (I, N); a bad one is argparse's usage error (exit 2)."""
    return jobs.parse_shard(text, argparse.ArgumentTypeError)


def build_parser():
    p = argparse.ArgumentParser(
        description='Synthesise a low-light twin of a COCO-format dataset '
        '(same file names, sizes and annotations).')
    p.add_argument('--ann', required=True, help='input COCO annotation file')
    p.add_argument('--img-dir', required=True, help='input image directory')
    p.add_argument('--out-img-dir', required=True,
                   help='output image directory (also gets manifest.jsonl, '
                   'failures.jsonl)')
    p.add_argument('--out-ann', required=True, help='output annotation file')
    p.add_argument('--backend', choices=('isp', 'cyclegan_turbo'),
                   default='isp', help='physics ISP (CPU) or CycleGAN-Turbo '
                   '(GPU, local weights)')
    p.add_argument('--workers', type=int, default=1,
                   help='worker processes for the isp backend')
    p.add_argument('--seed', type=int, default=0, help='global seed')
    p.add_argument('--preset', default=None,
                   help='isp darkness preset: default, mild, dark, extreme, '
                   'arid (ARID v1.0 statistics), arid15 (ARID v1.5); default: '
                   'default, or arid with --calibrate-to')
    p.add_argument('--calibrate-to', default=None, metavar='STATS.json|FOLDER',
                   help='isp: first fit the ranges so that the twins match '
                   'these statistics (a JSON from tools/analysis/image_stats.py, '
                   'a folder of night frames, a video, a .txt list of videos, or '
                   'arid / arid15); the fit goes into the annotation info and '
                   'calibration.json')
    p.add_argument('--calibrate-frames', type=int, default=20,
                   help='source images the calibration fits on')
    p.add_argument('--calibrate-seeds', type=int, default=1,
                   help='fit the pooled twins of seeds SEED..SEED+N-1 (for ranges '
                   'meant for any seed, such as a preset); 1: the twins this run writes')
    p.add_argument('--ranges', default=None,
                   help='JSON dict overriding isp ranges, e.g. '
                   '\'{"darkness_range": [0.02, 0.2]}\'')
    p.add_argument('--shard', type=parse_shard, default=(0, 1),
                   help='convert only shard I of N (0-based), e.g. 0/4')
    p.add_argument('--merge', action='store_true',
                   help='combine finished shards into the final annotation '
                   'file, manifest and failure list')
    p.add_argument('--resume', action='store_true',
                   help='skip images finished by an earlier run')
    p.add_argument('--jpeg-quality', type=int, default=95)
    p.add_argument('--person-only', action='store_true',
                   help='only images with a person annotation (category 1)')
    p.add_argument('--limit', type=int, default=None,
                   help='only the first N selected images')
    g = p.add_argument_group('cyclegan_turbo backend')
    g.add_argument('--cyclegan-repo', help='img2img-turbo checkout')
    g.add_argument('--sd-turbo', help='local stabilityai/sd-turbo snapshot')
    g.add_argument('--cyclegan-ckpt', help='day2night.pkl')
    g.add_argument('--device', default='cuda')
    g.add_argument('--fp16', action='store_true')
    g.add_argument('--batch-size', type=int, default=4)
    p.add_argument('--no-progress', action='store_true',
                   help='no progress bar')
    # Slows each image down; used by the interruption test only.
    p.add_argument('--sleep-per-image', type=float, default=0.0,
                   help=argparse.SUPPRESS)
    return p


# Which arguments configure which backend.
BACKEND_OPTIONS = {
    'isp': lambda a: dict(preset=a.preset or ('arid' if a.calibrate_to else 'default'),
                          ranges=parse_ranges(a.ranges)),
    'cyclegan_turbo': lambda a: dict(
        repo=a.cyclegan_repo, sd_turbo=a.sd_turbo, checkpoint=a.cyclegan_ckpt,
        device=a.device, fp16=a.fp16, batch_size=a.batch_size),
}


@cli_main
def main(argv=None):
    """Run the converter; returns the exit status."""
    args = build_parser().parse_args(argv)
    result = convert_coco_to_night(
        args.ann, args.img_dir, args.out_ann, args.out_img_dir,
        backend=args.backend, backend_cfg=BACKEND_OPTIONS[args.backend](args),
        seed=args.seed, workers=args.workers, shard=args.shard,
        merge=args.merge, resume=args.resume, jpeg_quality=args.jpeg_quality,
        person_only=args.person_only, limit=args.limit,
        progress=not args.no_progress,
        log=lambda line: print(f'coco_to_night: {line}'),
        sleep_per_image=args.sleep_per_image, calibrate_to=args.calibrate_to,
        calibrate_frames=args.calibrate_frames, calibrate_seeds=args.calibrate_seeds)
    return EXIT_OK if result.complete else EXIT_PARTIAL


if __name__ == '__main__':
    sys.exit(main())
