"""Videos to poses, resumably: the batch job behind ``extract_poses.py``.

For each input (a video file or a folder of frames) the frames are decoded in
chunks, person boxes come from a detector (:class:`~.inference.PersonDetector`)
or a boxes file (:class:`~.boxes.BoxTable`), and every person of a chunk goes
through the pose model in batches (:class:`~.inference.BatchTopdownPose`).
Each video's poses are written, atomically, as an AlphaPose results file
``<work_dir>/<video id>.json`` (the format the bridge reads), then a small
``<video id>.meta.json`` that marks it done. A re-run skips the videos whose
marker exists and was made with the same models and boxes; a killed run
leaves at most temporary files, which the next one removes (only those of
dead writers: concurrent shards may share one work dir). The MMAction2
annotation is built from those files by the bridge
(:func:`lowlight_mm.bridge.skeleton.convert_videos`: tracking, short-side
scaling, ``img_shape``), in :func:`write_skeleton_annotation`.

The other concerns live beside it: which videos (:mod:`.extract_inputs`),
what a result depends on (:mod:`.fingerprint`), the AlphaPose records
(:mod:`.alphapose_writer`), and the resumable-job pieces shared with
``coco_to_night.py`` (:mod:`lowlight_mm.jobs`: shards, work dir,
signatures, progress).
"""
import os.path as osp
import sys
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..bridge.skeleton import VideoJob, convert_videos, write_annotations
from ..fileio import atomic_dump_json
from .. import jobs
from .alphapose_writer import alphapose_records
from .boxes import BoxTable
from .extract_inputs import ExtractInputError, VideoInput
from .inference import FrameSourceError, chunked, iter_frames, list_frame_files
from .skeleton_conversion import check_annotations, keypoint_filter

__all__ = ['PoseExtractor', 'VideoResult', 'ExtractSummary', 'ExtractOutputs',
           'extraction_outputs', 'extraction_models', 'run_extraction',
           'result_jobs', 'write_skeleton_annotation', 'expected_frame_count',
           'MANIFEST_VERSION']

MANIFEST_VERSION = 1
_TMP_PREFIX = '.tmp-'


def expected_frame_count(path: str) -> Optional[int]:
    """The frames an input should give: its frame files, or the container's count.

    Args:
        path (str): A frame folder or a video file.

    Returns:
        int | None: ``len(list_frame_files(path))`` for a folder; OpenCV's
        ``CAP_PROP_FRAME_COUNT`` for a video (from the container's header or
        index, so a file cut short still says how long it was), None when
        the container does not tell.
    """
    if osp.isdir(path):
        return len(list_frame_files(path))
    import cv2
    cap = cv2.VideoCapture(path)
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    return n if n > 0 else None


def _shortfall(path: str, decoded: int, expected: Optional[int]) -> Optional[str]:
    """The one-line warning for an input that decoded fewer frames than it has."""
    if expected is None or decoded >= expected:
        return None
    if osp.isdir(path):
        return f'{path}: {decoded} of {expected} frames readable ({expected - decoded} ' \
               'frame files do not decode)'
    return f'{path}: decoded {decoded} of {expected} frames, the count its container ' \
           'lists (cut short or corrupt)'


@dataclass
class VideoResult:
    """What became of one video.

    Attributes:
        id (str): The video id.
        status (str): ``'done'`` (extracted now), ``'skipped'`` (done before)
            or ``'failed'``.
        frames (int): Frames decoded.
        persons (int): Person instances posed.
        img_shape (tuple | None): ``(h, w)`` of its frames.
        seconds (float): Time spent on it in this run.
        error (str | None): The one-line cause of a failure.
        result (str | None): Its AlphaPose results file.
        decoded_frames (int | None): Frames actually decoded.
        expected_frames (int | None): Frames the input has (frame files, or
            the container's count); None when unknown.
    """
    id: str
    status: str
    frames: int = 0
    persons: int = 0
    img_shape: Optional[Tuple[int, int]] = None
    seconds: float = 0.0
    error: Optional[str] = None
    result: Optional[str] = None
    decoded_frames: Optional[int] = None
    expected_frames: Optional[int] = None

    @property
    def incomplete(self) -> Optional[dict]:
        """``{decoded_frames, expected_frames}`` when fewer frames decoded than
        the input has (a cut video, unreadable frame files), else None."""
        if self.expected_frames is None or self.decoded_frames is None \
                or self.decoded_frames >= self.expected_frames:
            return None
        return dict(decoded_frames=self.decoded_frames, expected_frames=self.expected_frames)


