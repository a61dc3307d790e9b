"""Online recognition: camera or video frames to people, poses and actions, per frame.

::

    rec = ActionStream(det=PersonDetector(...), pose=BatchTopdownPose(...),
                       action=('configs/action/stgcn_toy5-keypoint-2d.py', 'stgcn.pth'),
                       thresholds='thresholds.json')
    for event in rec('video.mp4'):       # or a camera index, a folder, BGR arrays
        print(event['frame'], [(t['id'], t['action']) for t in event['tracks']])

Per frame: person boxes (the detector every ``det_every`` frames; in between,
each track's box follows its previous pose, as AlphaPose does); every person
through the pose model in one forward pass; an online tracker with the
bridge's rule (:class:`lowlight_mm.bridge.tracking.OnlineTracker`); a ring
buffer of the last ``window`` frames per track; and every ``stride`` frames
the skeleton recogniser on each track's window. The window goes through the
recogniser's own test pipeline, as ``tools/test.py`` would run it on that
clip, with :class:`~lowlight_mm.action.KeypointScoreFilter` added after
``PreNormalize2D`` when ``thresholds`` is given. Class probabilities are
smoothed over time (exponential moving average).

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
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Union

import numpy as np

from ..bridge.detections import sanitize
from ..bridge.tracking import OnlineTracker
from ..datasets.arid import ARID5_NAMES, ARID5_NTU60
from .inference import BatchTopdownPose, Frame, PersonDetector, iter_frames

__all__ = ['ActionStream', 'ActionModel', 'ARID5_NTU60_SUBSET', 'ARID5_NAMES',
           'STAGES', 'boxes_from_keypoints']

#: NTU-60 indices of the five ARID-5 classes, in ARID-5 order, and their names.
ARID5_NTU60_SUBSET = ARID5_NTU60
STAGES = ('decode', 'detect', 'pose', 'track', 'action')


def boxes_from_keypoints(keypoints: np.ndarray, scores: np.ndarray, img_shape,
                         min_score: float = 0.05, margin: float = 0.2) -> np.ndarray:
    """Boxes around poses, for following people between detections.

    Args:
        keypoints (np.ndarray): ``(n, V, 2)``.
        scores (np.ndarray): ``(n, V)``.
        img_shape (tuple): ``(h, w)``; boxes are clipped to it.
        min_score (float): Joints scoring below this are left out (all are
            used when none reaches it).
        margin (float): Each side grows by this fraction of the box size.

    Returns:
        np.ndarray: ``(n, 4)`` float32 xyxy.
    """
    n = len(keypoints)
    if n == 0:
        return np.zeros((0, 4), np.float32)
    use = scores >= min_score
    use[~use.any(1)] = True
    big = np.float32(1e9)
    lo = np.where(use[..., None], keypoints, big).min(1)
    hi = np.where(use[..., None], keypoints, -big).max(1)
    pad = (hi - lo) * margin
    h, w = img_shape
    out = np.concatenate([lo - pad, hi + pad], 1)
    out[:, [0, 2]] = out[:, [0, 2]].clip(0, w - 1)
    out[:, [1, 3]] = out[:, [1, 3]].clip(0, h - 1)
    return out.astype(np.float32)


def _find_pipeline(dataset_cfg):
    if 'pipeline' in dataset_cfg:
        return dataset_cfg['pipeline']
    if 'dataset' in dataset_cfg:
        return _find_pipeline(dataset_cfg['dataset'])
    if 'datasets' in dataset_cfg:
        return _find_pipeline(dataset_cfg['datasets'][0])
    raise KeyError('the recogniser config has no test_dataloader.dataset.pipeline')


class ActionModel:
    """An MMAction2 skeleton recogniser over one person's window, several at once.

    Args:
        model: An ``nn.Module`` from ``mmaction.apis.init_recognizer``, or a
            ``(config, checkpoint)`` pair.
        thresholds: None, a float, a thresholds JSON path (``fit_threshold.py``)
            or a ``KeypointScoreFilter`` threshold dict: a filter added after
            ``PreNormalize2D`` unless the pipeline has one.
        device (str): Torch device for a model built here.
    """

    def __init__(self, model, thresholds=None, device: str = 'cpu'):
        import copy

        import torch.nn as nn
        from mmengine.dataset import Compose
        from mmengine.registry import DefaultScope
        if not isinstance(model, nn.Module):
            from mmaction.apis import init_recognizer
            from .inference import resolve_config
            config, checkpoint = model
            model = init_recognizer(resolve_config(config), checkpoint, device=device)
        self.model = model.eval()
        pipeline = copy.deepcopy(list(_find_pipeline(self.model.cfg.test_dataloader.dataset)))
        if thresholds is not None and not any(
                t.get('type') == 'KeypointScoreFilter' for t in pipeline):
            spec = dict(file=thresholds) if isinstance(thresholds, str) else thresholds
            at = next((i + 1 for i, t in enumerate(pipeline)
                       if t.get('type') == 'PreNormalize2D'), 0)
            pipeline.insert(at, dict(type='KeypointScoreFilter', threshold=spec))
        self.pipeline_cfg = pipeline
        with DefaultScope.overwrite_default_scope(self.model.cfg.get('default_scope',
                                                                     'mmaction')):
            self.pipeline = Compose(pipeline)

    def __call__(self, windows: Sequence[tuple], img_shape) -> np.ndarray:
        """Class scores of each window.

        Args:
            windows (list[tuple]): ``(keypoint (M, T, V, 2), keypoint_score
                (M, T, V))`` float32 arrays.
            img_shape (tuple): ``(h, w)`` of the frames.

        Returns:
            np.ndarray: ``(len(windows), num_classes)`` scores (the model's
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
                keypoint=np.ascontiguousarray(kp, np.float32),
                keypoint_score=np.ascontiguousarray(sc, np.float32))))
        with torch.no_grad():
            out = self.model.test_step(pseudo_collate(items))
        return np.stack([o.pred_score.cpu().numpy() for o in out]).astype(np.float32)


