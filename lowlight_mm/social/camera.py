"""Image -> ground: a person's foot point on the floor, and their velocity in m/s.

Ground frame (ROS REP-103, the frame nav2's maps live in): ``X`` forward,
``Y`` left, ``Z`` up, metres, on the floor plane ``Z = 0``. Image: pixels,
``u`` right, ``v`` down (OpenCV).

A camera is a 3x3 homography ``H`` (ground ``(X, Y, 1)`` -> image
``lambda (u, v, 1)``), given directly or built in closed form from pinhole
intrinsics plus the camera's height above the floor and its pitch
(:meth:`GroundCamera.from_intrinsics`). For that construction the camera
stands above the ground origin, looks along ``+X`` and is tilted down by
``pitch``; the camera axes in the ground frame are

* right ``x_c = (0, -1, 0)``,
* down ``y_c = (-sin p, 0, -cos p)``,
* forward ``z_c = (cos p, 0, -sin p)``,

so a floor point ``P = (X, Y, 0)`` seen from ``C = (0, 0, h)`` has camera
coordinates ``(-Y, h cos p - X sin p, X cos p + h sin p)`` and

``H = K [[0, -1, 0], [-sin p, 0, h cos p], [cos p, 0, h sin p]]``.

Its last row is the depth, positive in front of the camera: pixels at or
above the horizon have no floor point and map to NaN.

Pure numpy.
"""
import math
from typing import Optional, Sequence

import numpy as np

from ..utils.cli import InputError

__all__ = ['GroundCamera', 'homography_from_intrinsics', 'foot_point', 'foot_points',
           'track_velocity', 'heading_from_velocity', 'LEFT_ANKLE', 'RIGHT_ANKLE']

LEFT_ANKLE, RIGHT_ANKLE = 15, 16  # COCO-17 order
_EPS = 1e-12


def homography_from_intrinsics(fx: float, fy: float, cx: float, cy: float,
                               height: float, pitch: float) -> np.ndarray:
    """The ground -> image homography of a pinhole camera above the floor.

    Args:
        fx, fy (float): focal lengths in pixels.
        cx, cy (float): principal point in pixels.
        height (float): camera centre above the floor, metres (> 0).
        pitch (float): downward tilt of the optical axis below the horizon,
            radians (0 = looking horizontally, pi/2 = straight down).

    Returns:
        np.ndarray: ``(3, 3)`` float64 ``H`` with ``H @ (X, Y, 1) ~ (u, v, 1)``
        and a positive last component for floor points in front of the camera.
    """
    vals = (fx, fy, cx, cy, height, pitch)
    if not all(math.isfinite(float(v)) for v in vals):
        raise InputError(f'camera intrinsics/height/pitch must be finite, got {vals}')
    if fx <= 0 or fy <= 0 or height <= 0:
        raise InputError(f'camera needs fx, fy, height > 0, got fx={fx}, fy={fy}, '
                         f'height={height}')
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    sp, cp = math.sin(pitch), math.cos(pitch)
    m = np.array([[0.0, -1.0, 0.0],
                  [-sp, 0.0, height * cp],
                  [cp, 0.0, height * sp]])
    return k @ m