@dataclass
class ExtractSummary:
    """Totals of a run; ``results`` has one entry per input, in input order."""
    results: List[VideoResult] = field(default_factory=list)
    seconds: float = 0.0

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.results)

    @property
    def failed(self) -> List[VideoResult]:
        return [r for r in self.results if r.status == 'failed']

    @property
    def frames_done(self) -> int:
        """Frames extracted in this run (skipped videos not counted)."""
        return sum(r.frames for r in self.results if r.status == 'done')

    @property
    def incomplete(self) -> List[VideoResult]:
        """Done or skipped videos that decoded fewer frames than they have."""
        return [r for r in self.results if r.status != 'failed' and r.incomplete]

    def line(self) -> str:
        fps = self.frames_done / self.seconds if self.seconds > 0 else 0.0
        short = f' ({len(self.incomplete)} incomplete)' if self.incomplete else ''
        return (f'{self.count("done")} extracted, {self.count("skipped")} already done'
                f'{short}, {self.count("failed")} failed; {self.frames_done} frames in '
                f'{self.seconds:.1f} s ({fps:.1f} frames/s)')


class PoseExtractor:
    """One video's frames to per-person poses.

    Args:
        pose (callable): ``pose(images, boxes) -> [PosePrediction]``, e.g.
            :class:`~.inference.BatchTopdownPose`.
        detector (callable, optional): ``detector(images) -> [(n, 5) boxes]``,
            e.g. :class:`~.inference.PersonDetector`.
        boxes (BoxTable, optional): Precomputed boxes instead of a detector.
        chunk (int): Frames decoded and processed together; bounds memory.
        max_persons (int, optional): Most boxes posed per frame (highest score
            first); None keeps all.
    """

    def __init__(self, pose: Callable, detector: Optional[Callable] = None,
                 boxes: Optional[BoxTable] = None, chunk: int = 32,
                 max_persons: Optional[int] = None):
        if (detector is None) == (boxes is None):
            raise ValueError('give exactly one of detector and boxes')
        self.pose, self.detector, self.boxes = pose, detector, boxes
        self.chunk = int(chunk)
        self.max_persons = max_persons

    def extract(self, inp: VideoInput, on_frames: Optional[Callable[[int], None]] = None
                ) -> dict:
        """Poses of every frame of one video.

        Args:
            inp (VideoInput): The video.
            on_frames (callable, optional): Called with the number of frames
                after each chunk (for progress).

        Returns:
            dict: ``frame (N,), keypoints (N, K, 2), scores (N, K), boxes (N, 4)
            xyxy, box_scores (N,)`` arrays, and ``total_frames``, ``img_shape``,
            ``decoded_frames`` and ``expected_frames`` (see
            :func:`expected_frame_count`; fewer decoded means frames were lost).

        Raises:
            FrameSourceError: the video cannot be decoded at all.
        """
        table = self.boxes.for_video(inp.id) if self.boxes is not None else None
        parts = dict(frame=[], keypoints=[], scores=[], boxes=[], box_scores=[])
        total, shape, decoded = 0, None, 0
        expected = expected_frame_count(inp.path)
        # An unreadable frame file is skipped and counted, as a cut video is. The next
        # frames decode in a background thread while a chunk's networks run (the same
        # frames; a decoder's error is raised here, at the frame where it occurred).
        for frames in chunked(iter_frames(inp.path, on_bad='skip', prefetch=2), self.chunk):
            images = [f.image for f in frames]
            if shape is None:
                shape = tuple(int(x) for x in images[0].shape[:2])
            if self.detector is not None:
                boxes = self.detector(images)
            else:
                empty = np.zeros((0, 5), np.float32)
                boxes = [table.get(f.index, empty) for f in frames]
            if self.max_persons is not None:
                boxes = [b[:self.max_persons] for b in boxes]
            for f, pred in zip(frames, self.pose(images, boxes)):
                if len(pred):
                    parts['frame'].append(np.full(len(pred), f.index, np.int64))
                    parts['keypoints'].append(pred.keypoints)
                    parts['scores'].append(pred.keypoint_scores)
                    parts['boxes'].append(pred.bboxes)
                    parts['box_scores'].append(pred.bbox_scores)
            total = frames[-1].index + 1
            decoded += len(frames)
            if on_frames is not None:
                on_frames(len(frames))
        k = getattr(self.pose, 'num_keypoints', 17)
        empty = dict(frame=np.zeros(0, np.int64), keypoints=np.zeros((0, k, 2), np.float32),
                     scores=np.zeros((0, k), np.float32), boxes=np.zeros((0, 4), np.float32),
                     box_scores=np.zeros(0, np.float32))
        out = {name: np.concatenate(v) if v else empty[name] for name, v in parts.items()}
        out.update(total_frames=total, img_shape=shape, decoded_frames=decoded,
                   expected_frames=expected)
        return out


