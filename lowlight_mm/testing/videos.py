"""Toy-world videos for tests and benchmarks: the figures of :mod:`lowlight_mm.datasets.toy` acting and walking.

For tests and benchmarks of the video tools (``extract_poses.py``, the
streaming recogniser): each person does one of the toy actions
(:data:`lowlight_mm.datasets.toy_actions.ACTIONS`) while walking from one
horizontal position to another, so two people can cross. The ground truth per
frame is returned: the rendered keypoints and each figure's drawn box.
"""
import os
import os.path as osp
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..datasets.toy import articulate, draw_background, draw_figure
from ..datasets.toy_actions import ACTIONS, action_angles

__all__ = ['ToyActor', 'ToyVideo', 'render_toy_frames', 'write_video', 'write_toy_video',
           'boxes_records', 'darken']

_FOURCC = {'.avi': 'MJPG', '.mp4': 'mp4v'}


@dataclass
class ToyActor:
    """One person of a toy video.

    Attributes:
        action (str): One of the toy actions.
        x (tuple[float, float]): Pelvis x at the first and last frame, as
            fractions of the width (equal values: standing still).
        height (float): Standing height as a fraction of the frame height.
        colors (tuple | None): ``(shirt, pants, skin, hair)`` BGR; random if None.
    """
    action: str = 'drink'
    x: Tuple[float, float] = (0.5, 0.5)
    height: float = 0.7
    colors: Optional[tuple] = None


@dataclass
class ToyVideo:
    """Rendered frames and their ground truth.

    Attributes:
        frames (list[np.ndarray]): T frames ``(H, W, 3)`` uint8 BGR.
        keypoints (np.ndarray): ``(P, T, 17, 2)`` float32 rendered joints.
        boxes (np.ndarray): ``(P, T, 4)`` float32 xywh boxes of what was drawn
            of each figure (head, limbs, torso).
    """
    frames: List[np.ndarray]
    keypoints: np.ndarray
    boxes: np.ndarray


def render_toy_frames(actors: Sequence[ToyActor], num_frames: int = 32,
                      img_shape: Tuple[int, int] = (240, 320), seed: int = 0) -> ToyVideo:
    """Render a toy video in memory.

    Args:
        actors (list[ToyActor]): The people, drawn in this order (later ones
            in front).
        num_frames (int): T.
        img_shape (tuple): ``(h, w)``.
        seed (int): Fixes the background, colours and action timing.

    Returns:
        ToyVideo: frames, keypoints and boxes.
    """
    rng = np.random.default_rng([int(seed), 7919])
    h, w = img_shape
    bg = draw_background(rng, w, h)
    t = np.linspace(0, 1, num_frames)
    tracks = []
    for a in actors:
        if a.action not in ACTIONS:
            raise ValueError(f'unknown toy action {a.action!r}; expected one of {ACTIONS}')
        params = dict(start=rng.uniform(0, 0.2), length=rng.uniform(0.6, 0.75),
                      hops=int(rng.integers(1, 3)))
        dy, arms, legs = action_angles(a.action, t, params)
        skin = np.array([80, 120, 180]) * rng.uniform(0.6, 1.2)
        colors = a.colors or (tuple(int(v) for v in rng.uniform(0, 255, 3)),
                              tuple(int(v) for v in rng.uniform(0, 200, 3)),
                              tuple(int(v) for v in skin),
                              tuple(int(v) for v in rng.uniform(0, 80, 3)))
        tracks.append((a, dy, arms, legs, colors))
    frames, kps, boxes = [], np.zeros((len(actors), num_frames, 17, 2), np.float32), \
        np.zeros((len(actors), num_frames, 4), np.float32)
    for i in range(num_frames):
        img = bg.copy()
        for p, (a, dy, arms, legs, colors) in enumerate(tracks):
            height = a.height * h
            x = (a.x[0] + (a.x[1] - a.x[0]) * t[i]) * w
            pelvis = (x, 0.62 * h + dy[i] * height)
            kp, head, hr = articulate(height, pelvis, 0.0, arms[i], legs[i])
            mask = np.zeros((h, w), np.uint8)
            draw_figure(img, mask, kp, head, hr, height, colors, 1)
            ys, xs = np.nonzero(mask)
            if len(xs):
                boxes[p, i] = (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                               ys.max() - ys.min() + 1)
            kps[p, i] = kp
        frames.append(img)
    return ToyVideo(frames, kps, boxes)