class GroundCamera:
    """Maps image pixels to the floor plane and back.

    Args:
        homography (array-like): ``(3, 3)`` ground -> image homography.
        check_depth (bool): treat a negative last homogeneous component as
            "behind the camera / above the horizon" (NaN). True for cameras
            built by :meth:`from_intrinsics`, whose sign is known; a
            homography estimated elsewhere (cv2.findHomography) carries an
            arbitrary sign, so by default only a zero component is NaN.
    """

    def __init__(self, homography, check_depth: bool = False):
        h = np.asarray(homography, dtype=np.float64)
        if h.shape != (3, 3) or not np.isfinite(h).all():
            raise InputError(f'homography must be a finite 3x3 matrix, got shape {h.shape}')
        if abs(np.linalg.det(h)) < _EPS:
            raise InputError('homography is singular (det = 0): it maps no plane')
        self.ground_to_image_h = h
        self.image_to_ground_h = np.linalg.inv(h)
        self.check_depth = check_depth

    @classmethod
    def from_intrinsics(cls, fx, fy, cx, cy, height, pitch):
        """Build from pinhole intrinsics, height (m) and pitch (rad); see module doc."""
        return cls(homography_from_intrinsics(fx, fy, cx, cy, height, pitch), check_depth=True)

    @staticmethod
    def _apply(h, pts, check_depth):
        pts = np.asarray(pts, dtype=np.float64)
        single = pts.ndim == 1
        p = pts.reshape(-1, 2)
        q = p @ h[:, :2].T + h[:, 2]
        w = q[:, 2]
        bad = np.abs(w) < _EPS
        if check_depth:
            bad |= w < 0
        with np.errstate(divide='ignore', invalid='ignore'):
            out = q[:, :2] / w[:, None]
        out[bad] = np.nan
        return out[0] if single else out.reshape(pts.shape)

    def image_to_ground(self, uv) -> np.ndarray:
        """Pixels ``(..., 2)`` -> floor points ``(..., 2)`` in metres (NaN: no floor point)."""
        # inv(H) of a camera homography keeps the depth sign: w = 1 / depth.
        return self._apply(self.image_to_ground_h, uv, self.check_depth)

    def ground_to_image(self, xy) -> np.ndarray:
        """Floor points ``(..., 2)`` in metres -> pixels ``(..., 2)`` (NaN: behind the camera)."""
        return self._apply(self.ground_to_image_h, xy, self.check_depth)


def foot_point(bbox: Sequence[float], keypoints=None, scores=None,
               ankle_thr: float = 0.3) -> np.ndarray:
    """Where a person touches the floor, in pixels.

    The midpoint of the two ankles when both ankle scores reach ``ankle_thr``
    (the ankles sit on the floor; a box bottom also holds shadows and detector
    slack); otherwise the bottom centre of the box.

    Args:
        bbox (sequence): ``[x1, y1, x2, y2]`` pixels.
        keypoints (array-like, optional): ``(17, 2)`` COCO-17 keypoints.
        scores (array-like, optional): ``(17,)`` keypoint scores.
        ankle_thr (float): minimum score of both ankles.

    Returns:
        np.ndarray: ``(2,)`` ``(u, v)``.
    """
    b = np.asarray(bbox, dtype=np.float64).reshape(-1)
    if b.shape != (4,):
        raise InputError(f'bbox must be [x1, y1, x2, y2], got {list(b)}')
    if keypoints is not None and scores is not None:
        kp = np.asarray(keypoints, dtype=np.float64)
        sc = np.asarray(scores, dtype=np.float64).reshape(-1)
        if kp.ndim == 2 and kp.shape[0] > RIGHT_ANKLE and sc.shape[0] > RIGHT_ANKLE:
            ank = kp[[LEFT_ANKLE, RIGHT_ANKLE], :2]
            if (sc[LEFT_ANKLE] >= ankle_thr and sc[RIGHT_ANKLE] >= ankle_thr
                    and np.isfinite(ank).all()):
                return ank.mean(axis=0)
    return np.array([(b[0] + b[2]) / 2.0, b[3]])


def foot_points(bboxes, keypoints=None, scores=None, ankle_thr: float = 0.3) -> np.ndarray:
    """:func:`foot_point` for ``N`` people at once.

    Args:
        bboxes (array-like): ``(N, 4)`` xyxy boxes.
        keypoints (array-like, optional): ``(N, 17, 2)``.
        scores (array-like, optional): ``(N, 17)``.
        ankle_thr (float): minimum score of both ankles.

    Returns:
        np.ndarray: ``(N, 2)`` pixels.
    """
    b = np.asarray(bboxes, dtype=np.float64).reshape(-1, 4)
    out = np.stack([(b[:, 0] + b[:, 2]) / 2.0, b[:, 3]], axis=1)
    if keypoints is not None and scores is not None and len(b):
        kp = np.asarray(keypoints, dtype=np.float64)
        sc = np.asarray(scores, dtype=np.float64)
        ank = kp[:, [LEFT_ANKLE, RIGHT_ANKLE], :2]
        ok = ((sc[:, LEFT_ANKLE] >= ankle_thr) & (sc[:, RIGHT_ANKLE] >= ankle_thr)
              & np.isfinite(ank).all(axis=(1, 2)))
        out[ok] = ank[ok].mean(axis=1)
    return out