def _paths(work_dir: str, video_id: str) -> Tuple[str, str]:
    base = osp.join(work_dir, *video_id.split('/'))
    return base + '.json', base + '.meta.json'


@dataclass
class ExtractOutputs:
    """Where one extraction run writes (:func:`extraction_outputs`).

    Attributes:
        to_pkl (bool): ``out`` is a skeleton annotation (``*.pkl``); else a
            folder of per-video AlphaPose results.
        work_dir (str): the per-video results and the manifest.
        out_pkl (str | None): the annotation this run writes (a shard's own,
            ``<out>.shard-I-of-N.pkl``); None for a folder ``out``.
        manifest_name (str): ``manifest.json``, or the shard's
            ``manifest.shard-I-of-N.json``.
    """

    to_pkl: bool
    work_dir: str
    out_pkl: Optional[str]
    manifest_name: str


def extraction_outputs(out: str, work_dir: Optional[str] = None,
                       shard: Optional[Tuple[int, int]] = None) -> ExtractOutputs:
    """The outputs of ``extract_poses.py --out OUT [--work-dir W] [--shard I/N]``.

    A ``*.pkl`` ``out`` keeps its per-video results in ``work_dir`` (default
    ``<out>_poses``); a folder ``out`` holds them itself. Each shard writes its
    own manifest and annotation, so shards of one job can run at once.

    Raises:
        ExtractInputError: ``work_dir`` given with a folder ``out``.
    """
    to_pkl = out.endswith(('.pkl', '.pickle'))
    if not to_pkl and work_dir:
        raise ExtractInputError('--work-dir is for --out *.pkl; with a folder --out the '
                                'results go there')
    tag = '' if shard is None else f'.shard-{shard[0]}-of-{shard[1]}'
    if not to_pkl:
        return ExtractOutputs(False, out, None, f'manifest{tag}.json')
    out_pkl = out if shard is None else f'{osp.splitext(out)[0]}{tag}.pkl'
    return ExtractOutputs(True, work_dir or osp.splitext(out)[0] + '_poses', out_pkl,
                          f'manifest{tag}.json')


