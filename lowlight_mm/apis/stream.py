"""Online recognition: camera or video frames to people, poses and actions, per frame.

::

    rec = ActionStream(det=PersonDetector(...), pose=BatchTopdownPose(...),
                       action=('configs/action/stgcn_toy5-keypoint-2d.py', 'stgcn.pth'),
                       thresholds='thresholds.json')
    for event in rec('video.mp4'):       # or a camera index, a folder, BGR arrays
        print(event['frame'], [(t['id'], t['action']) for t in event['tracks']])

Per frame: person boxes (the detector every ``det_every`` frames, and on the
frame after a track is lost or its pose is too weak to box; in between, each
track's box follows its previous pose, as mmdeploy's and rtmlib's
PoseTracker do; on detection frames detections and followed boxes are merged
by NMS); every person through the pose model in one forward pass; an online
tracker with the bridge's rule (:class:`lowlight_mm.bridge.tracking.OnlineTracker`);
a ring buffer of the last ``window`` frames per track; and every ``stride``
frames the skeleton recogniser on each track's window. The window goes
through the recogniser's own test pipeline, as ``tools/test.py`` would run it
on that clip, with the given ``thresholds`` in its
:class:`~lowlight_mm.action.KeypointScoreFilter` (replacing the config's
threshold, or added after ``PreNormalize2D``). Class probabilities are
smoothed over time (exponential moving average).

Each call starts a :class:`StreamSession`: state lives there, not on the
:class:`ActionStream`, so streams can be interleaved.

Each event::

    {'frame': int, 'time': float seconds,
     'tracks': [{'id': int, 'bbox': [x1, y1, x2, y2], 'keypoints': [[x, y]] * 17,
                 'scores': [17 floats], 'action': str | None,
                 'action_prob': float | None, 'velocity': [vx, vy] px/s,
                 'action_age': int frames since the last action update (-1: none yet)}],
     'timing': {'decode', 'detect', 'pose', 'track', 'action', 'total': ms}}
"""
import time
from collections import OrderedDict
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..bridge.detections import keypoint_boxes, sanitize, xyxy_to_xywh
from ..bridge.tracking import OnlineTracker
from ..datasets.arid import ARID5_NAMES, ARID5_NTU60
from ..utils.pipelines import find_pipeline
from .inference import BatchTopdownPose, Frame, PersonDetector, init_upstream, iter_frames

__all__ = ['ActionStream', 'StreamSession', 'ActionModel', 'ARID5_NTU60_SUBSET',
           'ARID5_NAMES', 'STAGES', 'boxes_from_keypoints', 'nms']

#: NTU-60 indices of the five ARID-5 classes, in ARID-5 order, and their names.
ARID5_NTU60_SUBSET = ARID5_NTU60
STAGES = ('decode', 'detect', 'pose', 'track', 'action')


def boxes_from_keypoints(keypoints: np.ndarray, scores: np.ndarray, img_shape,
                         min_score: float = 0.5, min_joints: float = 0.5,
                         scale: float = 1.25) -> Tuple[np.ndarray, np.ndarray]:
    """Boxes around poses, for following people between detections (mmdeploy's rule).

    The box of each pose's confident joints (score >= ``min_score``), grown by
    ``scale`` about its centre and clipped to the image. A pose with fewer
    than ``min_joints`` of its joints confident gives no box: it is flagged,
    and the stream runs the detector on the next frame.

    Args:
        keypoints (np.ndarray): ``(n, V, 2)``.
        scores (np.ndarray): ``(n, V)``.
        img_shape (tuple): ``(h, w)``; continuous xyxy coordinates are clipped
            to ``[0, w]`` and ``[0, h]``.
        min_score (float): Least score of a joint the box is built from.
        min_joints (float): Least fraction of confident joints for a box.
        scale (float): Width and height factor about the box centre.

    Returns:
        tuple: ``(n, 5)`` float32 xyxy boxes with the mean confident-joint
        score as their score (zeros where not ok), and the ``(n,)`` bool ok mask.
    """
    n, v = scores.shape[:2] if len(scores) else (0, 0)
    out = np.zeros((n, 5), np.float32)
    if n == 0:
        return out, np.zeros(0, bool)
    use = scores >= min_score
    ok = use.sum(1) >= max(1, int(np.ceil(min_joints * v)))
    box = keypoint_boxes(keypoints, use)
    lo, hi = box[:, :2], box[:, 2:]
    center, half = (lo + hi) / 2, (hi - lo) * (scale / 2)
    h, w = img_shape
    box = np.concatenate([center - half, center + half], 1)
    box[:, [0, 2]] = box[:, [0, 2]].clip(0, w)
    box[:, [1, 3]] = box[:, [1, 3]].clip(0, h)
    conf = np.where(use, scores, 0).sum(1) / np.maximum(use.sum(1), 1)
    out[ok, :4], out[ok, 4] = box[ok], conf[ok]
    return out, ok


