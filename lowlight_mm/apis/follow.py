"""The detection schedule of the online path: when to detect, and how a box follows its track.

The detector runs every ``det_every`` frames. In between, each track's box
*follows the track*, whatever its pose looks like:

1. the box predicted for the next frame is the track's last box moved by
   its velocity (px/s, smoothed); the pose model runs on it;
2. after the pose, where enough joints are confident in both this frame's
   pose and the track's last one (``min_score``, ``min_joints``), the last
   box is moved (and scaled, by at most ``max_scale_step`` a frame) as those
   joints moved; otherwise the predicted box stands.

A weak pose is the normal case at night (the zoo's day model M_b scores its
joints about 0.13 on average on the darkened toy video of
:func:`lowlight_mm.testing.videos.darken`), so it asks for nothing. The detector
runs off schedule only when a track is really lost: it went unmatched by the
tracker, or its box left the image (less than ``min_visible`` of it inside).

On detection frames the detections are the boxes. Each followed box is
paired with at most one detection (maximum total IoU, pairs at IoU >=
``merge_iou``), and a paired box gives way to its detection. An unpaired
followed box is kept only when its pose is confident
(:func:`boxes_from_keypoints`' rule), so a missed person keeps its track and
a box that lost its person does not live on.

numpy and scipy; :class:`~lowlight_mm.apis.stream.StreamSession` runs it.
"""
import math
from dataclasses import dataclass, field
from typing import Optional, Tuple, Union

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..bridge.detections import keypoint_boxes
from ..utils.options import options_of

__all__ = ['FollowRule', 'Schedule', 'boxes_from_keypoints', 'nms', 'box_iou',
           'follow_box', 'visible_fraction', 'merge_detections']


@dataclass
class FollowRule:
    """How a track's box follows it between detections (module docstring).

    Attributes:
        min_score (float): Least score of a joint that moves the box, and of
            the joints of a confident pose.
        min_joints (float): Least fraction of the joints confident (in both
            the last and this pose) to move the box by the joints; also the
            fraction that makes a pose confident (:func:`boxes_from_keypoints`).
        max_scale_step (float): Most relative change of the box's width or
            height from one frame to the next.
        velocity_smoothing (float): Weight of a new velocity in its moving average.
        min_visible (float): A box with less of its area inside the image has
            left it: its track is lost.
    """
    min_score: float = 0.5
    min_joints: float = 0.25
    max_scale_step: float = 0.1
    velocity_smoothing: float = 0.5
    min_visible: float = 0.5

    def __post_init__(self):
        for name in ('min_joints', 'velocity_smoothing', 'min_visible'):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise ValueError(f'follow {name} must be in [0, 1], got {v}')
        if self.max_scale_step < 0:
            raise ValueError(f'follow max_scale_step must be >= 0, got {self.max_scale_step}')


@dataclass
class Schedule:
    """When the detector runs, and how its boxes and the followed ones are merged.

    Attributes:
        det_every (int): Run the detector every k-th frame (5: mmdeploy's and
            rtmlib's PoseTracker interval), and on the frame after a track is lost.
        merge_iou (float, optional): On detection frames a followed box paired
            with a detection (one to one, at this IoU or more) gives way to it;
            None takes the detections alone (precomputed boxes for every frame).
            0.3: a person who moved a third of a box width since the last
            measured box, with no velocity yet, is still paired.
        max_persons (int, optional): Most persons posed per frame, the
            highest-scoring boxes.
        follow (FollowRule): The follow rule (a dict of its fields is taken too).
    """
    det_every: int = 5
    merge_iou: Optional[float] = 0.3
    max_persons: Optional[int] = None
    follow: FollowRule = field(default_factory=FollowRule)

    def __post_init__(self):
        if isinstance(self.follow, dict):
            self.follow = FollowRule(**self.follow)
        if int(self.det_every) < 1:
            raise ValueError(f'det_every must be >= 1, got {self.det_every}')
        self.det_every = int(self.det_every)

    @classmethod
    def of(cls, spec: Union[None, dict, 'Schedule']) -> 'Schedule':
        """A Schedule from None (the defaults), a dict of its fields, or itself."""
        return options_of(cls, spec, 'schedule')


def boxes_from_keypoints(keypoints: np.ndarray, scores: np.ndarray, img_shape,
                         min_score: float = 0.5, min_joints: float = 0.5,
                         scale: float = 1.25) -> Tuple[np.ndarray, np.ndarray]:
    """Boxes around poses, and which poses are confident (mmdeploy's PoseTracker rule).

    The box of each pose's confident joints (score >= ``min_score``), grown by
    ``scale`` about its centre and clipped to the image. A pose with fewer
    than ``min_joints`` of its joints confident gives no box.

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


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of every xyxy box of ``a`` with every one of ``b``.

    Args:
        a (np.ndarray): ``(n, >=4)`` xyxy (columns past 4 ignored).
        b (np.ndarray): ``(m, >=4)`` xyxy.

    Returns:
        np.ndarray: ``(n, m)`` float64 IoU.
    """
    a = np.asarray(a, np.float64).reshape(-1, np.shape(a)[-1] if np.ndim(a) > 1 else 4)[:, :4]
    b = np.asarray(b, np.float64).reshape(-1, np.shape(b)[-1] if np.ndim(b) > 1 else 4)[:, :4]
    iw = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) -
                 np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) -
                 np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    area_a = np.clip(a[:, 2] - a[:, 0], 0, None) * np.clip(a[:, 3] - a[:, 1], 0, None)
    area_b = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    return inter / np.maximum(area_a[:, None] + area_b[None] - inter, 1e-12)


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
    keep = []
    while len(order):
        i, rest = order[0], order[1:]
        keep.append(int(i))
        order = rest[box_iou(boxes[i:i + 1], boxes[rest])[0] <= iou_thr]
    return np.asarray(keep, np.int64)