def extraction_models(pose_config: str, pose_checkpoint: str, *, boxes: Optional[str] = None,
                      det_config: Optional[str] = None, det_checkpoint: Optional[str] = None,
                      device: str = 'cpu', backend: str = 'torch', det_score_thr: float = 0.5,
                      det_cat_id: int = 0, det_batch_size: int = 1, pose_batch_size: int = 1,
                      frame_base: int = 0, det_onnx: Optional[str] = None,
                      pose_onnx: Optional[str] = None, video_ids: Sequence[str] = (),
                      all_ids: Optional[Sequence[str]] = None,
                      note: Callable[[str], None] = lambda line: print(line, file=sys.stderr)):
    """The person boxes (a ``--boxes`` table or a detector) and the pose model
    of ``extract_poses.py``'s options, built in that order.

    A boxes table is read first and its notes on ``video_ids`` (and
    ``all_ids``, every input's id, this shard's or not) go to ``note``
    (:meth:`BoxTable.input_notes`).

    Returns:
        tuple: ``(BoxTable | None, PersonDetector | None, BatchTopdownPose)``.
    """
    from .boxes import read_boxes
    from .inference import BatchTopdownPose, PersonDetector
    table = detector = None
    if boxes:
        table = read_boxes(boxes, score_thr=det_score_thr, frame_base=frame_base)
        for line in table.input_notes(list(video_ids), all_ids):
            note(line)
    if det_config:
        detector = PersonDetector(det_config, det_checkpoint, device=device,
                                  score_thr=det_score_thr, category=det_cat_id,
                                  batch_size=det_batch_size, backend=backend,
                                  onnx_file=det_onnx)
    pose = BatchTopdownPose(pose_config, pose_checkpoint, device=device,
                            batch_size=pose_batch_size, backend=backend, onnx_file=pose_onnx)
    return table, detector, pose


def run_extraction(inputs: Sequence[VideoInput], extractor: PoseExtractor, work_dir: str,
                   fprint: dict, overwrite: bool = False, progress: bool = True,
                   manifest_name: str = 'manifest.json', strict: bool = False
                   ) -> ExtractSummary:
    """Extract every input into ``work_dir``, skipping those done before.

    Args:
        inputs (list[VideoInput]): The videos.
        extractor (PoseExtractor): The models.
        work_dir (str): Where ``<id>.json`` (AlphaPose results) and
            ``<id>.meta.json`` (the done marker) go, and the manifest.
        fprint (dict): :func:`~.fingerprint.fingerprint` of this run; a done
            video with another one is an error unless ``overwrite``.
        overwrite (bool): Redo every video.
        progress (bool): Show a progress bar (videos, frames/s).
        manifest_name (str): The manifest's file name under ``work_dir``.
        strict (bool): An incomplete video (fewer frames decoded than it has:
            a cut file, unreadable frame files) fails instead of being kept
            with a warning.

    Returns:
        ExtractSummary: per input, done / skipped / failed. A failed video
        (it cannot be decoded) is reported and the others go on. An
        incomplete one is warned about on stderr, by file with both counts,
        and flagged (``incomplete``) in its marker, the manifest and, through
        :func:`result_jobs`, its annotation.

    Raises:
        ExtractInputError: ``work_dir`` holds results made with other models,
            boxes or settings (and ``overwrite`` is off).
    """
    # Only what a dead run left: another shard may be writing into this work dir now.
    jobs.open_work_dir(work_dir, _TMP_PREFIX)
    summary, todo = _plan(inputs, work_dir, fprint, overwrite)
    bar = jobs.progress_bar(len(todo), 'video', 'extracting', progress and bool(todo),
                            dynamic_ncols=True)
    t_run = time.perf_counter()
    tick = _frame_counter(bar, t_run)
    try:
        for inp, r in todo:
            _extract_one(inp, r, extractor, work_dir, fprint, strict, bar, tick)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        summary.seconds = time.perf_counter() - t_run
        _write_manifest(work_dir, manifest_name, summary, fprint)
    return summary


