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

The labels CSV has the columns ``frame_dir,label`` and optionally
``total_frames,height,width`` (a header row is allowed). ``frame_dir`` is the
result file's path under ``--results`` without its extension (the folder, for
AlphaPose's ``<video>/alphapose-results.json``).
"""
import argparse
import csv
import glob
import json
import os.path as osp
import sys
from functools import partial
from typing import Dict, List, Optional, Sequence, Tuple

# Runnable as a script from anywhere in the repository.
sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

# The conversion options and run shared with arid_to_mmaction.py.
from lowlight_mm.bridge.cli import (add_conversion_args, check_annotations,  # noqa: E402,F401
                                    check_conversion_args,
                                    convert_and_write)
from lowlight_mm.bridge.skeleton import VideoJob  # noqa: E402
from lowlight_mm.thresholds.filter import filter_keypoints  # noqa: E402
from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402

RESULT_EXTS = ('.json', '.pkl', '.pickle')


def find_results(spec: str, per_frame_dirs: bool = False) -> List[Tuple[str, str]]:
    """The result files named by ``--results`` and their ``frame_dir``.

    Args:
        spec (str): A file, a folder (searched recursively) or a glob.
        per_frame_dirs (bool): ``spec`` is a folder, and every folder under it
            (itself included) that directly holds ``.json`` files is one video
            of per-frame MMPose predictions: the inferencer's ``pred_out_dir``
            for a folder of frames. Its ``frame_dir`` is its path under
            ``spec`` (its name, for ``spec`` itself).

    Returns:
        list[tuple[str, str]]: ``(path, frame_dir)``, sorted by path.
    """
    if per_frame_dirs:
        if not osp.isdir(spec):
            raise CLIError(f'--results {spec}: --per-frame-dirs needs a folder')
        found = []
        for d in sorted({osp.dirname(p) for p in glob.glob(osp.join(spec, '**', '*.json'),
                                                           recursive=True)}):
            rel = osp.relpath(d, spec)
            name = osp.basename(osp.abspath(spec)) if rel == '.' else rel
            found.append((d, name.replace(osp.sep, '/')))
        if not found:
            raise CLIError(f'--results {spec}: no folder holds .json files')
        return found
    if osp.isfile(spec):
        return [(spec, _frame_dir(spec, osp.dirname(spec)))]
    if osp.isdir(spec):
        paths = sorted(p for p in glob.glob(osp.join(spec, '**', '*'), recursive=True)
                       if osp.isfile(p) and p.endswith(RESULT_EXTS))
        root = spec
    else:
        paths = sorted(p for p in glob.glob(spec, recursive=True) if osp.isfile(p))
        root = osp.commonpath([osp.dirname(p) for p in paths]) if paths else ''
    if not paths:
        raise CLIError(f'--results {spec}: no result files (.json, .pkl) found')
    return [(p, _frame_dir(p, root)) for p in paths]


def _frame_dir(path: str, root: str) -> str:
    rel = osp.relpath(path, root) if root else osp.basename(path)
    stem, _ = osp.splitext(rel)
    if osp.basename(stem) == 'alphapose-results':  # AlphaPose: <video>/alphapose-results.json
        parent = osp.dirname(stem)
        stem = parent if parent else osp.basename(osp.dirname(osp.abspath(path)))
    return stem.replace(osp.sep, '/')


def read_labels(path: str) -> Dict[str, dict]:
    """``frame_dir -> dict(label, total_frames, img_shape)`` from a labels CSV."""
    out = {}
    try:
        with open(path, newline='', encoding='utf-8') as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise CLIError(f'--labels {path}: cannot read: {e}') from None
    for i, row in enumerate(rows):
        row = [c.strip() for c in row]
        if not row or not any(row) or row[0].startswith('#'):
            continue
        if i == 0 and not row[1:2] == [] and not _is_int(row[1]):
            continue  # header
        if len(row) not in (2, 3, 5) or not all(_is_int(c) for c in row[1:]):
            raise CLIError(f'--labels {path}: line {i + 1}: expected frame_dir,label'
                           f'[,total_frames[,height,width]] with integers, got {row}')
        out[row[0]] = dict(label=int(row[1]),
                           total_frames=int(row[2]) if len(row) >= 3 else None,
                           img_shape=(int(row[3]), int(row[4])) if len(row) == 5 else None)
    return out


def _is_int(s: str) -> bool:
    try:
        int(s)
        return True
    except ValueError:
        return False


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
    g.add_argument('--labels', help='CSV frame_dir,label[,total_frames[,height,width]]')
    g.add_argument('--label', type=int, help='one label for every video')
    p.add_argument('--split-name', default='test', help='split name (default: test)')
    p.add_argument('--img-shape', type=int, nargs=2, metavar=('H', 'W'),
                   help='source frame size, unless the labels CSV gives it')
    p.add_argument('--frame-map', help='JSON {frame_dir: {image_id: frame}} (or one '
                   '{image_id: frame} for every video) instead of trailing integers')
    add_conversion_args(p)
    return p.parse_args(argv)


def read_frame_map(path: str) -> dict:
    """``--frame-map``: per video ``{frame_dir: {image_id: frame}}`` or one flat map."""
    try:
        with open(path, encoding='utf-8') as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise CLIError(f'--frame-map {path}: cannot read: {e}') from None
    if not isinstance(data, dict) or not data:
        raise CLIError(f'--frame-map {path}: expected a non-empty JSON object')
    nested = all(isinstance(v, dict) for v in data.values())
    maps = data if nested else {None: data}
    for video, m in maps.items():
        bad = [k for k, v in m.items() if not isinstance(v, int) or isinstance(v, bool) or v < 0]
        if bad:
            where = f' video {video!r}:' if video is not None else ''
            raise CLIError(f'--frame-map {path}:{where} image {bad[0]!r}: expected a frame '
                           'index >= 0')
    return maps


def make_jobs(found: Sequence[Tuple[str, str]], labels: Optional[Dict[str, dict]],
              label: Optional[int], img_shape,
              frame_maps: Optional[dict] = None) -> Tuple[List[VideoJob], List[str]]:
    """One job per result file; files without a label or frame size are errors."""
    jobs, errors = [], []
    for path, frame_dir in found:
        info = dict(label=label, total_frames=None, img_shape=None)
        if labels is not None:
            if frame_dir not in labels:
                errors.append(f'{path}: frame_dir {frame_dir!r} is not in the labels CSV')
                continue
            info = labels[frame_dir]
        shape = info['img_shape'] or (tuple(img_shape) if img_shape else None)
        if shape is None:
            errors.append(f'{path}: frame size unknown; give --img-shape H W or the '
                          'height,width columns of the labels CSV')
            continue
        fmap = None
        if frame_maps is not None:
            fmap = frame_maps.get(None, frame_maps.get(frame_dir))
            if fmap is None:
                errors.append(f'{path}: frame_dir {frame_dir!r} is not in the --frame-map')
                continue
        jobs.append(VideoJob(path, frame_dir, info['label'], shape, info['total_frames'],
                             fmap))
    return jobs, errors


@cli_main
def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 2 bad input, 3 some files failed)."""
    args = parse_args(argv)
    check_conversion_args(args)
    found = find_results(args.results, args.per_frame_dirs)
    labels = read_labels(args.labels) if args.labels else None
    frame_maps = read_frame_map(args.frame_map) if args.frame_map else None
    jobs, errors = make_jobs(found, labels, args.label, args.img_shape, frame_maps)
    keypoint_filter = None if args.score_thr is None else partial(
        filter_keypoints, threshold=args.score_thr, mode=args.filter_mode)
    return convert_and_write(args, jobs, errors, keypoint_filter=keypoint_filter)


if __name__ == '__main__':
    sys.exit(main())