class _Track:
    __slots__ = ('frames', 'kps', 'scs', 'box', 'center', 't_last', 'velocity', 'probs',
                 'last_action', 'present')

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
            :class:`ActionModel`); ignored when ``action`` is an ActionModel.
        labels (list[str], optional): Class names, in the order of the
            (subset) scores; default ARID-5's names when ``class_subset`` is
            ARID-5, else ``'class <i>'``.
        class_subset (list[int], optional): Score indices to keep (e.g.
            :data:`ARID5_NTU60_SUBSET` on an NTU-60 model); the kept scores
            are renormalised to sum to 1.
        det_every (int): Run the detector every k-th frame; in between, boxes
            follow the poses of the previous frame.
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
        max_persons (int, optional): Most persons posed per frame.
        fps (float, optional): For times of folders and arrays (default 30).
        device (str): Torch device for models built here.
    """

    def __init__(self, det=None, pose=None, action=None, thresholds=None, *,
                 labels: Optional[Sequence[str]] = None,
                 class_subset: Optional[Sequence[int]] = None, det_every: int = 1,
                 window: int = 48, stride: int = 8, min_frames: Optional[int] = None,
                 smoothing: float = 0.5, max_gap: int = 10, tracker: Optional[dict] = None,
                 boxes_hook: Optional[Callable] = None, max_persons: Optional[int] = None,
                 fps: Optional[float] = None, device: str = 'cpu'):
        if pose is None:
            raise ValueError('ActionStream needs a pose model')
        if det is None and boxes_hook is None:
            raise ValueError('ActionStream needs a detector (or a boxes_hook giving boxes)')
        if isinstance(det, (tuple, list)):
            det = PersonDetector(*det, device=device)
        if isinstance(pose, (tuple, list)):
            pose = BatchTopdownPose(*pose, device=device)
        if action is not None and not isinstance(action, ActionModel):
            action = ActionModel(action, thresholds, device=device)
        for name, v in (('det_every', det_every), ('window', window), ('stride', stride)):
            if int(v) < 1:
                raise ValueError(f'{name} must be >= 1, got {v}')
        if not 0 < smoothing <= 1:
            raise ValueError(f'smoothing must be in (0, 1], got {smoothing}')
        self.det, self.pose, self.action = det, pose, action
        self.class_subset = None if class_subset is None else list(class_subset)
        if labels is None and self.class_subset is not None and \
                tuple(self.class_subset) == ARID5_NTU60_SUBSET:
            labels = ARID5_NAMES
        self.labels = None if labels is None else list(labels)
        self.det_every, self.window, self.stride = int(det_every), int(window), int(stride)
        self.min_frames = max(1, self.window // 2) if min_frames is None else int(min_frames)
        self.smoothing = float(smoothing)
        self.max_gap = int(max_gap)
        self.tracker_kw = dict(tracker or {})
        self.boxes_hook, self.max_persons, self.fps = boxes_hook, max_persons, fps
        self.stats = dict(frames=0, missing_frames=0, detections=0, action_runs=0)
        self.timing_total = {k: 0.0 for k in STAGES}

    # -- helpers -------------------------------------------------------------
    def _label(self, i: int) -> str:
        if self.labels is not None and i < len(self.labels):
            return str(self.labels[i])
        return f'class {i}'

    def _scores(self, raw: np.ndarray) -> np.ndarray:
        if self.class_subset is None:
            return raw
        sub = raw[:, self.class_subset]
        return sub / np.maximum(sub.sum(1, keepdims=True), 1e-12)

    def _window(self, tr: _Track, frame: int):
        lo = max(0, frame - self.window + 1, self._first_frame)
        t = frame - lo + 1
        kp = np.zeros((1, t, self._v, 2), np.float32)
        sc = np.zeros((1, t, self._v), np.float32)
        for f, (k, s) in tr.frames.items():
            if f >= lo:
                kp[0, f - lo], sc[0, f - lo] = k, s
        return kp, sc

    # -- the stream ----------------------------------------------------------
    def __call__(self, frames: Union[str, int, Iterator, Sequence]) -> Iterator[dict]:
        """Events, one per frame that decodes (see the module docstring).

        Args:
            frames: A video path, a camera index, a folder of images, or any
                iterable of ``(H, W, 3)`` BGR arrays (or :class:`Frame`); an
                item that is not an image is skipped and counted in
                ``stats['missing_frames']``.
        """
        self.tracker = OnlineTracker(max_gap=self.max_gap, **self.tracker_kw)
        self.tracks: Dict[int, _Track] = {}
        self._first_frame = None
        self._v = getattr(self.pose, 'num_keypoints', 17)
        source = frames if isinstance(frames, (str, int)) else iter(frames)
        it = iter_frames(source, on_bad='skip', fps=self.fps)
        prev_index = None
        follow: Dict[int, np.ndarray] = {}
        while True:
            t0 = time.perf_counter()
            try:
                fr: Frame = next(it)
            except StopIteration:
                return
            t_dec = time.perf_counter()
            if self._first_frame is None:
                self._first_frame = fr.index
            if prev_index is not None and fr.index > prev_index + 1:
                self.stats['missing_frames'] += fr.index - prev_index - 1
            prev_index = fr.index
            self.stats['frames'] += 1
            img = fr.image
            shape = img.shape[:2]

            # detection, or boxes that follow the last poses
            detect = (fr.index - self._first_frame) % self.det_every == 0 or not follow
            if detect:
                boxes = self.det([img])[0] if self.det is not None else \
                    np.zeros((0, 5), np.float32)
                if self.boxes_hook is not None:
                    boxes = np.asarray(self.boxes_hook(fr.index, boxes), np.float32)
                self.stats['detections'] += 1
            else:
                boxes = np.concatenate([np.stack(list(follow.values())),
                                        np.ones((len(follow), 1), np.float32)], 1)
            boxes = np.asarray(boxes, np.float32).reshape(-1, 5)
            if self.max_persons is not None:
                boxes = boxes[:self.max_persons]
            t_det = time.perf_counter()

            pred = self.pose([img], [boxes])[0]
            kp = pred.keypoints.copy()
            sc = pred.keypoint_scores.copy()
            sanitize(kp, sc)  # as the bridge does offline: nothing invalid in a window
            t_pose = time.perf_counter()

            xyxy = pred.bboxes
            xywh = np.concatenate([xyxy[:, :2], xyxy[:, 2:] - xyxy[:, :2]], 1)
            ids = self.tracker.step(fr.index, xywh, kp, sc)
            follow_boxes = boxes_from_keypoints(kp, sc, shape)
            follow = {}
            for j, tid in enumerate(ids.tolist()):
                tr = self.tracks.get(tid)
                if tr is None:
                    tr = self.tracks[tid] = _Track()
                tr.frames[fr.index] = (kp[j], sc[j])
                while tr.frames and next(iter(tr.frames)) <= fr.index - self.window:
                    tr.frames.popitem(last=False)
                center = (xyxy[j, :2] + xyxy[j, 2:]) / 2
                if tr.center is not None and fr.time > tr.t_last:
                    v = (center - tr.center) / (fr.time - tr.t_last)
                    tr.velocity = 0.5 * v + 0.5 * tr.velocity
                tr.center, tr.t_last, tr.box = center, fr.time, xyxy[j]
                follow[tid] = follow_boxes[j]
            for tid in [t for t in self.tracks if t not in self.tracker.tracks]:
                del self.tracks[tid]  # the tracker gave it up: so does the buffer
            t_track = time.perf_counter()

            if self.action is not None and \
                    (fr.index - self._first_frame) % self.stride == self.stride - 1:
                todo = [tid for tid in ids.tolist()
                        if len(self.tracks[tid].frames) >= self.min_frames]
                if todo:
                    raw = self.action([self._window(self.tracks[t], fr.index) for t in todo],
                                      shape)
                    probs = self._scores(raw)
                    self.stats['action_runs'] += 1
                    for tid, p in zip(todo, probs):
                        tr = self.tracks[tid]
                        tr.probs = p if tr.probs is None else \
                            self.smoothing * p + (1 - self.smoothing) * tr.probs
                        tr.last_action = fr.index
            t_act = time.perf_counter()

            timing = dict(decode=(t_dec - t0) * 1e3, detect=(t_det - t_dec) * 1e3,
                          pose=(t_pose - t_det) * 1e3, track=(t_track - t_pose) * 1e3,
                          action=(t_act - t_track) * 1e3)
            for k, v in timing.items():
                self.timing_total[k] += v
            timing['total'] = (t_act - t0) * 1e3
            out_tracks = []
            for j, tid in enumerate(ids.tolist()):
                tr = self.tracks[tid]
                if tr.probs is not None:
                    best = int(np.argmax(tr.probs))
                    action, prob = self._label(best), float(tr.probs[best])
                    age = fr.index - tr.last_action
                else:
                    action, prob, age = None, None, -1
                out_tracks.append(dict(
                    id=int(tid), bbox=[float(v) for v in xyxy[j]],
                    keypoints=kp[j].astype(float).tolist(),
                    scores=sc[j].astype(float).tolist(), action=action, action_prob=prob,
                    velocity=[float(v) for v in tr.velocity],
                    action_age=int(age)))
            yield dict(frame=int(fr.index), time=float(fr.time), tracks=out_tracks,
                       timing={k: round(v, 3) for k, v in timing.items()})

    def probabilities(self, track_id: int) -> Optional[np.ndarray]:
        """The smoothed class probabilities of a live track (None before its first action)."""
        tr = getattr(self, 'tracks', {}).get(track_id)
        return None if tr is None or tr.probs is None else tr.probs.copy()
