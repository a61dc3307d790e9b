"""Toy action videos: the toy figures performing the ARID-5 actions, as RGB clips.

Each clip is a 320x240 scene (ARID's frame size) rendered from ``(seed,
index)`` alone: a background of :mod:`lowlight_mm.datasets.toy`, one actor
doing the clip's action with the motion of
:mod:`lowlight_mm.datasets.toy_actions`, sometimes a second person standing
by, foreground occluders, and a hand-held camera's jitter. Every frame comes
with the ground truth: per person and frame the COCO-17 keypoints and
visibility flags (the same rules as the toy images) and the box of what
shows.

Two lightings:

* **well-lit** (``dark=False``): the frames as drawn; the stand-in for
  NTU-60, on which the toy ST-GCN is trained;
* **dark** (``dark=True``): the stand-in for ARID. The scene is captured by
  a dim-light sensor model of its own, not the ISP twin of
  :mod:`lowlight_mm.lowlight.isp` that makes the training night images, so
  the demo tests transfer from synthetic night to a different "real" night:

  1. a Bayer mosaic (B-G / G-R) of the drawn frame in linear radiance
     ``x = (v / 255) ** 2.2``, optionally averaged over the previous
     ``motion_blur`` frames (a long exposure);
  2. photo-electrons ``e ~ Poisson(x * photons)`` (shot noise; ``photons``
     is the expected count of a white pixel, a few dozen in dim light) plus
     ``N(0, read_noise**2)`` (read noise);
  3. an ADC of ``bits`` bits whose full scale is ``photons / exposure``
     electrons: ``DN = clip(round(e / e_per_dn), 0, 2**bits - 1)``, so a
     white pixel reaches ``exposure`` of full scale;
  4. the 8-bit raw ``255 * DN / (2**bits - 1)``, linear, as dark as
     recorded, demosaiced bilinearly (OpenCV).

  The expected ADC value of a photosite of linear value ``x`` is
  ``x * exposure * (2**bits - 1)`` (before clipping), and its variance in
  electrons ``x * photons + read_noise**2``; the tests check both against
  :func:`sensor_moments`.

Detected boxes are simulated from the ground truth, as a detector in the dark
would give them: each frame's box jittered (``box_jitter`` of its size), a
fraction missed (``miss_rate``), with a score; the boxes file says so.
"""
from dataclasses import dataclass, field

import cv2
import numpy as np

from .toy import articulate, draw_background, draw_figure
from .toy_actions import ACTIONS, action_angles

FRAME_SIZE = (320, 240)  # (w, h), as ARID
LUMA = np.array([0.114, 0.587, 0.299])  # BGR weights of Rec. 601 luma

DEFAULT_SENSOR = dict(photons=(25.0, 60.0), read_noise=(1.5, 3.0), bits=6,
                      exposure=(0.16, 0.26), motion_blur=2)


@dataclass
class ToyClip:
    """A rendered clip.

    Attributes:
        frames (np.ndarray): (T, H, W, 3) uint8 BGR.
        keypoints (np.ndarray): (P, T, 17, 2) float32 frame coordinates (0
            where the flag is 0); person 0 is the actor.
        visible (np.ndarray): (P, T, 17) int COCO flags 0/1/2.
        boxes (np.ndarray): (P, T, 4) float32 xywh of what shows of each
            person; zero width where nothing shows.
        label (int): index into :data:`ACTIONS`.
        name (str): the clip's video id.
        sensor (dict | None): the sampled sensor parameters of a dark clip.
    """
    frames: np.ndarray
    keypoints: np.ndarray
    visible: np.ndarray
    boxes: np.ndarray
    label: int
    name: str
    sensor: dict = field(default=None)


def luminance(frames):
    """Mean Rec. 601 luma as a fraction of full scale.

    Args:
        frames (np.ndarray): (..., H, W, 3) uint8 BGR.

    Returns:
        float: in [0, 1].
    """
    return float((frames.reshape(-1, 3).astype(np.float64) @ LUMA).mean() / 255.0)