def track_velocity(times, positions, window_s: float = 1.0,
                   max_samples: Optional[int] = None) -> np.ndarray:
    """Velocity of a track: the least-squares slope of position over time.

    Uses the samples of the last ``window_s`` seconds (counted back from the
    newest), at most ``max_samples`` of them. A slope over several frames is
    far less noisy than a difference of the last two foot points.

    Args:
        times (array-like): ``(N,)`` seconds, increasing.
        positions (array-like): ``(N, 2)`` metres.
        window_s (float): how far back to look.
        max_samples (int, optional): cap on the samples used.

    Returns:
        np.ndarray: ``(2,)`` ``(vx, vy)`` in m/s; zeros when fewer than two
        samples (or no time spread) fall in the window.
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if len(t) != len(p):
        raise InputError(f'track_velocity: {len(t)} times but {len(p)} positions')
    keep = np.isfinite(t) & np.isfinite(p).all(axis=1)
    t, p = t[keep], p[keep]
    if len(t) < 2:
        return np.zeros(2)
    sel = t >= t[-1] - window_s
    t, p = t[sel], p[sel]
    if max_samples is not None:
        t, p = t[-max_samples:], p[-max_samples:]
    if len(t) < 2:
        return np.zeros(2)
    tc = t - t.mean()
    den = float(tc @ tc)
    if den <= _EPS:
        return np.zeros(2)
    return tc @ (p - p.mean(axis=0)) / den


def heading_from_velocity(velocity, default: float = 0.0, min_speed: float = 0.0) -> float:
    """Heading (rad, counter-clockwise from +X) of a velocity.

    Args:
        velocity (array-like): ``(2,)`` ``(vx, vy)``.
        default (float): returned when the speed is below ``min_speed`` (or
            zero), e.g. the person's last known heading.
        min_speed (float): below this speed the direction is noise.
    """
    vx, vy = (float(v) for v in np.asarray(velocity, dtype=np.float64).reshape(2))
    speed = math.hypot(vx, vy)
    if speed == 0.0 or speed < min_speed:
        return float(default)
    return math.atan2(vy, vx)




class FloorTracks:
    """Each track's recent floor positions, and the velocity and heading they give.

    The one floor tracker of :class:`~lowlight_mm.social.stream.CostmapWriter`
    and :class:`~lowlight_mm.social.ros2.Ros2Sink`.

    Args:
        window_s (float): Positions older than this (s) are dropped, and the
            velocity is fitted over it (:func:`track_velocity`).
        forget_s (float): A track not seen for this long is dropped.
        min_speed (float): Below this speed (m/s) the heading is kept.
    """

    def __init__(self, window_s: float = 1.0, forget_s: float = 2.0, min_speed: float = 0.0):
        self.window_s, self.forget_s, self.min_speed = window_s, forget_s, min_speed
        self.tracks = {}  # id -> [times deque, xy deque, heading, last seen]

    def step(self, track_id: int, t: float, xy: np.ndarray):
        """Add the floor point ``xy`` (2,) of ``track_id`` at time ``t``.

        Returns:
            tuple: the velocity ``(2,)`` m/s and the heading (rad).
        """
        from collections import deque
        st = self.tracks.setdefault(track_id, [deque(), deque(), 0.0, -np.inf])
        times, pts = st[0], st[1]
        times.append(t)
        pts.append(xy)
        st[3] = t
        while times and times[0] < t - self.window_s:
            times.popleft()
            pts.popleft()
        v = track_velocity(np.array(times), np.array(pts), self.window_s)
        st[2] = heading_from_velocity(v, default=st[2], min_speed=self.min_speed)
        return v, st[2]

    def forget(self, t: float):
        """Drop the tracks not seen since ``t - forget_s``."""
        for tid in [k for k, s in self.tracks.items() if s[3] < t - self.forget_s]:
            del self.tracks[tid]
