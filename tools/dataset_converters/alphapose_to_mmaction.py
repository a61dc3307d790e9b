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

from lowlight_mm.bridge.skeleton import (VideoJob, convert_videos,  # noqa: E402
                                         write_annotations)
from lowlight_mm.thresholds.filter import filter_keypoints  # noqa: E402

RESULT_EXTS = ('.json', '.pkl', '.pickle')
STGCN_CONFIG = 'configs/skeleton/stgcn/stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py'


class CliError(Exception):
    """Bad command-line input; the message is the one-line cause."""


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
            raise CliError(f'--results {spec}: --per-frame-dirs needs a folder')
        found = []
        for d in sorted({osp.dirname(p) for p in glob.glob(osp.join(spec, '**', '*.json'),
                                                           recursive=True)}):
            rel = osp.relpath(d, spec)
            name = osp.basename(osp.abspath(spec)) if rel == '.' else rel
            found.append((d, name.replace(osp.sep, '/')))
        if not found:
            raise CliError(f'--results {spec}: no folder holds .json files')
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
        raise CliError(f'--results {spec}: no result files (.json, .pkl) found')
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
        raise CliError(f'--labels {path}: cannot read: {e}') from None
    for i, row in enumerate(rows):
        row = [c.strip() for c in row]
        if not row or not any(row) or row[0].startswith('#'):
            continue
        if i == 0 and not row[1:2] == [] and not _is_int(row[1]):
            continue  # header
        if len(row) not in (2, 3, 5) or not all(_is_int(c) for c in row[1:]):
            raise CliError(f'--labels {path}: line {i + 1}: expected frame_dir,label'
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


def check_annotations(ann_file: str, split: Optional[str], num_person: int,
                      clip_len: int = 100, num_clips: int = 10, limit: int = 3) -> List[tuple]:
    """Load ``ann_file`` through ``PoseDataset`` and the ST-GCN test pipeline.

    The pipeline is ``test_pipeline`` of mmaction2's
    ``stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py``, unchanged except
    for ``FormatGCNInput.num_person`` (set to ``num_person``) and, when given,
    the clip length / number of clips of ``UniformSampleFrames``.

    Returns:
        list[tuple]: ``(frame_dir, inputs shape (num_clips, M, T, V, C), label)``
        for the first ``limit`` samples.
    """
    import lowlight_mm  # noqa: F401  (compat first, then mmaction imports work)
    import mmaction
    from mmengine.config import Config
    from mmengine.registry import DefaultScope
    from mmaction.datasets import PoseDataset

    cfg_path = osp.join(osp.dirname(mmaction.__file__), '.mim', STGCN_CONFIG)
    pipeline = [dict(t) for t in Config.fromfile(cfg_path).test_pipeline]
    for t in pipeline:
        if t['type'] == 'FormatGCNInput':
            t['num_person'] = num_person
        if t['type'] == 'UniformSampleFrames':
            t['clip_len'], t['num_clips'] = clip_len, num_clips
    out = []
    # The pipeline's names are mmaction's; the caller's scope is left as it was.
    with DefaultScope.overwrite_default_scope('mmaction'):
        ds = PoseDataset(ann_file=ann_file, pipeline=pipeline, split=split, test_mode=True)
        for i in range(min(limit, len(ds))):
            item = ds[i]
            out.append((ds.get_data_info(i)['frame_dir'], tuple(item['inputs'].shape),
                        int(item['data_samples'].gt_label.item())))
    return out


def add_conversion_args(p: argparse.ArgumentParser) -> None:
    """The conversion options shared with ``arid_to_mmaction.py``."""
    p.add_argument('--format', default='auto', choices=['auto', 'alphapose', 'mmpose'],
                   help='input format (default: told from the file)')
    p.add_argument('--out', required=True, help='output annotation .pkl')
    p.add_argument('--num-person', type=int, default=2,
                   help='persons kept per video, M (default 2, as the NTU ST-GCN configs)')
    p.add_argument('--short-side', type=int,
                   help='scale frames and keypoints so the short side is this')
    p.add_argument('--frame-base', type=int, default=0,
                   help='subtract from frame numbers in image ids (1 if numbered from 1)')
    p.add_argument('--tracker', default='hungarian', choices=['hungarian', 'greedy'],
                   help='matching for inputs without track ids')
    p.add_argument('--max-gap', type=int, default=10,
                   help='most missing frames a track may bridge (default 10)')
    p.add_argument('--ignore-track-ids', action='store_true',
                   help="always use the package's tracker, even when idx are track ids")
    p.add_argument('--score-thr', type=float,
                   help='drop keypoints scoring below this at conversion time')
    p.add_argument('--filter-mode', default='zero', choices=['zero', 'interpolate'],
                   help='what a dropped keypoint becomes (with --score-thr)')
    p.add_argument('--drop-empty', action='store_true',
                   help='leave out videos without detections (they are still reported)')
    p.add_argument('--workers', type=int, default=1, help='processes (default 1)')
    p.add_argument('--check', action='store_true',
                   help='load the result through PoseDataset and the ST-GCN test pipeline')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def check_conversion_args(args) -> None:
    """Raise CliError on out-of-range shared options."""
    if args.num_person < 1:
        raise CliError(f'--num-person must be >= 1, got {args.num_person}')
    if args.workers < 1:
        raise CliError(f'--workers must be >= 1, got {args.workers}')
    if args.short_side is not None and args.short_side < 1:
        raise CliError(f'--short-side must be >= 1, got {args.short_side}')
    if args.max_gap < 0:
        raise CliError(f'--max-gap must be >= 0, got {args.max_gap}')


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
        raise CliError(f'--frame-map {path}: cannot read: {e}') from None
    if not isinstance(data, dict) or not data:
        raise CliError(f'--frame-map {path}: expected a non-empty JSON object')
    nested = all(isinstance(v, dict) for v in data.values())
    maps = data if nested else {None: data}
    for video, m in maps.items():
        bad = [k for k, v in m.items() if not isinstance(v, int) or isinstance(v, bool) or v < 0]
        if bad:
            where = f' video {video!r}:' if video is not None else ''
            raise CliError(f'--frame-map {path}:{where} image {bad[0]!r}: expected a frame '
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


def run(args, jobs: List[VideoJob], errors: List[str],
        splits: Optional[Dict[str, List[str]]] = None) -> int:
    """Convert ``jobs``, write, report, optionally check. Shared with the ARID tool.

    Args:
        args (argparse.Namespace): Parsed options of :func:`parse_args`.
        jobs (list[VideoJob]): The videos.
        errors (list[str]): Errors found before converting, reported with the rest.
        splits (dict, optional): ``{name: [frame_dir, ...]}``; default
            ``{args.split_name: every converted video}``. Videos that failed
            are left out of every split.

    Returns:
        int: 0, 1 when nothing could be converted, 2 when some files failed.
    """
    anns, stats, conv_errors = convert_videos(
        jobs, workers=args.workers, progress=not args.no_progress,
        drop_empty=args.drop_empty, fmt=args.format,
        read_kwargs=dict(frame_base=args.frame_base), num_person=args.num_person,
        short_side=args.short_side, use_track_ids=not args.ignore_track_ids,
        tracker=dict(method=args.tracker, max_gap=args.max_gap),
        keypoint_filter=(None if args.score_thr is None else partial(
            filter_keypoints, threshold=args.score_thr, mode=args.filter_mode)))
    errors = errors + conv_errors
    stats.failed = len(errors)
    if not anns:
        for e in errors:
            print(f'error: {e}', file=sys.stderr)
        print(f'error: nothing converted ({len(errors)} file(s) failed)', file=sys.stderr)
        return 1
    done = [a['frame_dir'] for a in anns]
    if splits is None:
        splits = {args.split_name: done}
    else:
        have = set(done)
        splits = {k: [d for d in v if d in have] for k, v in splits.items()}
    write_annotations(anns, args.out, splits)
    print(f'wrote {args.out}: {stats.summary()}')
    print('splits: ' + ', '.join(f'{k}={len(v)}' for k, v in splits.items()))
    if stats.empty_videos:
        names = ', '.join(stats.empty_names[:20]) + (', ...' if stats.empty_videos > 20 else '')
        print(f'note: {stats.empty_videos} video(s) had no detection'
              + (' and were left out' if args.drop_empty else ' (kept with 0 persons)')
              + f': {names}')
    if args.check:
        first = next((k for k, v in splits.items() if v), None)
        for frame_dir, shape, lab in check_annotations(args.out, first, args.num_person):
            print(f'check: {frame_dir}: inputs {shape} (num_clips, M, T, V, C), label {lab}')
    if errors:
        print(f'{len(errors)} file(s) could not be converted:', file=sys.stderr)
        for e in errors:
            print(f'  {e}', file=sys.stderr)
        return 2
    return 0


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 1 bad input, 2 some files failed)."""
    args = parse_args(argv)
    try:
        check_conversion_args(args)
        found = find_results(args.results, args.per_frame_dirs)
        labels = read_labels(args.labels) if args.labels else None
        frame_maps = read_frame_map(args.frame_map) if args.frame_map else None
        jobs, errors = make_jobs(found, labels, args.label, args.img_shape, frame_maps)
        return run(args, jobs, errors)
    except CliError as e:
        print(f'error: {e}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