def sample_sensor(rng, **overrides):
    """Draw one clip's sensor parameters from the ranges of DEFAULT_SENSOR.

    Args:
        rng (np.random.Generator): the source of randomness.
        **overrides: fixed values or (lo, hi) ranges replacing the defaults.

    Returns:
        dict: ``photons``, ``read_noise``, ``exposure`` floats, ``bits`` and
        ``motion_blur`` ints.
    """
    spec = dict(DEFAULT_SENSOR, **overrides)
    out = {}
    for key, val in spec.items():
        if isinstance(val, (tuple, list)):
            val = float(rng.uniform(*val))
        out[key] = val
    out['bits'], out['motion_blur'] = int(out['bits']), int(out['motion_blur'])
    return out


def bayer_channels(h, w):
    """BGR channel index sampled at each photosite of a B-G / G-R Bayer mosaic.

    Returns:
        np.ndarray: (h, w) int64 in {0, 1, 2}.
    """
    chan = np.ones((h, w), np.int64)
    chan[0::2, 0::2] = 0
    chan[1::2, 1::2] = 2
    return chan


def sensor_raw(linear, rng, photons, read_noise, bits, exposure, **_):
    """The dim-light sensor: shot noise, read noise and a low-bit ADC.

    Args:
        linear (np.ndarray): photosite radiance in [0, 1], any shape.
        rng (np.random.Generator): noise source.
        photons (float): expected photo-electrons of a white photosite.
        read_noise (float): read noise std in electrons.
        bits (int): ADC bit depth.
        exposure (float): the fraction of full scale a white photosite reaches.

    Returns:
        np.ndarray: the same shape, int ADC values in [0, 2**bits - 1].
    """
    electrons = rng.poisson(np.clip(linear, 0, 1) * photons).astype(np.float32)
    electrons += rng.standard_normal(linear.shape, dtype=np.float32) * np.float32(read_noise)
    dn_max = 2**bits - 1
    e_per_dn = photons / exposure / dn_max
    return np.clip(np.rint(electrons / np.float32(e_per_dn)), 0, dn_max).astype(np.int32)


def sensor_moments(x, photons, read_noise, bits, exposure, **_):
    """Closed-form mean and variance of the ADC value of a photosite of radiance ``x``.

    Poisson shot noise has variance equal to its mean; independent Gaussian
    read noise adds its variance; rounding to ADC steps adds ``1/12`` step
    squared. Valid away from the clipping bounds.

    Args:
        x (float | np.ndarray): linear radiance.
        photons, read_noise, bits, exposure: as :func:`sensor_raw`.

    Returns:
        tuple: ``(mean_dn, var_dn, e_per_dn)``.
    """
    dn_max = 2**bits - 1
    e_per_dn = photons / exposure / dn_max
    lam = np.asarray(x, np.float64) * photons
    return lam / e_per_dn, (lam + read_noise**2) / e_per_dn**2 + 1 / 12, e_per_dn


def _visible_box(mask, kp, vis):
    """xywh of a person's visible pixels grown to its labelled keypoints."""
    ys, xs = np.nonzero(mask)
    lab = vis > 0
    if len(xs) < 20 or not lab.any():
        return np.zeros(4, np.float32)
    x0, y0 = min(xs.min(), kp[lab, 0].min()), min(ys.min(), kp[lab, 1].min())
    x1, y1 = max(xs.max() + 1, kp[lab, 0].max()), max(ys.max() + 1, kp[lab, 1].max())
    return np.array([x0, y0, x1 - x0, y1 - y0], np.float32)


def _colors(rng):
    return (tuple(int(v) for v in rng.uniform(0, 255, 3)),
            tuple(int(v) for v in rng.uniform(0, 200, 3)),
            tuple(int(v) for v in np.array([80, 120, 180]) * rng.uniform(0.4, 1.3)),
            tuple(int(v) for v in rng.uniform(0, 80, 3)))


