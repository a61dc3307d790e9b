"""Online recognition: camera or video frames to people, poses and actions, per frame.

::

    rec = ActionStream(det=PersonDetector(...), pose=BatchTopdownPose(...),
                       action=('configs/action/stgcn_toy5-keypoint-2d.py', 'stgcn.pth'),
                       thresholds='thresholds.json')
    for event in rec('video.mp4'):       # or a camera index, a folder, BGR arrays
        print(event['frame'], [(t['id'], t['action']) for t in event['tracks']])

Per frame: person boxes (the detector every ``det_every`` frames, and on the
frame after a track is lost; in between, each track's box follows the track:
:mod:`lowlight_mm.apis.follow` has the rule); every person through the pose
model in one forward pass; an online tracker with the bridge's rule
(:class:`lowlight_mm.bridge.tracking.OnlineTracker`); a ring buffer of the
last ``window`` frames per track; and every ``stride`` frames the skeleton
recogniser on each track's window. The window goes through the recogniser's
own test pipeline, as ``tools/test.py`` would run it on that clip, with the
given ``thresholds`` in its :class:`~lowlight_mm.action.KeypointScoreFilter`
(replacing the config's threshold, or added after ``PreNormalize2D``). Class
probabilities are smoothed over time (exponential moving average) and named
by the checkpoint's classes (``meta['dataset_meta']['classes']``) unless
``labels`` are given.

Each call starts a :class:`StreamSession`: state lives there, not on the
:class:`ActionStream`, so streams can be interleaved.

Each event::

    {'frame': int, 'time': float seconds, 'detected': bool (the detector ran),
     'tracks': [{'id': int, 'bbox': [x1, y1, x2, y2], 'keypoints': [[x, y]] * 17,
                 'scores': [17 floats], 'action': str | None,
                 'action_prob': float | None, 'velocity': [vx, vy] px/s,
                 'action_age': int frames since the last action update (-1: none yet)}],
     'timing': {'decode', 'detect', 'pose', 'track', 'action', 'total': ms}}
"""
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Union

import numpy as np

from ..bridge.detections import sanitize, xyxy_to_xywh
from ..bridge.tracking import OnlineTracker
from ..datasets.arid import ARID5_NAMES, ARID5_NTU60
from ..utils.options import options_of
from .action_model import ActionModel
from .backends import ONNX_BACKENDS
from .follow import (FollowRule, Schedule, boxes_from_keypoints, follow_box,  # noqa: F401
                     merge_detections, nms, visible_fraction)
from .inference import BatchTopdownPose, Frame, PersonDetector, iter_frames

__all__ = ['ActionStream', 'StreamSession', 'ActionModel', 'Schedule', 'FollowRule',
           'Recognition', 'ARID5_NAMES', 'STAGES', 'boxes_from_keypoints', 'nms']

STAGES = ('decode', 'detect', 'pose', 'track', 'action')


