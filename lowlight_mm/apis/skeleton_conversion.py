"""The conversion options and run shared by the skeleton-annotation tools.

``tools/dataset_converters/alphapose_to_mmaction.py`` and ``arid_to_mmaction.py``
(and any other tool that turns pose results into a ``PoseDataset`` pickle) add
these options with :func:`add_conversion_args` and convert with
:func:`convert_and_write`, so the options and their report are the same
everywhere. ``--score-thr`` is bound to the threshold package's filter here
(:func:`keypoint_filter`), once for every tool; the bridge's writer takes it as
a callable and imports no thresholds. It sits above both, in ``apis/``. ``alphapose_to_mmaction.py``'s inputs are found and paired with
their labels here too: :func:`find_results`, :func:`read_frame_map`,
:func:`make_jobs` (labels: :mod:`lowlight_mm.utils.labels`). Stdlib and the pure bridge
at import; :func:`check_annotations` imports mmaction2 when called (it is the
optional ``--check``, which a torch-free conversion never runs).
"""
import argparse
import glob
import os.path as osp
import sys
from functools import partial
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from ..bridge.skeleton import VideoJob, convert_videos, write_annotations
from ..thresholds.filter import filter_keypoints
from ..utils.cli import EXIT_OK, EXIT_PARTIAL, CLIError
from ..utils.json_files import read_json
from ..utils.labels import LabelEntry
from ..utils.pipelines import find_transform

__all__ = ['STGCN_CONFIG', 'RESULT_EXTS', 'add_conversion_args', 'check_conversion_args',
           'check_annotations', 'convert_and_write', 'keypoint_filter', 'find_results',
           'read_frame_map', 'make_jobs']

STGCN_CONFIG = 'configs/skeleton/stgcn/stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py'
RESULT_EXTS = ('.json', '.pkl', '.pickle')


def add_conversion_args(p: argparse.ArgumentParser, out_required: bool = True) -> None:
    """Add the shared conversion options to ``p`` (``--out`` optional if not ``out_required``)."""
    p.add_argument('--format', default='auto', choices=['auto', 'alphapose', 'mmpose'],
                   help='input format (default: told from the file)')
    p.add_argument('--out', required=out_required, help='output annotation .pkl')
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
    """Raise :class:`CLIError` on out-of-range shared options."""
    if args.num_person < 1:
        raise CLIError(f'--num-person must be >= 1, got {args.num_person}')
    if args.workers < 1:
        raise CLIError(f'--workers must be >= 1, got {args.workers}')
    if args.short_side is not None and args.short_side < 1:
        raise CLIError(f'--short-side must be >= 1, got {args.short_side}')
    if args.max_gap < 0:
        raise CLIError(f'--max-gap must be >= 0, got {args.max_gap}')


