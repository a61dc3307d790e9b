"""The MMAction2 skeleton annotation writer.

Turns one video's :class:`~lowlight_mm.bridge.detections.Detections` into the
annotation dict that ``mmaction.datasets.PoseDataset`` reads::

    dict(frame_dir, label, img_shape=(h, w), original_shape=(h0, w0),
         total_frames=T, keypoint=float32 (M, T, V, 2),
         keypoint_score=float32 (M, T, V))

and writes many of them as ``dict(split={name: [frame_dir, ...]},
annotations=[...])``. The keypoints are COCO-17 (V = 17), the layout of the
ST-GCN configs' ``graph_cfg=dict(layout='coco')``. Pure numpy; the optional
conversion-time filter is imported lazily.
"""
import pickle
from dataclasses import dataclass, field, fields
from functools import partial
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..fileio import atomic_dump_pickle
from .detections import Detections
from .parsing import BridgeInputError
from .readers import read_poses
from .tracking import dedupe, link_tracks, rank_tracks

__all__ = ['ConversionStats', 'VideoJob', 'scale_to_short_side', 'build_annotation',
           'write_annotations', 'load_annotations', 'convert_video', 'convert_videos']


@dataclass
class ConversionStats:
    """Counts for the conversion summary; they add up over videos.

    Attributes:
        videos: Videos written.
        frames: Their frames (sum of ``total_frames``).
        records: Person records read.
        persons: Person tracks written (at most ``num_person`` a video).
        tracks: Tracks found before keeping the best ``num_person``.
        dropped_records: Records of tracks beyond ``num_person``.
        duplicates: Extra records of one (frame, track), dropped.
        out_of_range: Records whose frame is past the known ``total_frames``.
        invalid_keypoints: keypoints with a NaN/inf coordinate or score, zero-scored.
        filtered_keypoints: Keypoints dropped by the conversion-time score filter.
        empty_videos: Videos without a single detection.
        dropped_empty: Empty videos left out (``drop_empty``).
        failed: Files that could not be converted.
        empty_names: ``frame_dir`` of the empty videos, for the report.
    """
    videos: int = 0
    frames: int = 0
    records: int = 0
    persons: int = 0
    tracks: int = 0
    dropped_records: int = 0
    duplicates: int = 0
    out_of_range: int = 0
    invalid_keypoints: int = 0
    filtered_keypoints: int = 0
    empty_videos: int = 0
    dropped_empty: int = 0
    failed: int = 0
    empty_names: List[str] = field(default_factory=list)

    def __iadd__(self, other: 'ConversionStats') -> 'ConversionStats':
        for name in _STAT_NAMES:
            setattr(self, name, getattr(self, name) + getattr(other, name))
        return self

    def summary(self) -> str:
        """One line: every count, ``name=value``."""
        return ', '.join(f'{n}={getattr(self, n)}' for n in _STAT_NAMES if n != 'empty_names')


_STAT_NAMES = tuple(f.name for f in fields(ConversionStats))


@dataclass
class VideoJob:
    """One video to convert.

    Attributes:
        path (str): Its pose file (or MMPose per-image folder).
        frame_dir (str): The annotation's ``frame_dir`` (the video's id).
        label (int): Action label.
        img_shape (tuple[int, int] | None): Source frame size ``(h, w)``.
        total_frames (int | None): Frame count, when known.
        frame_map (dict | None): ``image_id -> frame index`` for this video,
            instead of the ids' trailing integers.
        extra (dict | None): keys added to the annotation as they are, e.g.
            ``incomplete`` for a video that decoded fewer frames than it has.
    """
    path: str
    frame_dir: str
    label: int = -1
    img_shape: Optional[Tuple[int, int]] = None
    total_frames: Optional[int] = None
    frame_map: Optional[dict] = None
    extra: Optional[dict] = None


def scale_to_short_side(img_shape: Tuple[int, int],
                        short_side: Optional[int]) -> Tuple[Tuple[int, int], float]:
    """Frame size after scaling its short side to ``short_side``.

    Args:
        img_shape (tuple[int, int]): ``(h, w)``.
        short_side (int | None): Target short side; None keeps the size.

    Returns:
        tuple: ``((h', w'), factor)`` with ``min(h', w') == short_side``.
    """
    h, w = int(img_shape[0]), int(img_shape[1])
    if h <= 0 or w <= 0:
        raise ValueError(f'img_shape must be positive (h, w), got {img_shape}')
    if not short_side:
        return (h, w), 1.0
    if short_side <= 0:
        raise ValueError(f'short_side must be positive, got {short_side}')
    factor = float(short_side) / min(h, w)
    return (int(round(h * factor)), int(round(w * factor))), factor