def clip_name(index, label, dark):
    """The video id of a clip, e.g. ``'dark_sit_down_200003'``."""
    return f'{"dark" if dark else "lit"}_{ACTIONS[int(label)].replace(" ", "_")}_{int(index):06d}'


def _cast(rng, label, w, h, two_people_prob):
    """The actor (last) and, with ``two_people_prob``, a bystander (first)."""
    height = rng.uniform(0.45, 0.7) * h
    x_act = rng.uniform(0.3, 0.7) * w
    params = dict(start=rng.uniform(0, 0.2), length=rng.uniform(0.6, 0.75),
                  hops=int(rng.integers(1, 4)))
    people = [dict(action=ACTIONS[int(label)], params=params, height=height,
                   pelvis=(x_act, 0.62 * h + rng.uniform(-0.04, 0.04) * h),
                   tilt=rng.normal(0, 0.05), facing=1 if rng.random() < 0.85 else -1,
                   colors=_colors(rng))]
    if rng.random() < two_people_prob:
        # A bystander, smaller (further back) and to one side, barely moving.
        side = -1 if x_act > w / 2 else 1
        h2 = height * rng.uniform(0.55, 0.8)
        people.insert(0, dict(action=None, height=h2,
                              pelvis=(x_act + side * rng.uniform(0.25, 0.4) * w,
                                      0.55 * h + rng.uniform(-0.03, 0.03) * h),
                              tilt=rng.normal(0, 0.05), facing=1, colors=_colors(rng),
                              sway=rng.uniform(0, 2 * np.pi)))
    return people