def visible_fraction(box: np.ndarray, img_shape) -> float:
    """Share of an xyxy box's area inside the ``(h, w)`` image (0 for an empty box)."""
    h, w = img_shape
    x1, y1, x2, y2 = map(float, box[:4].tolist() if isinstance(box, np.ndarray) else box[:4])
    area = max(x2 - x1, 0.0) * max(y2 - y1, 0.0)
    if area <= 0:
        return 0.0
    inside = max(min(x2, w) - max(x1, 0.0), 0.0) * max(min(y2, h) - max(y1, 0.0), 0.0)
    return inside / area


def follow_box(box: np.ndarray, last_kp: np.ndarray, last_sc: np.ndarray, kp: np.ndarray,
               sc: np.ndarray, predicted: np.ndarray, rule: FollowRule) -> Tuple[np.ndarray, bool]:
    """A track's box on a frame without detection (module docstring, step 2).

    Args:
        box (np.ndarray): ``(4,)`` xyxy, the track's box on its last frame.
        last_kp (np.ndarray): ``(V, 2)``, its pose there; ``last_sc`` ``(V,)`` the scores.
        kp (np.ndarray): ``(V, 2)``, the pose on this frame (posed in ``predicted``);
            ``sc`` ``(V,)`` its scores.
        predicted (np.ndarray): ``(4,)`` xyxy, ``box`` moved by the track's velocity.
        rule (FollowRule): The thresholds.

    Returns:
        tuple: the ``(4,)`` float32 box, and whether the joints moved it (else
        it is ``predicted``).
    """
    # plain float math on the few joints and four coordinates (numpy's per-call cost is
    # most of it on arrays this small); the same operations in the same order as
    # numpy's mean and std (axis-0 sums run row after row), so the same bits
    # numpy compares a float32 array with the threshold rounded to float32: so here
    tl, tc = _threshold(rule.min_score, last_sc), _threshold(rule.min_score, sc)
    ls, cs = last_sc.tolist(), sc.tolist()
    use = [i for i in range(len(cs)) if ls[i] >= tl and cs[i] >= tc]
    need = max(2, int(math.ceil(rule.min_joints * len(cs))))
    if len(use) < need:
        return np.asarray(predicted[:4], np.float32), False
    lk, ck = last_kp.tolist(), kp.tolist()
    n = len(use)
    box = [float(v) for v in box[:4]]
    out = []
    lo_s, hi_s = 1 - rule.max_scale_step, 1 + rule.max_scale_step
    for ax in (0, 1):
        a = [lk[i][ax] for i in use]
        b = [ck[i][ax] for i in use]
        ca, cb = _mean(a, n), _mean(b, n)
        # the spread of the same joints, per axis; a spread under 2 px says nothing of scale
        sa, sb = _std(a, ca, n), _std(b, cb, n)
        step = sb / max(sa, 1e-9) if sa > 2 else 1.0
        step = min(max(step, lo_s), hi_s)
        out.append((cb + (box[ax] - ca) * step, cb + (box[ax + 2] - ca) * step))
    (x1, x2), (y1, y2) = out
    return np.array([x1, y1, x2, y2], np.float32), True


def _threshold(t, scores):
    """``t`` as numpy compares it with ``scores`` (rounded to their float dtype)."""
    dt = getattr(scores, 'dtype', None)
    return float(dt.type(t)) if dt is not None and dt.kind == 'f' else float(t)


def _mean(v, n):
    s = 0.0
    for x in v:
        s += x
    return s / n


def _std(v, m, n):
    s = 0.0
    for x in v:
        d = x - m
        s += d * d
    return math.sqrt(s / n)


def merge_detections(detections: np.ndarray, followed: np.ndarray, confident: np.ndarray,
                     merge_iou: Optional[float]) -> np.ndarray:
    """Which followed boxes stay on a detection frame (module docstring).

    Args:
        detections (np.ndarray): ``(n, 5)`` xyxy + score.
        followed (np.ndarray): ``(m, 5)`` the tracks' predicted boxes.
        confident (np.ndarray): ``(m,)`` bool, whose last pose was confident.
        merge_iou (float, optional): Least IoU of a detection and the followed
            box it replaces (pairs one to one, by maximum total IoU); None drops
            every followed box.

    Returns:
        np.ndarray: ``(m,)`` bool, the followed boxes kept beside the detections.
    """
    m = len(followed)
    if merge_iou is None or m == 0:
        return np.zeros(m, bool)
    if len(detections) == 0:
        return np.asarray(confident, bool).copy()
    # one to one: two people side by side each keep their own detection, and a
    # missed person's box is not taken by a neighbour's detection
    iou = box_iou(followed, detections)
    rows, cols = linear_sum_assignment(iou, maximize=True)
    covered = np.zeros(m, bool)
    covered[rows[iou[rows, cols] >= merge_iou]] = True
    return ~covered & np.asarray(confident, bool)
