"""Toy-world action clips: COCO-17 skeleton sequences in MMAction2's format.

The figures of :mod:`lowlight_mm.datasets.toy` move through the five ARID
classes that the method evaluates (drink, jump, pick up, sit down, stand up),
with random body size, position, speed, phase, joint noise and confidence
scores. The clips are written as MMAction2 skeleton annotations, so the
standard ``PoseDataset`` and ST-GCN pipeline read them unchanged.
"""
import numpy as np

from .toy import articulate

ACTIONS = ('drink', 'jump', 'pickup', 'sit down', 'stand up')


def _smoothstep(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


def action_angles(action, t, rng_params):
    """Pelvis offset and joint angles of ``action`` at normalised times ``t``.

    Args:
        action (str): one of :data:`ACTIONS`.
        t (np.ndarray): (T,) times in [0, 1].
        rng_params (dict): per-clip randomness (``start``, ``length``, ``hops``).

    Returns:
        tuple: ``(dy (T,) pelvis drop in heights, arms (T, 2, 2), legs (T, 2, 2))``.
    """
    T = len(t)
    u = np.clip((t - rng_params['start']) / rng_params['length'], 0, 1)
    bump = np.sin(np.pi * u)
    arms = np.zeros((T, 2, 2))
    legs = np.zeros((T, 2, 2))
    arms[:, :, 0] = 0.15
    legs[:, :, 0] = 0.08
    dy = np.zeros(T)
    if action == 'drink':  # the right hand comes up to the mouth and back
        arms[:, 1, 0] = 0.15 + 0.35 * bump
        arms[:, 1, 1] = 2.7 * bump
    elif action == 'jump':
        air = np.maximum(0, np.sin(2 * np.pi * rng_params['hops'] * u))
        dy = -0.22 * air
        legs[:, :, 1] = (0.9 * (1 - air) * (u > 0) * (u < 1))[:, None]
        arms[:, :, 0] = 0.15 + 0.6 * air[:, None]
    elif action == 'pickup':  # crouch, reach down with the right hand, rise
        dy = 0.2 * bump
        legs[:, :, 0] = 0.08 + 0.3 * bump[:, None]
        legs[:, :, 1] = 1.3 * bump[:, None]
        arms[:, 1, 0] = 0.15 + 0.25 * bump
    elif action in ('sit down', 'stand up'):
        s = _smoothstep(u) if action == 'sit down' else 1 - _smoothstep(u)
        dy = 0.24 * s
        legs[:, :, 0] = 0.08 + 0.45 * s[:, None]
        legs[:, :, 1] = 1.5 * s[:, None]
        arms[:, :, 1] = 0.6 * s[:, None]
    else:
        raise ValueError(f'unknown toy action {action!r}; expected one of {ACTIONS}')
    return dy, arms, legs


def make_clip(seed, index, label, num_frames=48, img_shape=(240, 320)):
    """One toy action clip as an MMAction2 skeleton annotation.

    Args:
        seed (int): world seed.
        index (int): clip index; with ``seed`` it fixes the clip.
        label (int): index into :data:`ACTIONS`.
        num_frames (int): T.
        img_shape (tuple): (h, w) of the imaginary video.

    Returns:
        dict: ``frame_dir, label, img_shape, original_shape, total_frames,
        keypoint (1, T, 17, 2) float32, keypoint_score (1, T, 17) float32``.
    """
    rng = np.random.default_rng([int(seed), 104729, int(index)])
    h, w = img_shape
    height = rng.uniform(0.45, 0.8) * h
    x0 = rng.uniform(0.3, 0.7) * w
    y0 = 0.62 * h + rng.uniform(-0.05, 0.05) * h
    params = dict(start=rng.uniform(0, 0.25), length=rng.uniform(0.6, 0.75),
                  hops=int(rng.integers(1, 4)))
    t = np.linspace(0, 1, num_frames)
    dy, arms, legs = action_angles(ACTIONS[label], t, params)
    tilt = rng.normal(0, 0.05)
    kps = np.stack([articulate(height, (x0, y0 + d * height), tilt, a, lg)[0]
                    for d, a, lg in zip(dy, arms, legs)])
    kps += rng.normal(0, 0.008 * height, kps.shape)  # detector jitter
    scores = rng.uniform(0.75, 1.0, kps.shape[:2])
    weak = rng.random(scores.shape) < 0.08  # occasional unreliable joints
    scores[weak] = rng.uniform(0.05, 0.4, weak.sum())
    kps[weak] += rng.normal(0, 0.08 * height, (weak.sum(), 2))
    return dict(
        frame_dir=f'toy_{ACTIONS[label].replace(" ", "_")}_{index:05d}',
        label=int(label), img_shape=(h, w), original_shape=(h, w),
        total_frames=num_frames,
        keypoint=kps[None].astype(np.float32),
        keypoint_score=scores[None].astype(np.float32))


def make_annotations(num_train, num_val, seed, num_frames=48):
    """Train and val clips, balanced over :data:`ACTIONS`.

    Args:
        num_train (int): training clips per class.
        num_val (int): validation clips per class.
        seed (int): world seed.
        num_frames (int): frames per clip.

    Returns:
        dict: ``dict(split=dict(toy_train=[...], toy_val=[...]), annotations=[...])``.
    """
    anns, split = [], dict(toy_train=[], toy_val=[])
    k = 0
    for name, n in (('toy_train', num_train), ('toy_val', num_val)):
        for _ in range(n):
            for label in range(len(ACTIONS)):
                ann = make_clip(seed, k, label, num_frames)
                anns.append(ann)
                split[name].append(ann['frame_dir'])
                k += 1
    return dict(split=split, annotations=anns)
