"""Convert AlphaPose / MMPose keypoints to an MMAction2 skeleton annotation pickle.

Examples::

    # one JSON per video under results/, labels from a CSV, for the ST-GCN configs
    python tools/dataset_converters/alphapose_to_mmaction.py \\
        --results results/ --labels labels.csv --img-shape 240 320 \\
        --split-name test --out data/skeleton/ann.pkl --check

    # one AlphaPose run, label 3, keypoints scaled so the short side is 480
    python tools/dataset_converters/alphapose_to_mmaction.py \\
        --results out/alphapose-results.json --label 3 --img-shape 1080 1920 \\
        --short-side 480 --out ann.pkl

    # MMPose's inferencer on folders of frames: each folder of per-frame JSONs is a video
    python tools/dataset_converters/alphapose_to_mmaction.py \\
        --results preds/ --per-frame-dirs --labels labels.csv --img-shape 240 320 \\
        --out ann.pkl --workers 2

The labels file is the one ``--labels`` format of the tools
(:mod:`lowlight_mm.utils.labels`, docs/data_preparation.md): a CSV or text file
``frame_dir,label`` with optional ``total_frames,height,width`` columns (a
header row is allowed), or JSON ``{frame_dir: label}``. ``frame_dir`` is the
result file's path under ``--results`` without its extension (the folder, for
AlphaPose's ``<video>/alphapose-results.json``).
"""
import argparse
import os.path as osp
import sys

# Runnable as a script from anywhere in the repository.
sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

# The conversion options and run shared with arid_to_mmaction.py, and the inputs.
from lowlight_mm.apis.skeleton_conversion import (  # noqa: E402
    add_conversion_args, check_conversion_args, convert_and_write, find_results, make_jobs,
    read_frame_map)
from lowlight_mm.fileio import check_output_location  # noqa: E402
from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402
from lowlight_mm.utils.labels import read_label_table  # noqa: E402


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description='Convert AlphaPose / MMPose keypoints to an MMAction2 skeleton '
                    'annotation pickle (PoseDataset format, COCO-17 joints).')
    p.add_argument('--results', required=True,
                   help='a result file, a folder with one file per video, or a glob')
    p.add_argument('--per-frame-dirs', action='store_true',
                   help='--results is a folder in which each folder of .json files is '
                        'one video of per-frame MMPose predictions')
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument('--labels', help='labels: CSV/text frame_dir,label[,total_frames[,height,'
                   'width]] or JSON {frame_dir: label} (docs/data_preparation.md)')
    g.add_argument('--label', type=int, help='one label for every video')
    p.add_argument('--split-name', default='test', help='split name (default: test)')
    p.add_argument('--img-shape', type=int, nargs=2, metavar=('H', 'W'),
                   help='source frame size, unless the labels CSV gives it')
    p.add_argument('--frame-map', help='JSON {frame_dir: {image_id: frame}} (or one '
                   '{image_id: frame} for every video) instead of trailing integers')
    add_conversion_args(p)
    return p.parse_args(argv)


@cli_main
def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 2 bad input, 3 some files failed)."""
    args = parse_args(argv)
    check_conversion_args(args)
    check_output_location(args.out, '--out', error=CLIError)  # before any file is read
    found = find_results(args.results, args.per_frame_dirs)
    labels = read_label_table(args.labels) if args.labels else None
    frame_maps = read_frame_map(args.frame_map) if args.frame_map else None
    jobs, errors = make_jobs(found, labels, args.label, args.img_shape, frame_maps)
    return convert_and_write(args, jobs, errors)


if __name__ == '__main__':
    sys.exit(main())