def check_annotations(ann_file: str, split: Optional[str], num_person: int,
                      clip_len: int = 100, num_clips: int = 10, limit: int = 3) -> List[tuple]:
    """Load ``ann_file`` through ``PoseDataset`` and the ST-GCN test pipeline.

    The pipeline is ``test_pipeline`` of mmaction2's
    ``stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py``, with
    ``FormatGCNInput.num_person`` set to ``num_person``.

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
    pipeline[find_transform(pipeline, 'FormatGCNInput')]['num_person'] = num_person
    sample = pipeline[find_transform(pipeline, 'UniformSampleFrames')]
    sample['clip_len'], sample['num_clips'] = clip_len, num_clips
    out = []
    with DefaultScope.overwrite_default_scope('mmaction'):
        ds = PoseDataset(ann_file=ann_file, pipeline=pipeline, split=split, test_mode=True)
        for i in range(min(limit, len(ds))):
            item = ds[i]
            out.append((ds.get_data_info(i)['frame_dir'], tuple(item['inputs'].shape),
                        int(item['data_samples'].gt_label.item())))
    return out


def keypoint_filter(score_thr: Optional[float], mode: str = 'zero') -> Optional[Callable]:
    """The conversion-time filter of ``--score-thr``/``--filter-mode`` (None: no filter):
    :func:`lowlight_mm.thresholds.filter.filter_keypoints` at that threshold and mode."""
    return None if score_thr is None else partial(filter_keypoints, threshold=score_thr,
                                                  mode=mode)


def convert_and_write(args, jobs, errors: List[str],
                      splits: Optional[Dict[str, List[str]]] = None) -> int:
    """Convert ``jobs``, write the pickle, report, optionally check.

    Args:
        args (argparse.Namespace): with the options of :func:`add_conversion_args`
            (and ``split_name`` when ``splits`` is None).
        jobs (list[VideoJob]): the videos.
        errors (list[str]): errors found before converting, reported with the rest.
        splits (dict, optional): ``{name: [frame_dir, ...]}``; default
            ``{args.split_name: every converted video}``. Videos that failed
            are left out of every split.

    Returns:
        int: ``EXIT_OK``, or ``EXIT_PARTIAL`` when some videos failed.

    Raises:
        CLIError: nothing could be converted (nothing is written); under
            ``cli_main`` that is one error line and ``EXIT_BAD_INPUT``.
    """
    anns, stats, conv_errors = convert_videos(
        jobs, workers=args.workers, progress=not args.no_progress,
        drop_empty=args.drop_empty, fmt=args.format,
        read_kwargs=dict(frame_base=args.frame_base), num_person=args.num_person,
        short_side=args.short_side, use_track_ids=not args.ignore_track_ids,
        tracker=dict(method=args.tracker, max_gap=args.max_gap),
        keypoint_filter=keypoint_filter(args.score_thr, args.filter_mode))
    errors = errors + conv_errors
    stats.failed = len(errors)
    if not anns:
        # One line (the tools' convention): the first cause and the count.
        first = f'; first: {errors[0]}' if errors else ''
        raise CLIError(f'nothing converted ({len(errors)} file(s) failed){first}')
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
        return EXIT_PARTIAL
    return EXIT_OK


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


def read_frame_map(path: str) -> dict:
    """``--frame-map``: per video ``{frame_dir: {image_id: frame}}`` or one flat map."""
    data = read_json(path, lambda m: CLIError(f'--frame-map {m}'),
                     missing='cannot read (no such file)', invalid='cannot read: not valid JSON')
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


def make_jobs(found: Sequence[Tuple[str, str]], labels: Optional[Dict[str, LabelEntry]],
              label: Optional[int], img_shape,
              frame_maps: Optional[dict] = None) -> Tuple[List[VideoJob], List[str]]:
    """One job per result file; files without a label or frame size are errors.

    Args:
        found (list[tuple[str, str]]): ``(path, frame_dir)`` (:func:`find_results`).
        labels (dict, optional): ``frame_dir -> LabelEntry``
            (:func:`lowlight_mm.utils.labels.read_label_table`); its frame
            count and size, when given, are the video's.
        label (int, optional): The label of every video, without ``labels``.
        img_shape (tuple[int, int], optional): ``(h, w)`` of the videos whose
            entry gives none.
        frame_maps (dict, optional): :func:`read_frame_map`.

    Returns:
        tuple[list[VideoJob], list[str]]: the jobs, and one error line for each
        file left out (not in the labels or frame map, frame size unknown).
    """
    jobs, errors = [], []
    for path, frame_dir in found:
        info = LabelEntry(label)
        if labels is not None:
            if frame_dir not in labels:
                errors.append(f'{path}: frame_dir {frame_dir!r} is not in the labels CSV')
                continue
            info = labels[frame_dir]
        shape = info.img_shape or (tuple(img_shape) if img_shape else None)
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
        jobs.append(VideoJob(path, frame_dir, info.label, shape, info.total_frames, fmap))
    return jobs, errors