def write_video(path: str, frames: Sequence[np.ndarray], fps: float = 30.0) -> str:
    """Write BGR frames as a video (MJPG in ``.avi``, mp4v in ``.mp4``), or as a
    folder of ``000000.jpg`` files when ``path`` has no video extension.

    Returns:
        str: ``path``.
    """
    ext = osp.splitext(path)[1].lower()
    if ext not in _FOURCC:
        os.makedirs(path, exist_ok=True)
        for i, f in enumerate(frames):
            cv2.imwrite(osp.join(path, f'{i:06d}.jpg'), f)
        return path
    os.makedirs(osp.dirname(osp.abspath(path)), exist_ok=True)
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*_FOURCC[ext]), fps, (w, h))
    if not vw.isOpened():
        raise OSError(f'{path}: OpenCV cannot write {_FOURCC[ext]} video here')
    try:
        for f in frames:
            vw.write(f)
    finally:
        vw.release()
    return path


def write_toy_video(path: str, actors: Sequence[ToyActor], num_frames: int = 32,
                    img_shape: Tuple[int, int] = (240, 320), seed: int = 0,
                    fps: float = 30.0) -> ToyVideo:
    """:func:`render_toy_frames`, then :func:`write_video`."""
    vid = render_toy_frames(actors, num_frames, img_shape, seed)
    write_video(path, vid.frames, fps)
    return vid


def boxes_records(video_id: str, boxes: np.ndarray, score: float = 1.0) -> List[dict]:
    """The rendered boxes as ``--boxes`` JSON records (the list form).

    Args:
        video_id (str): The video's id.
        boxes (np.ndarray): ``(P, T, 4)`` xywh; all-zero boxes (a figure out
            of the frame) are left out.
        score (float): Score of every box.

    Returns:
        list[dict]: ``{video, frame, bbox, score, category_id}``.
    """
    out = []
    for t in range(boxes.shape[1]):
        for p in range(boxes.shape[0]):
            b = boxes[p, t]
            if b[2] > 0 and b[3] > 0:
                out.append(dict(video=video_id, frame=t, bbox=[float(v) for v in b],
                                score=float(score), category_id=1))
    return out


def darken(frames: Sequence[np.ndarray], gamma: float = 2.0, gain: float = 0.35,
           noise: float = 4.0, seed: int = 0) -> List[np.ndarray]:
    """Well-lit frames made dark the simple way: ``255 * gain * (x / 255) ** gamma + noise``.

    The dark video of the online benchmarks and tests ("gamma 2, x0.35,
    noise"): a power curve and a gain pull the mean down (the toy
    world's frames to a mean luma of about 20 of 255), then Gaussian noise
    of ``noise`` levels (seeded) is added and the result rounded and clipped.
    The project's sensor model (``datasets.toy_videos.capture_dark``) is the
    other, physical way.

    Args:
        frames (list[np.ndarray]): ``(H, W, 3)`` uint8 BGR.
        gamma (float): Exponent of the curve on ``[0, 1]``.
        gain (float): Factor after the curve.
        noise (float): Standard deviation of the additive noise, in levels.
        seed (int): Noise seed.

    Returns:
        list[np.ndarray]: The dark frames, uint8.
    """
    rng = np.random.default_rng([int(seed), 32])
    lut = 255.0 * gain * (np.arange(256) / 255.0) ** gamma
    out = []
    for f in frames:
        x = lut[f] + rng.normal(0.0, noise, f.shape)
        out.append(np.clip(np.rint(x), 0, 255).astype(np.uint8))
    return out