def _plan(inputs, work_dir, fprint, overwrite):
    """The summary (a result per input: skipped, or pending) and the pending ``(input,
    result)`` pairs; a video done with another fingerprint stops the run."""
    todo, summary = [], ExtractSummary()
    for inp in inputs:
        res_path, meta_path = _paths(work_dir, inp.id)
        meta = None if overwrite else jobs.load_record(meta_path)
        if meta is not None and osp.isfile(res_path):
            if meta.get('fingerprint') != fprint:
                key = jobs.first_difference(meta.get('fingerprint') or {}, fprint) or '?'
                raise ExtractInputError(
                    f'{meta_path}: {inp.id} was extracted with another {key}; pass '
                    '--overwrite to redo it or choose another --work-dir')
            r = VideoResult(inp.id, 'skipped', int(meta['frames']), int(meta['persons']),
                            tuple(meta['img_shape']) if meta.get('img_shape') else None,
                            result=res_path, decoded_frames=meta.get('decoded_frames'),
                            expected_frames=meta.get('expected_frames'))
        else:
            r = VideoResult(inp.id, 'pending', result=res_path)
            todo.append((inp, r))
        summary.results.append(r)
    return summary, todo


def _frame_counter(bar, t_run):
    """``tick(n)``: count ``n`` more frames and show the frames/s on the bar."""
    frames_run = [0]

    def tick(n):
        frames_run[0] += n
        if bar is not None:
            dt = time.perf_counter() - t_run
            bar.set_postfix(frames=frames_run[0], fps=f'{frames_run[0] / max(dt, 1e-9):.1f}',
                            refresh=True)
    return tick


def _extract_one(inp, r, extractor, work_dir, fprint, strict, bar, tick):
    """Extract one video and write its results, then its marker; or mark it failed."""
    t0 = time.perf_counter()
    try:
        out = extractor.extract(inp, on_frames=tick)
        short = _shortfall(inp.path, out['decoded_frames'], out['expected_frames'])
        if short and strict:
            raise FrameSourceError(f'{short} (--strict)')
    except FrameSourceError as e:
        r.status, r.error, r.result = 'failed', str(e), None
        if bar is not None:
            bar.write(f'error: {e}')
    else:
        if short:
            jobs.note(bar, f'warning: {short}; kept, flagged incomplete', file=sys.stderr)
        _save(inp, r, out, work_dir, fprint, t0)
    r.seconds = time.perf_counter() - t0


def _save(inp, r, out, work_dir, fprint, t0):
    """Write a video's AlphaPose results, then the marker that says it is done."""
    res_path, meta_path = _paths(work_dir, inp.id)
    r.decoded_frames, r.expected_frames = out['decoded_frames'], out['expected_frames']
    recs = alphapose_records(out['frame'], out['keypoints'], out['scores'],
                             out['boxes'], out['box_scores'])
    atomic_dump_json(recs, res_path, separators=(',', ':'))
    r.status, r.frames, r.persons = 'done', out['total_frames'], len(recs)
    r.img_shape = out['img_shape']
    r.seconds = time.perf_counter() - t0
    # The marker goes last: a video counts as done only once its
    # results are complete on disk.
    atomic_dump_json(dict(video=inp.id, source=osp.abspath(inp.path),
                          frames=r.frames, persons=r.persons,
                          img_shape=list(r.img_shape), seconds=round(r.seconds, 3),
                          decoded_frames=r.decoded_frames,
                          expected_frames=r.expected_frames,
                          fingerprint=fprint), meta_path, indent=1)


def _write_manifest(work_dir: str, name: str, summary: ExtractSummary, fprint: dict) -> None:
    videos = {}
    for r in summary.results:
        if r.status == 'pending':  # interrupted before this video
            continue
        videos[r.id] = dict(status='failed' if r.status == 'failed' else 'done',
                            frames=r.frames, persons=r.persons,
                            img_shape=list(r.img_shape) if r.img_shape else None,
                            result=osp.relpath(r.result, work_dir) if r.result else None,
                            error=r.error, incomplete=r.incomplete)
    atomic_dump_json(dict(version=MANIFEST_VERSION, fingerprint=fprint, videos=videos),
                     osp.join(work_dir, name), indent=1)