def build_annotation(det: Detections, frame_dir: str, label: int = -1,
                     img_shape: Optional[Tuple[int, int]] = None,
                     total_frames: Optional[int] = None, num_person: int = 2,
                     short_side: Optional[int] = None, use_track_ids: bool = True,
                     tracker: Optional[dict] = None,
                     keypoint_filter: Optional[Callable] = None) -> Tuple[dict, ConversionStats]:
    """One video's detections to an MMAction2 skeleton annotation.

    Steps: map to COCO-17; take the source's track ids (when ``use_track_ids``
    and every record has one) or link tracks with :func:`link_tracks`; keep
    the best record of each (frame, track); keep the ``num_person`` tracks
    with the highest summed keypoint score, best first; scatter them into
    ``(M, T, 17, 2)`` arrays (frames without a detection stay zero); scale by
    ``short_side``; optionally drop low-score joints with ``keypoint_filter``
    (typically :func:`lowlight_mm.thresholds.filter_keypoints` with its
    threshold bound; the bridge does not import the thresholds package, which
    itself reads files through the bridge).

    Args:
        det (Detections): The video's detections, any layout.
        frame_dir (str): The video id.
        label (int): Action label.
        img_shape (tuple[int, int]): Source frame size ``(h, w)``; required.
        total_frames (int, optional): Frame count; default last frame + 1
            (1 for a video without detections, so samplers still work).
        num_person (int): M, the most persons kept.
        short_side (int, optional): Scale so the short side equals this.
        use_track_ids (bool): Trust the source's track ids when present.
        tracker (dict, optional): Keyword arguments of :func:`link_tracks`.
        keypoint_filter (callable, optional): Conversion-time filter,
            ``f(keypoint (M, T, V, 2), keypoint_score (M, T, V)) ->
            (keypoint, keypoint_score, num_dropped)``; picklable (a
            ``functools.partial``) when ``convert_videos`` uses workers.

    Returns:
        tuple[dict, ConversionStats]: The annotation and its counts.
    """
    if img_shape is None:
        raise ValueError(f'{frame_dir}: img_shape (h, w) of the source frames is '
                         'required (AlphaPose results do not record it)')
    if num_person < 1:
        raise ValueError(f'num_person must be >= 1, got {num_person}')
    stats = ConversionStats(videos=1, records=len(det),
                            invalid_keypoints=det.num_invalid)
    det, total_frames = _within_frames(det.to_coco17(), total_frames, frame_dir, stats)
    if len(det):
        keypoint, keypoint_score = _person_arrays(det, total_frames, num_person,
                                                  use_track_ids, tracker, stats)
    else:
        v = det.num_keypoints
        keypoint = np.zeros((0, total_frames, v, 2), np.float32)
        keypoint_score = np.zeros((0, total_frames, v), np.float32)
        stats.empty_videos = 1
        stats.empty_names = [frame_dir]

    original_shape = (int(img_shape[0]), int(img_shape[1]))
    new_shape, factor = scale_to_short_side(original_shape, short_side)
    if factor != 1.0:
        keypoint *= np.float32(factor)
    if keypoint_filter is not None and len(keypoint):
        keypoint, keypoint_score, dropped = keypoint_filter(keypoint, keypoint_score)
        stats.filtered_keypoints = int(dropped)
    stats.frames = total_frames
    ann = dict(frame_dir=frame_dir, label=int(label), img_shape=new_shape,
               original_shape=original_shape, total_frames=total_frames,
               keypoint=np.ascontiguousarray(keypoint, np.float32),
               keypoint_score=np.ascontiguousarray(keypoint_score, np.float32))
    return ann, stats


def _within_frames(det: Detections, total_frames: Optional[int], frame_dir: str,
                   stats: ConversionStats) -> Tuple[Detections, int]:
    """The records inside the video's frames, and its frame count.

    Records past a known ``total_frames`` are dropped (``stats.out_of_range``);
    an unknown count is the last frame + 1, or 1 without any record.
    """
    if total_frames is None:
        total_frames = det.total_frames
    if total_frames is not None and len(det):
        inside = det.frame < total_frames
        stats.out_of_range = int(len(det) - inside.sum())
        if stats.out_of_range:
            det = det.take(inside)
    if total_frames is None:
        total_frames = int(det.frame.max()) + 1 if len(det) else 1
    total_frames = int(total_frames)
    if total_frames < 1:
        raise ValueError(f'{frame_dir}: total_frames must be >= 1, got {total_frames}')
    return det, total_frames