def _occluders(rng, w, h, pad):
    """Up to two coloured boxes in the scene: ``[((x0, y0, x1, y1), bgr)]``."""
    occluders = []
    for _ in range(int(rng.integers(0, 3))):
        x0, y0 = int(rng.integers(0, w + 2 * pad)), int(rng.integers(h // 3, h + 2 * pad))
        ow, oh = int(rng.integers(8, w // 6)), int(rng.integers(8, h // 3))
        occluders.append(((x0, y0, x0 + ow, y0 + oh),
                          tuple(int(v) for v in rng.uniform(0, 255, 3))))
    return occluders


def _camera_shake(rng, num_frames, jitter_px, pad):
    """A random walk of the camera, pulled back to centre: ``(T, 2)`` pixels."""
    shake = np.zeros((num_frames, 2))
    for i in range(1, num_frames):
        shake[i] = 0.7 * shake[i - 1] + rng.normal(0, jitter_px, 2)
    return np.clip(shake, -pad + 1, pad - 1)


def _motion(person, t):
    """``(dy, arms, legs)`` per frame: the action's angles, or a bystander's sway."""
    if person['action'] is not None:
        return action_angles(person['action'], t, person['params'])
    num_frames = len(t)
    sway = 0.05 * np.sin(2 * np.pi * t + person['sway'])
    arms = np.tile(np.array([[0.15, 0.2], [0.15, 0.2]]), (num_frames, 1, 1))
    arms[:, :, 0] += sway[:, None]
    legs = np.tile(np.array([[0.08, 0.0], [0.08, 0.0]]), (num_frames, 1, 1))
    return np.zeros(num_frames), arms, legs


def _draw_scene(bg, people, motion, occluders, f, ox, oy):
    """Frame ``f`` of the scene: the canvas, each figure's ``(kp, mask, facing)``, the cover."""
    canvas = bg.copy()
    drawn = []
    for p, (dy, arms, legs) in zip(people, motion):
        px, py = p['pelvis']
        pelvis = (px + ox, py + dy[f] * p['height'] + oy)
        kp, head, hr = articulate(p['height'], pelvis, p['tilt'], arms[f], legs[f],
                                  0.0, p['facing'])
        mask = np.zeros(canvas.shape[:2], np.uint8)
        draw_figure(canvas, mask, kp, head, hr, p['height'], p['colors'], p['facing'])
        drawn.append((kp, mask > 127, p['facing']))
    cover = np.zeros(canvas.shape[:2], np.uint8)
    for (x0, y0, x1, y1), col in occluders:
        cv2.rectangle(canvas, (x0, y0), (x1, y1), col, -1)
        cv2.rectangle(cover, (x0, y0), (x1, y1), 255, -1)
    return canvas, drawn, cover > 127


def _frame_truth(drawn, cover, ix, iy, w, h, kps, vis, boxes, f):
    """Each figure's keypoints, visibility and visible box in the frame's window.

    Back to front, as the toy images: what is in front covers what is behind.
    Fills ``kps[:, f]``, ``vis[:, f]`` and ``boxes[:, f]``.
    """
    cover = cover[iy:iy + h, ix:ix + w]
    for k in reversed(range(len(drawn))):
        kp, full, facing = drawn[k]
        kp = kp - (ix, iy)
        full = full[iy:iy + h, ix:ix + w]
        xi, yi = np.floor(kp[:, 0]).astype(int), np.floor(kp[:, 1]).astype(int)
        inside = (xi >= 0) & (yi >= 0) & (xi < w) & (yi < h)
        v = np.zeros(17, np.int64)
        v[inside] = np.where(cover[yi[inside], xi[inside]], 1, 2)
        if facing < 0:
            v[:3] = np.minimum(v[:3], 1)
        kp = kp.astype(np.float32)
        kp[v == 0] = 0
        kps[k, f], vis[k, f] = kp, v
        boxes[k, f] = _visible_box(full & ~cover, kp, v)
        cover = cover | full


def render_clip(seed, index, label, num_frames=32, dark=False, two_people_prob=0.3,
                jitter_px=3.0, sensor=None, capture=True):
    """Render clip ``index`` of the world ``seed``.

    Args:
        seed (int): world seed.
        index (int): clip index; with ``seed`` it fixes the scene, the motion
            and (for dark clips) the noise.
        label (int): the actor's action, an index into :data:`ACTIONS`.
        num_frames (int): T.
        dark (bool): capture with the dim-light sensor model.
        two_people_prob (float): probability of a second, idle person.
        jitter_px (float): std of the camera's per-frame shake in pixels.
        sensor (dict, optional): overrides of :data:`DEFAULT_SENSOR`.
        capture (bool): False skips the (costly) sensor noise of a dark clip
            and returns the frames as drawn; the ground truth and the sensor
            parameters are the same (for a rerun that has the video).

    Returns:
        ToyClip: frames, per-person per-frame ground truth and the label.
    """
    if not 0 <= int(label) < len(ACTIONS):
        raise ValueError(f'label must be in 0..{len(ACTIONS) - 1}, got {label}')
    rng = np.random.default_rng([int(seed), 611953, int(index)])
    w, h = FRAME_SIZE
    pad = int(4 * jitter_px) + 2
    # The scene is larger than the frame by the shake's margin; each frame
    # is a window into it.
    bg = draw_background(rng, w + 2 * pad, h + 2 * pad)
    t = np.linspace(0, 1, num_frames)
    people = _cast(rng, label, w, h, two_people_prob)
    occluders = _occluders(rng, w, h, pad)
    shake = _camera_shake(rng, num_frames, jitter_px, pad)
    motion = [_motion(p, t) for p in people]

    P = len(people)
    frames = np.empty((num_frames, h, w, 3), np.uint8)
    kps = np.zeros((P, num_frames, 17, 2), np.float32)
    vis = np.zeros((P, num_frames, 17), np.int64)
    boxes = np.zeros((P, num_frames, 4), np.float32)
    for f in range(num_frames):
        ox, oy = pad + shake[f]
        canvas, drawn, cover = _draw_scene(bg, people, motion, occluders, f, ox, oy)
        # Crop the frame's window; the ground truth moves into frame coordinates.
        ix, iy = int(round(ox)), int(round(oy))
        frames[f] = canvas[iy:iy + h, ix:ix + w]
        _frame_truth(drawn, cover, ix, iy, w, h, kps, vis, boxes, f)
    # The actor first.
    order = [P - 1] + list(range(P - 1))
    kps, vis, boxes = kps[order], vis[order], boxes[order]
    name = clip_name(index, label, dark)
    params = None
    if dark:
        params = sample_sensor(rng, **(sensor or {}))
        if capture:
            frames = capture_dark(frames, rng, params)
    return ToyClip(frames, kps, vis, boxes, int(label), name, params)


def capture_dark(frames, rng, params):
    """Capture well-lit frames with the dim-light sensor (see the module doc).

    Each photosite of a Bayer mosaic sees one colour of the drawn frame, in
    linear light, averaged over ``motion_blur`` frames; the sensor adds its
    noise and quantises; OpenCV's bilinear demosaic gives the BGR frame.

    Args:
        frames (np.ndarray): (T, H, W, 3) uint8 BGR, the scene as drawn.
        rng (np.random.Generator): noise source.
        params (dict): from :func:`sample_sensor`.

    Returns:
        np.ndarray: (T, H, W, 3) uint8, the dark capture.
    """
    T, h, w = frames.shape[:3]
    chan = bayer_channels(h, w)
    mosaic = np.take_along_axis(frames, np.broadcast_to(chan[None, :, :, None], (T, h, w, 1)),
                                3)[..., 0]
    lut = ((np.arange(256) / 255.0) ** 2.2).astype(np.float32)
    linear = lut[mosaic]
    k = max(1, params['motion_blur'])
    if k > 1:  # an exposure spanning k frames: the running mean of the radiance
        c = np.cumsum(np.concatenate([np.repeat(linear[:1], k - 1, 0), linear]), 0)
        c = np.concatenate([np.zeros_like(c[:1]), c])
        linear = (c[k:] - c[:-k]) / k
    dn = sensor_raw(linear, rng, **params)
    dn_max = 2**params['bits'] - 1
    raw8 = np.rint(dn * (255.0 / dn_max)).astype(np.uint8)
    return np.stack([cv2.cvtColor(r, cv2.COLOR_BayerRG2BGR) for r in raw8])


def detections_from_clip(clip, rng, box_jitter=0.05, miss_rate=0.1, min_score=0.6):
    """Simulated per-frame detector boxes of a clip.

    Args:
        clip (ToyClip): the rendered clip.
        rng (np.random.Generator): noise source.
        box_jitter (float): std of the box noise as a fraction of its size.
        miss_rate (float): probability that a person's box is missing in a
            frame.
        min_score (float): scores are drawn from [min_score, 1].

    Returns:
        list[dict]: ``{video, frame, bbox (xywh), score, category_id}``.
    """
    out = []
    P, T = clip.boxes.shape[:2]
    for f in range(T):
        for p in range(P):
            x, y, bw, bh = clip.boxes[p, f]
            if bw <= 0 or bh <= 0 or rng.random() < miss_rate:
                continue
            dx, dy, dw, dh = rng.normal(0, box_jitter, 4)
            nw, nh = bw * (1 + dw), bh * (1 + dh)
            if nw <= 1 or nh <= 1:
                continue
            out.append(dict(video=clip.name, frame=f,
                            bbox=[round(float(v), 2) for v in (x + dx * bw, y + dy * bh, nw, nh)],
                            score=round(float(rng.uniform(min_score, 1.0)), 4),
                            category_id=1))
    return out


def write_video(path, frames, fps=15, quality=95):
    """Write (T, H, W, 3) BGR frames as MJPG .avi (works in every OpenCV build).

    Args:
        path (str): output path, ``.avi``.
        frames (np.ndarray): (T, H, W, 3) uint8.
        fps (float): frame rate.
        quality (int): JPEG quality.
    """
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*'MJPG'), fps, (w, h))
    if not writer.isOpened():
        raise RuntimeError(f'cv2.VideoWriter cannot open {path} with MJPG')
    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, quality)
    for fr in frames:
        writer.write(fr)
    writer.release()