def nms(boxes: np.ndarray, iou_thr: float = 0.5) -> np.ndarray:
    """Greedy non-maximum suppression, highest score first.

    Args:
        boxes (np.ndarray): ``(n, 5)`` xyxy + score.
        iou_thr (float): A box overlapping a kept one by more is dropped.

    Returns:
        np.ndarray: Indices of the kept boxes, by descending score (ties in
        input order).
    """
    order = np.argsort(-boxes[:, 4], kind='stable')
    area = np.clip(boxes[:, 2] - boxes[:, 0], 0, None) * np.clip(boxes[:, 3] - boxes[:, 1], 0,
                                                                  None)
    keep = []
    while len(order):
        i, rest = order[0], order[1:]
        keep.append(int(i))
        iw = np.clip(np.minimum(boxes[i, 2], boxes[rest, 2]) -
                     np.maximum(boxes[i, 0], boxes[rest, 0]), 0, None)
        ih = np.clip(np.minimum(boxes[i, 3], boxes[rest, 3]) -
                     np.maximum(boxes[i, 1], boxes[rest, 1]), 0, None)
        inter = iw * ih
        iou = inter / np.maximum(area[i] + area[rest] - inter, 1e-12)
        order = rest[iou <= iou_thr]
    return np.asarray(keep, np.int64)


def _find_pipeline(dataset_cfg):
    try:
        return find_pipeline(dataset_cfg)[1]
    except KeyError:
        raise KeyError('the recogniser config has no test_dataloader.dataset.pipeline') from None