def result_jobs(summary: ExtractSummary, labels: Dict[str, Optional[int]]):
    """Bridge jobs (:class:`~lowlight_mm.bridge.skeleton.VideoJob`) of the videos done.

    Args:
        summary (ExtractSummary): From :func:`run_extraction`.
        labels (dict): ``video id -> label`` (None: -1, unlabelled).

    Returns:
        list[VideoJob]: with ``img_shape`` and ``total_frames`` from the decode;
        an incomplete video's annotation gets ``incomplete: {decoded_frames,
        expected_frames}``.
    """
    out = []
    for r in summary.results:
        if r.status in ('done', 'skipped'):
            lab = labels.get(r.id)
            out.append(VideoJob(r.result, r.id, -1 if lab is None else int(lab),
                                tuple(r.img_shape), r.frames,
                                extra=dict(incomplete=r.incomplete) if r.incomplete
                                else None))
    return out


def write_skeleton_annotation(summary: ExtractSummary, labels: Dict[str, Optional[int]],
                              out_pkl: str, split_name: str, errors: List[str], *,
                              num_person: int = 2, short_side: Optional[int] = None,
                              tracker: str = 'hungarian', max_gap: int = 10,
                              score_thr: Optional[float] = None, filter_mode: str = 'zero',
                              drop_empty: bool = False, check: bool = False) -> int:
    """Build the MMAction2 skeleton annotation from the per-video results, and write it.

    The bridge tracks each video's people (:func:`~lowlight_mm.bridge.skeleton.convert_videos`,
    with the package's tracker), keeps ``num_person``, scales to ``short_side``
    and applies the ``score_thr`` keypoint filter; the pkl holds one split, ``split_name``.
    A summary line is printed, with a note naming the videos without any
    person, and with ``check`` the shapes ``PoseDataset`` loads.

    Args:
        summary (ExtractSummary): From :func:`run_extraction`.
        labels (dict): ``video id -> label``, as for :func:`result_jobs`.
        out_pkl (str): The annotation file.
        split_name (str): Its one split.
        errors (list[str]): Videos that could not be converted are appended.
        num_person, short_side, tracker, max_gap, drop_empty: The bridge's
            options (``extract_poses.py --num-person`` ...).
        score_thr (float, optional), filter_mode (str): The conversion-time
            keypoint filter (``--score-thr``, ``--filter-mode``; see
            :func:`~lowlight_mm.apis.skeleton_conversion.keypoint_filter`).
        check (bool): Load the pkl through ``PoseDataset`` and the ST-GCN
            test pipeline (imports mmaction2).

    Returns:
        int: videos written (0: nothing written).
    """
    anns, stats, conv_errors = convert_videos(
        result_jobs(summary, labels), progress=False, drop_empty=drop_empty,
        num_person=num_person, short_side=short_side, use_track_ids=False,
        tracker=dict(method=tracker, max_gap=max_gap),
        keypoint_filter=keypoint_filter(score_thr, filter_mode))
    errors.extend(conv_errors)
    if not anns:
        return 0
    write_annotations(anns, out_pkl, {split_name: [a['frame_dir'] for a in anns]})
    print(f'wrote {out_pkl}: {stats.summary()}')
    if stats.empty_videos:
        names = ', '.join(stats.empty_names[:20]) + (', ...' if stats.empty_videos > 20 else '')
        print(f'note: {stats.empty_videos} video(s) had no person: {names}')
    if check:
        for frame_dir, shape, lab in check_annotations(out_pkl, split_name, num_person):
            print(f'check: {frame_dir}: inputs {shape} (num_clips, M, T, V, C), label {lab}')
    return len(anns)