@dataclass
class Recognition:
    """When and on what the recogniser runs.

    Attributes:
        window (int): T, frames in each track's ring buffer.
        stride (int): Run the recogniser every s-th frame.
        min_frames (int, optional): Frames a track needs in its window for an
            action; default ``window // 2``.
        smoothing (float): Weight of a new score in the moving average (1: none).
    """
    window: int = 48
    stride: int = 8
    min_frames: Optional[int] = None
    smoothing: float = 0.5

    def __post_init__(self):
        for name in ('window', 'stride'):
            if int(getattr(self, name)) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
        if not 0 < self.smoothing <= 1:
            raise ValueError(f'smoothing must be in (0, 1], got {self.smoothing}')
        self.window, self.stride = int(self.window), int(self.stride)
        self.min_frames = max(1, self.window // 2) if self.min_frames is None else \
            int(self.min_frames)

    @classmethod
    def of(cls, spec) -> 'Recognition':
        """A Recognition from None (the defaults), a dict of its fields, or itself."""
        return options_of(cls, spec, 'recognition')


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
            (subset) scores; default: the checkpoint's classes
            (:attr:`ActionModel.classes`, picked by ``class_subset``), else
            ARID-5's names when ``class_subset`` is ARID-5's, else ``'class <i>'``.
        class_subset (list[int], optional): Score indices to keep (e.g.
            :data:`lowlight_mm.datasets.arid.ARID5_NTU60` on an NTU-60 model);
            the kept scores are renormalised to sum to 1. An index beyond the
            recogniser's outputs is an error (a head that already gives the
            subset's scores, like the ARID-5 config's, needs none).
        schedule (Schedule | dict, optional): When the detector runs and how
            boxes follow their tracks (:class:`~.follow.Schedule`: ``det_every``
            5, ``merge_iou`` 0.3, ``max_persons``, ``follow``).
        recognition (Recognition | dict, optional): ``window`` 48, ``stride``
            8, ``min_frames``, ``smoothing`` 0.5.
        tracker (dict, optional): :class:`OnlineTracker` arguments (``max_gap``
            10: frames a track may miss and keep its id).
        boxes_hook (callable, optional): ``hook(frame_index, boxes) -> boxes``
            applied to each detection frame's boxes (benchmarks use it to put
            rendered boxes in after a random detector ran).
        fps (float, optional): For times of folders and arrays (default 30).
        build (dict, optional): How models given as ``(config, checkpoint)``
            are built: ``device`` ('cpu'), ``backend`` ('torch' or
            'onnxruntime' or 'onnxruntime-int8': detector and pose; the ONNX
            ones run the recogniser's network on ONNX Runtime, in float),
            ``flip_test`` (False: it doubles the pose cost; docs/video_actions.md
            has its accuracy) and ``threads`` (ONNX Runtime intra-op threads).
    """

    def __init__(self, det=None, pose=None, action=None, thresholds=None, *,
                 labels: Optional[Sequence[str]] = None,
                 class_subset: Optional[Sequence[int]] = None,
                 schedule: Union[None, dict, Schedule] = None,
                 recognition: Union[None, dict, Recognition] = None,
                 tracker: Optional[dict] = None, boxes_hook: Optional[Callable] = None,
                 fps: Optional[float] = None, build: Optional[dict] = None):
        build = dict(build or {})
        bad = sorted(set(build) - {'device', 'backend', 'flip_test', 'threads'})
        if bad:
            raise ValueError(f'build: unknown key(s) {bad}; expected device, backend, '
                             'flip_test, threads')
        device, backend = build.get('device', 'cpu'), build.get('backend', 'torch')
        threads = build.get('threads')
        if pose is None:
            raise ValueError('ActionStream needs a pose model')
        if det is None and boxes_hook is None:
            raise ValueError('ActionStream needs a detector (or a boxes_hook giving boxes)')
        if isinstance(det, (tuple, list)):
            det = PersonDetector(*det, device=device, backend=backend, threads=threads)
        if isinstance(pose, (tuple, list)):
            pose = BatchTopdownPose(*pose, device=device, backend=backend,
                                    flip_test=build.get('flip_test', False), threads=threads)
        if isinstance(action, ActionModel):
            if thresholds is not None:
                raise ValueError('thresholds is set on the ActionModel given, not here '
                                 '(ActionModel(model, thresholds=...))')
        elif action is not None:
            # the ONNX back-ends run the recogniser's network on ONNX Runtime too (float)
            action = ActionModel(action, thresholds, device=device, threads=threads,
                                 backend='onnxruntime' if backend in ONNX_BACKENDS else 'torch')
        self.det, self.pose, self.action = det, pose, action
        self.schedule = Schedule.of(schedule)
        self.recognition = Recognition.of(recognition)
        self.tracker_kw = dict(tracker or {})
        self.tracker_kw.setdefault('max_gap', 10)
        self.boxes_hook, self.fps = boxes_hook, fps
        self.class_subset = None if class_subset is None else [int(i) for i in class_subset]
        if self.class_subset is not None and isinstance(action, ActionModel):
            n = action.num_outputs
            if max(self.class_subset) >= n or len(self.class_subset) == n:
                raise ValueError(
                    f'class_subset {self.class_subset} picks from a recogniser with {n} '
                    f'outputs: a class subset applies to a larger (e.g. 60-way NTU-60) head; '
                    f'this head already gives {n} scores (drop the subset, keep the labels)')
        self.labels = None if labels is None else list(labels)
        self.labels_from = 'given' if labels is not None else None
        if self.labels is None and getattr(action, 'classes', None) is not None:
            names = action.classes
            self.labels = names if self.class_subset is None else \
                [names[i] for i in self.class_subset if i < len(names)]
            self.labels_from = 'the checkpoint'
        elif self.labels is None and self.class_subset is not None and \
                tuple(self.class_subset) == tuple(ARID5_NTU60):
            self.labels, self.labels_from = list(ARID5_NAMES), 'ARID-5'
        self.last_session: Optional['StreamSession'] = None

    def session(self) -> 'StreamSession':
        """A new stream state (tracks, buffers, statistics) over these models."""
        self.last_session = StreamSession(
            self.detect, self.pose, self.classify if self.action is not None else None,
            self.label, self.schedule, self.recognition, self.tracker_kw, self.fps,
            getattr(self.pose, 'num_keypoints', 17))
        return self.last_session

    def __call__(self, frames: Union[str, int, Iterator, Sequence],
                 prefetch: int = 2) -> Iterator[dict]:
        """Events of a new session, one per frame that decodes (module docstring).

        Args:
            frames: A video path, a camera index, a folder of images, or any
                iterable of ``(H, W, 3)`` BGR arrays (or :class:`Frame`); an
                item that is not an image is skipped and counted in
                ``stats['missing_frames']``.
            prefetch (int): Frames of a video file or folder decoded ahead in a
                background thread (:meth:`StreamSession.run`); 0: none.
        """
        return self.session().run(frames, prefetch=prefetch)

    def detect(self, image: np.ndarray, index: int) -> np.ndarray:
        """The detector's ``(n, 5)`` xyxy + score boxes of a frame, after ``boxes_hook``."""
        boxes = self.det([image])[0] if self.det is not None else np.zeros((0, 5), np.float32)
        if self.boxes_hook is not None:
            boxes = self.boxes_hook(index, boxes)
        return np.asarray(boxes, np.float32).reshape(-1, 5)

    def classify(self, windows: Sequence[tuple], img_shape) -> np.ndarray:
        """Class probabilities of windows: the recogniser's, cut to ``class_subset``, renormalised.

        Returns:
            np.ndarray: ``(len(windows), C)``.
        """
        raw = self.action(windows, img_shape)
        if self.class_subset is None:
            return raw
        sub = raw[:, self.class_subset]
        return sub / np.maximum(sub.sum(1, keepdims=True), 1e-12)

    def label(self, i: int) -> str:
        """The name of class ``i`` (``'class <i>'`` without names)."""
        if self.labels is not None and i < len(self.labels):
            return str(self.labels[i])
        return f'class {i}'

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


def _empty_stats() -> dict:
    return dict(frames=0, missing_frames=0, detections=0, redetections=0, action_runs=0,
                invalid_keypoints=0)


class _Track:
    __slots__ = ('frames', 'box', 'score', 'kp', 'sc', 'center', 't_last', 't_seen',
                 'velocity', 'confident', 'probs', 'last_action')

    def __init__(self):
        self.frames: 'OrderedDict[int, tuple]' = OrderedDict()
        # center, t_last: the last measured box (a detection, or moved by the
        # joints); t_seen: the last frame at all (box is that frame's)
        self.box = self.kp = self.sc = self.center = self.t_last = self.t_seen = None
        self.score = 1.0
        self.velocity = np.zeros(2, np.float64)
        self.confident = False
        self.probs = None
        self.last_action = None

    def predicted(self, t: float) -> np.ndarray:
        """The last box moved by the velocity to time ``t``, ``(4,)``."""
        d = self.velocity * max(t - self.t_seen, 0.0)
        return self.box + np.concatenate([d, d]).astype(np.float32)


class StreamSession:
    """The state of one stream: tracker, per-track buffers, statistics, timings.

    Built by :meth:`ActionStream.session` from the stream's parts; it knows
    nothing else of the stream.

    Args:
        detect (callable): ``detect(image, index) -> (n, 5)`` xyxy + score boxes.
        pose (callable): ``pose(images, boxes) -> [PosePrediction]``.
        classify (callable, optional): ``classify(windows, img_shape) -> (n, C)``
            probabilities, or None (no actions).
        label (callable): ``label(i) -> str``, the name of class ``i``.
        schedule (Schedule): The detection schedule.
        recognition (Recognition): The recogniser's window and stride.
        tracker (dict): :class:`OnlineTracker` arguments.
        fps (float, optional): For times of folders and arrays.
        num_keypoints (int): V.

    Attributes:
        stats (dict): ``frames``, ``missing_frames`` (skipped or absent),
            ``detections`` (detector runs), ``redetections`` (of those, the
            runs off schedule, after a track was lost), ``action_runs`` and
            ``invalid_keypoints`` (non-finite or invalid joints zeroed by
            :func:`lowlight_mm.bridge.detections.sanitize`).
        timing_total (dict): Summed milliseconds per stage.
    """

    def __init__(self, detect: Callable, pose: Callable, classify: Optional[Callable],
                 label: Callable, schedule: Schedule, recognition: Recognition,
                 tracker: dict, fps: Optional[float] = None, num_keypoints: int = 17):
        self.detect, self.pose, self.classify, self.label = detect, pose, classify, label
        self.schedule, self.recognition, self.fps = schedule, recognition, fps
        self.tracker = OnlineTracker(**tracker)
        self.tracks: Dict[int, _Track] = {}
        self.first_frame = None
        self.prev_index = None
        self.followed: List[int] = []  # ids of the tracks whose boxes follow them next frame
        self.redetect = True
        self.v = int(num_keypoints)
        self.stats = _empty_stats()
        self.timing_total = {k: 0.0 for k in STAGES}

    def run(self, frames, prefetch: int = 2) -> Iterator[dict]:
        """Events of ``frames`` (see :meth:`ActionStream.__call__`).

        Args:
            frames: As :meth:`ActionStream.__call__` takes them.
            prefetch (int): A video file or folder decodes up to this many
                frames ahead in a background thread while this one runs the
                models (:func:`~.inference.iter_frames`; the same frames and
                times); 0: in this thread. The ``decode`` stage is then the
                time spent waiting for a frame.
        """
        source = frames if isinstance(frames, (str, int)) else iter(frames)
        it = iter_frames(source, on_bad='skip', fps=self.fps, prefetch=prefetch)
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

    def _boxes(self, fr: Frame):
        """This frame's boxes ``(n, 5)``, the track each follows (-1: a detection), detected."""
        sch = self.schedule
        on_schedule = (fr.index - self.first_frame) % sch.det_every == 0
        detect = self.redetect or not self.followed or on_schedule
        tracks = [self.tracks[t] for t in self.followed]
        # rows of Python floats (the float32 box's exact values, the score), as np.r_ gave
        followed = np.array([tr.predicted(fr.time).tolist() + [tr.score] for tr in tracks],
                            np.float32).reshape(-1, 5)
        src = np.asarray(self.followed, np.int64)
        if detect:
            dets = self.detect(fr.image, fr.index)
            self.stats['detections'] += 1
            self.stats['redetections'] += int(not on_schedule)
            keep = merge_detections(dets, followed, np.array([t.confident for t in tracks],
                                                             bool), sch.merge_iou)
            boxes = np.concatenate([dets, followed[keep]])
            src = np.r_[np.full(len(dets), -1, np.int64), src[keep]]
        else:
            boxes = followed
        order = np.argsort(-boxes[:, 4], kind='stable')[:sch.max_persons]
        return boxes[order], src[order], detect

    def step(self, fr: Frame, t0: Optional[float] = None) -> dict:
        """The event of one decoded frame (frames must come in increasing index order)."""
        t0 = time.perf_counter() if t0 is None else t0
        t_dec = time.perf_counter()
        if self.first_frame is None:
            self.first_frame = fr.index
        if self.prev_index is not None and fr.index > self.prev_index + 1:
            self.stats['missing_frames'] += fr.index - self.prev_index - 1
        self.prev_index = fr.index
        self.stats['frames'] += 1
        shape = fr.image.shape[:2]

        boxes, src, detected = self._boxes(fr)
        t_det = time.perf_counter()

        pred = self.pose([fr.image], [boxes])[0]
        kp = pred.keypoints.copy()
        sc = pred.keypoint_scores.copy()
        # as the bridge does offline: nothing invalid in a window, and counted
        self.stats['invalid_keypoints'] += int(sanitize(kp, sc))
        t_pose = time.perf_counter()

        xyxy, measured = self._track_boxes(boxes, src, kp, sc)
        ids = self._track(fr, xyxy, src, measured, boxes[:, 4], kp, sc, shape)
        t_track = time.perf_counter()
        self._classify(fr, ids, shape)
        t_act = time.perf_counter()

        timing = dict(decode=(t_dec - t0) * 1e3, detect=(t_det - t_dec) * 1e3,
                      pose=(t_pose - t_det) * 1e3, track=(t_track - t_pose) * 1e3,
                      action=(t_act - t_track) * 1e3)
        for k, v in timing.items():
            self.timing_total[k] += v
        timing['total'] = (t_act - t0) * 1e3
        return dict(frame=int(fr.index), time=float(fr.time), detected=bool(detected),
                    tracks=self._out_tracks(fr, ids, xyxy, kp, sc),
                    timing={k: round(v, 3) for k, v in timing.items()})

    def _track_boxes(self, boxes, src, kp, sc):
        """``(n, 4)`` xyxy boxes: a detection's, or the followed track's moved by its
        joints (else by its velocity); and ``(n,)`` bool, which were measured (not
        moved by the velocity alone)."""
        out = np.array(boxes[:, :4], np.float32)  # a copy
        measured = np.ones(len(out), bool)
        for j, t in enumerate(src.tolist()):
            if t >= 0:
                tr = self.tracks[t]
                out[j], measured[j] = follow_box(tr.box, tr.kp, tr.sc, kp[j], sc[j],
                                                 boxes[j, :4], self.schedule.follow)
        return out, measured

    def _track(self, fr, xyxy, src, measured, box_scores, kp, sc, shape) -> np.ndarray:
        rule = self.schedule.follow
        ids = self.tracker.step(fr.index, xyxy_to_xywh(xyxy), kp, sc)
        # boxes_from_keypoints' ok mask (a confident pose: half its joints at min_score),
        # without the boxes, which only a detection frame's merge would need the flag of
        confident = (sc >= rule.min_score).sum(1) >= max(1, int(np.ceil(0.5 * sc.shape[1]))) \
            if len(sc) else np.zeros(0, bool)
        window = self.recognition.window
        followed, lost = [], False
        # Python scalars of the per-box values, once (float(np.float32) is the same float)
        scores_, confident_, measured_ = box_scores.tolist(), confident.tolist(), measured.tolist()
        centers = (xyxy[:, :2] + xyxy[:, 2:]) / 2  # each row's float32 centre, as row by row
        for j, tid in enumerate(ids.tolist()):
            tr = self.tracks.get(tid)
            if tr is None:
                tr = self.tracks[tid] = _Track()
            tr.frames[fr.index] = (kp[j], sc[j])
            while tr.frames and next(iter(tr.frames)) <= fr.index - window:
                tr.frames.popitem(last=False)
            # the velocity from measured boxes only: a box moved by the velocity
            # says nothing new of it
            if measured_[j]:
                center = centers[j]
                if tr.center is not None and fr.time > tr.t_last:
                    v = (center - tr.center) / (fr.time - tr.t_last)
                    a = rule.velocity_smoothing
                    tr.velocity = a * v + (1 - a) * tr.velocity
                tr.center, tr.t_last = center, fr.time
            tr.box, tr.t_seen = xyxy[j].copy(), fr.time
            tr.kp, tr.sc, tr.score = kp[j], sc[j], scores_[j]
            tr.confident = bool(confident_[j])
            if visible_fraction(tr.box, shape) < rule.min_visible:
                lost = True  # the box left the image: found again by the detector
            else:
                followed.append(tid)
        for tid in [t for t in self.tracks if t not in self.tracker.tracks]:
            del self.tracks[tid]  # the tracker gave it up: so does the buffer
        # Detect again next frame when a followed box went unmatched (the tracker
        # gave it another track's id, or a new one) or a box left the image (lost);
        # a weak pose is no loss. A track whose box a detection frame dropped
        # (no detection on it, and its pose weak) asks for nothing: the detector
        # has just looked.
        unmatched = bool(((src >= 0) & (ids != src)).any())
        self.redetect = unmatched or lost
        self.followed = followed
        return ids

    def _classify(self, fr, ids, shape):
        rc = self.recognition
        if self.classify is None or (fr.index - self.first_frame) % rc.stride != rc.stride - 1:
            return
        todo = [tid for tid in ids.tolist() if len(self.tracks[tid].frames) >= rc.min_frames]
        if not todo:
            return
        probs = self.classify([self._window(self.tracks[t], fr.index) for t in todo], shape)
        self.stats['action_runs'] += 1
        for tid, p in zip(todo, probs):
            tr = self.tracks[tid]
            tr.probs = p if tr.probs is None else \
                rc.smoothing * p + (1 - rc.smoothing) * tr.probs
            tr.last_action = fr.index

    def _window(self, tr: _Track, frame: int):
        lo = max(0, frame - self.recognition.window + 1, self.first_frame)
        t = frame - lo + 1
        kp = np.zeros((1, t, self.v, 2), np.float32)
        sc = np.zeros((1, t, self.v), np.float32)
        for f, (k, c) in tr.frames.items():
            if f >= lo:
                kp[0, f - lo], sc[0, f - lo] = k, c
        return kp, sc

    def _out_tracks(self, fr, ids, xyxy, kp, sc) -> List[dict]:
        out = []
        # tolist: the Python floats of the float32 values, as astype(float).tolist() gives
        boxes, kps, scs = xyxy.tolist(), kp.tolist(), sc.tolist()
        for j, tid in enumerate(ids.tolist()):
            tr = self.tracks[tid]
            if tr.probs is not None:
                best = int(np.argmax(tr.probs))
                action, prob = self.label(best), float(tr.probs[best])
                age = fr.index - tr.last_action
            else:
                action, prob, age = None, None, -1
            out.append(dict(
                id=int(tid), bbox=boxes[j], keypoints=kps[j], scores=scs[j], action=action,
                action_prob=prob, velocity=[float(v) for v in tr.velocity.tolist()],
                action_age=int(age)))
        return out