class ActionModel:
    """An MMAction2 skeleton recogniser over one person's window, several at once.

    Args:
        model: An ``nn.Module`` from ``mmaction.apis.init_recognizer``, or a
            ``(config, checkpoint)`` pair.
        thresholds: None (the config's own pipeline), a float, a thresholds
            JSON path (``fit_threshold.py``) or a ``KeypointScoreFilter``
            threshold dict. A given threshold replaces the threshold of the
            pipeline's ``KeypointScoreFilter`` (the shipped configs hold one at
            0, no filter), or adds a filter after ``PreNormalize2D`` when the
            pipeline has none. :attr:`filter_note` says which is in force.
        device (str): Torch device for a model built here.
    """

    def __init__(self, model, thresholds=None, device: str = 'cpu'):
        import copy

        import torch.nn as nn
        from mmengine.dataset import Compose
        from mmengine.registry import DefaultScope
        source = 'the recogniser'
        if not isinstance(model, nn.Module):
            from mmaction.apis import init_recognizer
            config, checkpoint = model
            source = str(config)
            model = init_upstream(init_recognizer, config, checkpoint, device=device)
        self.model = model.eval()
        pipeline = copy.deepcopy(list(_find_pipeline(self.model.cfg.test_dataloader.dataset)))
        at = next((i for i, t in enumerate(pipeline) if t.get('type') == 'KeypointScoreFilter'),
                  None)
        if thresholds is not None:
            spec = dict(file=thresholds) if isinstance(thresholds, str) else thresholds
            given = f'threshold {_describe(spec)} (given)'
            if at is not None:
                old = pipeline[at].get('threshold')
                pipeline[at] = dict(pipeline[at], threshold=spec)
                self.filter_note = f'keypoint filter: {given}, replacing the config\'s ' \
                                   f'{_describe(old)} ({source})'
            else:
                at = next((i + 1 for i, t in enumerate(pipeline)
                           if t.get('type') == 'PreNormalize2D'), 0)
                pipeline.insert(at, dict(type='KeypointScoreFilter', threshold=spec))
                self.filter_note = f'keypoint filter: {given}, added after PreNormalize2D'
        elif at is not None:
            self.filter_note = (f'keypoint filter: the config\'s threshold '
                                f'{_describe(pipeline[at].get("threshold"))} ({source})')
        else:
            self.filter_note = f'keypoint filter: none (no threshold given; {source} has none)'
        self.pipeline_cfg = pipeline
        with DefaultScope.overwrite_default_scope(self.model.cfg.get('default_scope',
                                                                     'mmaction')):
            self.pipeline = Compose(pipeline)

    @property
    def num_outputs(self) -> int:
        """Scores per window: the head's classes, or its class subset's size."""
        head = self.model.cls_head
        subset = getattr(head, 'class_subset', None)
        return len(subset) if subset is not None else int(head.num_classes)

    def __call__(self, windows: Sequence[tuple], img_shape) -> np.ndarray:
        """Class scores of each window.

        Args:
            windows (list[tuple]): ``(keypoint (M, T, V, 2), keypoint_score
                (M, T, V))`` float32 arrays.
            img_shape (tuple): ``(h, w)`` of the frames.

        Returns:
            np.ndarray: ``(len(windows), num_outputs)`` scores (the model's
            softmax, averaged over its test clips).
        """
        import torch
        from mmengine.dataset import pseudo_collate
        if not windows:
            return np.zeros((0, 0), np.float32)
        items = []
        for kp, sc in windows:
            h, w = int(img_shape[0]), int(img_shape[1])
            items.append(self.pipeline(dict(
                frame_dir='', label=-1, img_shape=(h, w), original_shape=(h, w),
                start_index=0, modality='Pose', total_frames=int(kp.shape[1]),
                # copies: PreNormalize2D normalises in place, and the caller's
                # arrays must come back as they went in
                keypoint=np.array(kp, np.float32), keypoint_score=np.array(sc, np.float32))))
        with torch.no_grad():
            out = self.model.test_step(pseudo_collate(items))
        return np.stack([o.pred_score.cpu().numpy() for o in out]).astype(np.float32)


def _describe(spec) -> str:
    if isinstance(spec, dict):
        return ', '.join(f'{k}={v}' for k, v in spec.items())
    return repr(spec)


class _Track:
    __slots__ = ('frames', 'box', 'center', 't_last', 'velocity', 'probs', 'last_action')

    def __init__(self):
        self.frames: 'OrderedDict[int, tuple]' = OrderedDict()
        self.box = None
        self.center = None
        self.t_last = None
        self.velocity = np.zeros(2, np.float64)
        self.probs = None
        self.last_action = None