def _person_arrays(det: Detections, total_frames: int, num_person: int,
                   use_track_ids: bool, tracker: Optional[dict],
                   stats: ConversionStats) -> Tuple[np.ndarray, np.ndarray]:
    """The ``num_person`` best tracks as ``(M, T, V, 2)`` keypoints and ``(M, T, V)`` scores.

    Tracks are the source's ids (when trusted and complete) or
    :func:`link_tracks`'; one record per (frame, track), the best scored;
    ranked by summed keypoint score, best first. Frames without a record
    stay zero.
    """
    v = det.num_keypoints
    if use_track_ids and det.has_track_ids:
        tid = det.track_ids
    else:
        tid = link_tracks(det.frame, det.boxes, det.keypoints, det.scores, **(tracker or {}))
    score_sum = det.scores.sum(1)
    keep, stats.duplicates = dedupe(det.frame, tid, score_sum)
    frame, tid, score_sum = det.frame[keep], tid[keep], score_sum[keep]
    ranked, _ = rank_tracks(tid, frame, score_sum)
    stats.tracks = len(ranked)
    m = min(num_person, len(ranked))
    # Each record's track rank; the rank is the output slot when < M.
    srt = np.argsort(ranked)
    rank_of = srt[np.searchsorted(ranked[srt], tid)]
    sel = rank_of < m
    stats.dropped_records = int(len(sel) - sel.sum())
    keypoint = np.zeros((m, total_frames, v, 2), np.float32)
    keypoint_score = np.zeros((m, total_frames, v), np.float32)
    rows = keep[sel]
    keypoint[rank_of[sel], frame[sel]] = det.keypoints[rows]
    keypoint_score[rank_of[sel], frame[sel]] = det.scores[rows]
    stats.persons = m
    return keypoint, keypoint_score


def write_annotations(annotations: Sequence[dict], out: str,
                      split: Optional[Dict[str, List[str]]] = None) -> dict:
    """Write ``dict(split=..., annotations=...)`` to a pickle, atomically.

    Args:
        annotations (list[dict]): From :func:`build_annotation`.
        out (str): The ``.pkl`` path; written to a temporary file in the same
            folder, then renamed, so a crash never leaves half a file.
        split (dict, optional): ``{name: [frame_dir, ...]}``; default
            ``{'all': every frame_dir}``.

    Returns:
        dict: What was written.
    """
    if split is None:
        split = {'all': [a['frame_dir'] for a in annotations]}
    data = dict(split=split, annotations=list(annotations))
    atomic_dump_pickle(data, out)
    return data


def load_annotations(path: str) -> dict:
    """Read a skeleton annotation pickle written by :func:`write_annotations`."""
    with open(path, 'rb') as f:
        return pickle.load(f)


def convert_video(job: VideoJob, fmt: str = 'auto', read_kwargs: Optional[dict] = None,
                  **build_kwargs) -> Tuple[Optional[dict], ConversionStats, Optional[str]]:
    """Read and convert one video; errors are returned, not raised.

    Args:
        job (VideoJob): The video.
        fmt (str): Reader, see :func:`read_poses`.
        read_kwargs (dict, optional): Reader keyword arguments.
        **build_kwargs: :func:`build_annotation` keyword arguments.

    Returns:
        tuple: ``(annotation or None, stats, error message or None)``.
    """
    try:
        kw = dict(read_kwargs or {})
        if job.frame_map is not None:
            kw['frame_map'] = job.frame_map
        det = read_poses(job.path, fmt, **kw)
        ann, stats = build_annotation(det, job.frame_dir, job.label, job.img_shape,
                                      job.total_frames, **build_kwargs)
        ann.update(job.extra or {})
        return ann, stats, None
    except (BridgeInputError, ValueError, OSError) as e:
        msg = str(e)
        if job.path not in msg:
            msg = f'{job.path}: {msg}'
        return None, ConversionStats(failed=1), msg


def convert_videos(jobs: Sequence[VideoJob], workers: int = 1, progress: bool = True,
                   drop_empty: bool = False, fmt: str = 'auto',
                   read_kwargs: Optional[dict] = None,
                   **build_kwargs) -> Tuple[List[dict], ConversionStats, List[str]]:
    """Convert many videos, in order; a bad file never stops the others.

    Args:
        jobs (list[VideoJob]): The videos.
        workers (int): Processes; 1 converts in this process.
        progress (bool): Show a progress bar.
        drop_empty (bool): Leave out videos without detections (still counted).
        fmt (str): Reader, see :func:`read_poses`.
        read_kwargs (dict, optional): Reader keyword arguments.
        **build_kwargs: :func:`build_annotation` keyword arguments.

    Returns:
        tuple: ``(annotations, summed stats, error messages)``.
    """
    fn = partial(convert_video, fmt=fmt, read_kwargs=read_kwargs, **build_kwargs)
    results: Iterable
    pool = None
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp
        pool = mp.get_context('fork' if 'fork' in mp.get_all_start_methods()
                              else 'spawn').Pool(workers)
        # small chunks, so that the workers finish together: the last chunk
        # of 64 videos could leave one core idle for up to ~0.15 s of a 3 s run
        results = pool.imap(fn, jobs, chunksize=max(1, min(16, len(jobs) // (8 * workers))))
    else:
        results = map(fn, jobs)
    if progress:
        try:
            from tqdm import tqdm
            results = tqdm(results, total=len(jobs), unit='video', desc='converting')
        except ImportError:  # tqdm is a runtime requirement; stay usable without it
            pass
    annotations, errors, total = [], [], ConversionStats()
    try:
        for ann, stats, err in results:
            if err is not None:
                errors.append(err)
            elif stats.empty_videos and drop_empty:
                stats.dropped_empty, stats.videos, stats.frames = 1, 0, 0
            else:
                annotations.append(ann)
            total += stats
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return annotations, total, errors