class ActionStream:
    """Frames in, per-frame events out (module docstring for the schema).

    The object holds the models and settings only. Each call (or
    :meth:`session`) starts a :class:`StreamSession` with its own tracker,
    buffers, statistics and timings, so two cameras can be run through one
    ``ActionStream`` at once, interleaved, without mixing their tracks.

    Args:
        det: A person detector: :class:`~.inference.PersonDetector`, any
            callable ``det(images) -> [(n, 5) xyxy + score]``, a
            ``(config, checkpoint)`` pair, or None when ``boxes_hook`` gives
            every box.
        pose: :class:`~.inference.BatchTopdownPose`, a callable
            ``pose(images, boxes) -> [PosePrediction]``, or ``(config, checkpoint)``.
        action: :class:`ActionModel`, an mmaction recogniser, a ``(config,
            checkpoint)`` pair, or None (poses and tracks only).
        thresholds: Keypoint score threshold for the recogniser (see
            :class:`ActionModel`: it overrides the config's filter); with an
            ActionModel given, set it there instead (an error here).
        labels (list[str], optional): Class names, in the order of the
            (subset) scores; default ARID-5's names when ``class_subset`` is
            ARID-5, else ``'class <i>'``.
        class_subset (list[int], optional): Score indices to keep (e.g.
            :data:`ARID5_NTU60_SUBSET` on an NTU-60 model); the kept scores
            are renormalised to sum to 1. An index beyond the recogniser's
            outputs is an error (a head that already gives the subset's
            scores, like the ARID-5 config's, needs none).
        det_every (int): Run the detector every k-th frame (5: mmdeploy's and
            rtmlib's PoseTracker interval); in between, boxes follow the
            previous poses (:func:`boxes_from_keypoints`), and the detector
            runs on the next frame whenever a track is lost or its pose has
            too few confident joints for a box.
        merge_iou (float, optional): On detection frames, detections and the
            boxes that follow tracks are merged by NMS at this IoU; None takes
            the detections alone (precomputed boxes for every frame).
        follow (dict, optional): :func:`boxes_from_keypoints` arguments
            (``min_score``, ``min_joints``, ``scale``).
        window (int): T, frames in each track's ring buffer.
        stride (int): Run the recogniser every s-th frame.
        min_frames (int, optional): Frames a track needs in its window for an
            action; default ``window // 2``.
        smoothing (float): Weight of a new score in the moving average (1: none).
        max_gap (int): Frames a track may miss and keep its id.
        tracker (dict, optional): Other :class:`OnlineTracker` arguments.
        boxes_hook (callable, optional): ``hook(frame_index, boxes) -> boxes``
            applied to each detection frame's boxes (benchmarks use it to put
            rendered boxes in after a random detector ran).
        max_persons (int, optional): Most persons posed per frame, the
            highest-scoring ones.
        fps (float, optional): For times of folders and arrays (default 30).
        device (str): Torch device for models built here.
        backend (str): ``'torch'`` or ``'onnxruntime'`` for a detector or pose
            model built here from a ``(config, checkpoint)`` pair.
        flip_test (bool): Flip test of a pose model built here (off online:
            it doubles the pose cost; docs/video_actions.md has its accuracy).
    """

    def __init__(self, det=None, pose=None, action=None, thresholds=None, *,
                 labels: Optional[Sequence[str]] = None,
                 class_subset: Optional[Sequence[int]] = None, det_every: int = 5,
                 merge_iou: Optional[float] = 0.5, follow: Optional[dict] = None,
                 window: int = 48, stride: int = 8, min_frames: Optional[int] = None,
                 smoothing: float = 0.5, max_gap: int = 10, tracker: Optional[dict] = None,
                 boxes_hook: Optional[Callable] = None, max_persons: Optional[int] = None,
                 fps: Optional[float] = None, device: str = 'cpu', backend: str = 'torch',
                 flip_test: bool = False):
        if pose is None:
            raise ValueError('ActionStream needs a pose model')
        if det is None and boxes_hook is None:
            raise ValueError('ActionStream needs a detector (or a boxes_hook giving boxes)')
        if isinstance(det, (tuple, list)):
            det = PersonDetector(*det, device=device, backend=backend)
        if isinstance(pose, (tuple, list)):
            pose = BatchTopdownPose(*pose, device=device, backend=backend, flip_test=flip_test)
        if isinstance(action, ActionModel):
            if thresholds is not None:
                raise ValueError('thresholds is set on the ActionModel given, not here '
                                 '(ActionModel(model, thresholds=...))')
        elif action is not None:
            action = ActionModel(action, thresholds, device=device)
        for name, v in (('det_every', det_every), ('window', window), ('stride', stride)):
            if int(v) < 1:
                raise ValueError(f'{name} must be >= 1, got {v}')
        if not 0 < smoothing <= 1:
            raise ValueError(f'smoothing must be in (0, 1], got {smoothing}')
        self.det, self.pose, self.action = det, pose, action
        self.class_subset = None if class_subset is None else [int(i) for i in class_subset]
        if self.class_subset is not None and isinstance(action, ActionModel):
            n = action.num_outputs
            if max(self.class_subset) >= n or len(self.class_subset) == n:
                raise ValueError(
                    f'class_subset {self.class_subset} picks from a recogniser with {n} '
                    f'outputs: a class subset applies to a larger (e.g. 60-way NTU-60) head; '
                    f'this head already gives {n} scores (drop the subset, keep the labels)')
        if labels is None and self.class_subset is not None and \
                tuple(self.class_subset) == ARID5_NTU60_SUBSET:
            labels = ARID5_NAMES
        self.labels = None if labels is None else list(labels)
        self.det_every, self.window, self.stride = int(det_every), int(window), int(stride)
        self.merge_iou = None if merge_iou is None else float(merge_iou)
        self.follow = dict(follow or {})
        self.min_frames = max(1, self.window // 2) if min_frames is None else int(min_frames)
        self.smoothing = float(smoothing)
        self.max_gap = int(max_gap)
        self.tracker_kw = dict(tracker or {})
        self.boxes_hook, self.max_persons, self.fps = boxes_hook, max_persons, fps
        self.last_session: Optional['StreamSession'] = None

    def session(self) -> 'StreamSession':
        """A new stream state (tracks, buffers, statistics) over these models."""
        self.last_session = StreamSession(self)
        return self.last_session

    def __call__(self, frames: Union[str, int, Iterator, Sequence]) -> Iterator[dict]:
        """Events of a new session, one per frame that decodes (module docstring).

        Args:
            frames: A video path, a camera index, a folder of images, or any
                iterable of ``(H, W, 3)`` BGR arrays (or :class:`Frame`); an
                item that is not an image is skipped and counted in
                ``stats['missing_frames']``.
        """
        return self.session().run(frames)

    # The latest session's state, for the common one-stream use.
    @property
    def stats(self) -> dict:
        """``stats`` of the latest session (see :class:`StreamSession`)."""
        return self.last_session.stats if self.last_session else _empty_stats()

    @property
    def timing_total(self) -> dict:
        """Summed stage milliseconds of the latest session."""
        return self.last_session.timing_total if self.last_session else \
            {k: 0.0 for k in STAGES}

    def probabilities(self, track_id: int) -> Optional[np.ndarray]:
        """The latest session's smoothed class probabilities of a live track."""
        return None if self.last_session is None else \
            self.last_session.probabilities(track_id)

    def _label(self, i: int) -> str:
        if self.labels is not None and i < len(self.labels):
            return str(self.labels[i])
        return f'class {i}'

    def _scores(self, raw: np.ndarray) -> np.ndarray:
        if self.class_subset is None:
            return raw
        sub = raw[:, self.class_subset]
        return sub / np.maximum(sub.sum(1, keepdims=True), 1e-12)


def _empty_stats() -> dict:
    return dict(frames=0, missing_frames=0, detections=0, action_runs=0,
                invalid_keypoints=0)


class StreamSession:
    """The state of one stream: tracker, per-track buffers, statistics, timings.

    Attributes:
        stats (dict): ``frames``, ``missing_frames`` (skipped or absent),
            ``detections`` (detector runs), ``action_runs`` and
            ``invalid_keypoints`` (non-finite or invalid joints zeroed by
            :func:`lowlight_mm.bridge.detections.sanitize`).
        timing_total (dict): Summed milliseconds per stage.
    """

    def __init__(self, stream: ActionStream):
        self.s = stream
        self.tracker = OnlineTracker(max_gap=stream.max_gap, **stream.tracker_kw)
        self.tracks: Dict[int, _Track] = {}
        self.first_frame = None
        self.prev_index = None
        self.follow: Dict[int, np.ndarray] = {}  # track id -> (5,) box for the next frame
        self.redetect = True
        self.prev_ids: set = set()
        self.v = getattr(stream.pose, 'num_keypoints', 17)
        self.stats = _empty_stats()
        self.timing_total = {k: 0.0 for k in STAGES}

    def run(self, frames) -> Iterator[dict]:
        """Events of ``frames`` (see :meth:`ActionStream.__call__`)."""
        source = frames if isinstance(frames, (str, int)) else iter(frames)
        it = iter_frames(source, on_bad='skip', fps=self.s.fps)
        while True:
            t0 = time.perf_counter()
            try:
                fr = next(it)
            except StopIteration:
                return
            yield self.step(fr, t0)

    def probabilities(self, track_id: int) -> Optional[np.ndarray]:
        """The smoothed class probabilities of a live track (None before its first action)."""
        tr = self.tracks.get(track_id)
        return None if tr is None or tr.probs is None else tr.probs.copy()

    def _boxes(self, fr: Frame) -> np.ndarray:
        s = self.s
        detect = self.redetect or not self.follow or \
            (fr.index - self.first_frame) % s.det_every == 0
        followed = np.stack(list(self.follow.values())) if self.follow else \
            np.zeros((0, 5), np.float32)
        if not detect:
            boxes = followed
        else:
            boxes = s.det([fr.image])[0] if s.det is not None else np.zeros((0, 5), np.float32)
            if s.boxes_hook is not None:
                boxes = s.boxes_hook(fr.index, boxes)
            boxes = np.asarray(boxes, np.float32).reshape(-1, 5)
            self.stats['detections'] += 1
            if len(followed) and s.merge_iou is not None:
                # mmdeploy's PoseTracker: detections and tracked boxes, one NMS
                both = np.concatenate([boxes, followed])
                boxes = both[nms(both, s.merge_iou)]
        boxes = np.asarray(boxes, np.float32).reshape(-1, 5)
        boxes = boxes[np.argsort(-boxes[:, 4], kind='stable')]
        if s.max_persons is not None:
            boxes = boxes[:s.max_persons]
        return boxes

    def step(self, fr: Frame, t0: Optional[float] = None) -> dict:
        """The event of one decoded frame (frames must come in increasing index order)."""
        s = self.s
        t0 = time.perf_counter() if t0 is None else t0
        t_dec = time.perf_counter()
        if self.first_frame is None:
            self.first_frame = fr.index
        if self.prev_index is not None and fr.index > self.prev_index + 1:
            self.stats['missing_frames'] += fr.index - self.prev_index - 1
        self.prev_index = fr.index
        self.stats['frames'] += 1
        shape = fr.image.shape[:2]

        boxes = self._boxes(fr)
        t_det = time.perf_counter()

        pred = s.pose([fr.image], [boxes])[0]
        kp = pred.keypoints.copy()
        sc = pred.keypoint_scores.copy()
        # as the bridge does offline: nothing invalid in a window, and counted
        self.stats['invalid_keypoints'] += int(sanitize(kp, sc))
        t_pose = time.perf_counter()

        ids = self._track(fr, pred.bboxes, kp, sc, shape)
        t_track = time.perf_counter()
        self._classify(fr, ids, shape)
        t_act = time.perf_counter()

        timing = dict(decode=(t_dec - t0) * 1e3, detect=(t_det - t_dec) * 1e3,
                      pose=(t_pose - t_det) * 1e3, track=(t_track - t_pose) * 1e3,
                      action=(t_act - t_track) * 1e3)
        for k, v in timing.items():
            self.timing_total[k] += v
        timing['total'] = (t_act - t0) * 1e3
        return dict(frame=int(fr.index), time=float(fr.time),
                    tracks=self._out_tracks(fr, ids, pred.bboxes, kp, sc),
                    timing={k: round(v, 3) for k, v in timing.items()})

    def _track(self, fr, xyxy, kp, sc, shape) -> np.ndarray:
        xywh = xyxy_to_xywh(xyxy)
        ids = self.tracker.step(fr.index, xywh, kp, sc)
        nxt, ok = boxes_from_keypoints(kp, sc, shape, **self.s.follow)
        self.follow = {}
        for j, tid in enumerate(ids.tolist()):
            tr = self.tracks.get(tid)
            if tr is None:
                tr = self.tracks[tid] = _Track()
            tr.frames[fr.index] = (kp[j], sc[j])
            while tr.frames and next(iter(tr.frames)) <= fr.index - self.s.window:
                tr.frames.popitem(last=False)
            center = (xyxy[j, :2] + xyxy[j, 2:]) / 2
            if tr.center is not None and fr.time > tr.t_last:
                v = (center - tr.center) / (fr.time - tr.t_last)
                tr.velocity = 0.5 * v + 0.5 * tr.velocity
            tr.center, tr.t_last, tr.box = center, fr.time, xyxy[j]
            if ok[j]:
                self.follow[tid] = nxt[j]
        for tid in [t for t in self.tracks if t not in self.tracker.tracks]:
            del self.tracks[tid]  # the tracker gave it up: so does the buffer
        # Detect again next frame when a track seen last frame went unmatched
        # (lost), or a pose has too few confident joints for a box.
        seen = set(ids.tolist())
        self.redetect = bool((self.prev_ids - seen) or not ok.all())
        self.prev_ids = seen
        return ids

    def _classify(self, fr, ids, shape):
        s = self.s
        if s.action is None or (fr.index - self.first_frame) % s.stride != s.stride - 1:
            return
        todo = [tid for tid in ids.tolist() if len(self.tracks[tid].frames) >= s.min_frames]
        if not todo:
            return
        raw = s.action([self._window(self.tracks[t], fr.index) for t in todo], shape)
        probs = s._scores(raw)
        self.stats['action_runs'] += 1
        for tid, p in zip(todo, probs):
            tr = self.tracks[tid]
            tr.probs = p if tr.probs is None else \
                s.smoothing * p + (1 - s.smoothing) * tr.probs
            tr.last_action = fr.index

    def _window(self, tr: _Track, frame: int):
        lo = max(0, frame - self.s.window + 1, self.first_frame)
        t = frame - lo + 1
        kp = np.zeros((1, t, self.v, 2), np.float32)
        sc = np.zeros((1, t, self.v), np.float32)
        for f, (k, c) in tr.frames.items():
            if f >= lo:
                kp[0, f - lo], sc[0, f - lo] = k, c
        return kp, sc

    def _out_tracks(self, fr, ids, xyxy, kp, sc) -> List[dict]:
        out = []
        for j, tid in enumerate(ids.tolist()):
            tr = self.tracks[tid]
            if tr.probs is not None:
                best = int(np.argmax(tr.probs))
                action, prob = self.s._label(best), float(tr.probs[best])
                age = fr.index - tr.last_action
            else:
                action, prob, age = None, None, -1
            out.append(dict(
                id=int(tid), bbox=[float(v) for v in xyxy[j]],
                keypoints=kp[j].astype(float).tolist(),
                scores=sc[j].astype(float).tolist(), action=action, action_prob=prob,
                velocity=[float(v) for v in tr.velocity], action_age=int(age)))
        return out
