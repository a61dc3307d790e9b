"""A procedural toy world: articulated person figures with COCO-17 keypoints.

The embedded default data for the demo and the tests (nothing is downloaded).
Each image holds 1-3 figures with human limb proportions, random joint angles,
scales, clothing colours and backgrounds, drawn front- or back-facing, and
partly occluded by each other, by foreground objects and by the image border.
Visibility flags follow COCO and match what is drawn:

* ``v=2``: inside the image and not covered by anything drawn later;
* ``v=1``: inside the image but covered (by a later figure, an occluder, or,
  for the nose and eyes of a back-facing figure, by the figure's own head);
* ``v=0``: outside the image; its coordinates are written as 0 as in COCO.

Rendering is deterministic for ``(seed, image index)`` alone, so any subset
of images can be rendered in any order or process with the same result.
"""
import os
import os.path as osp
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..fileio import atomic_dump_json, atomic_write_bytes
from ..utils.coco_skeleton import COCO_KEYPOINTS, COCO_SKELETON

PERSON_CATEGORY = dict(id=1, name='person', supercategory='person',
                       keypoints=list(COCO_KEYPOINTS), skeleton=COCO_SKELETON)

# Segment lengths as fractions of standing height (anthropometric averages,
# rounded; Drillis & Contini 1966): the figures have human proportions.
TORSO, NECK_HEAD = 0.30, 0.10
UPPER_ARM, FOREARM = 0.17, 0.15
THIGH, SHIN = 0.245, 0.245
SHOULDER_HALF, HIP_HALF, HEAD_R = 0.115, 0.085, 0.062

IMAGE_SIZES = ((320, 240), (240, 320), (288, 288), (352, 256))  # (w, h)


@dataclass
class ToyPerson:
    """One rendered figure.

    Attributes:
        keypoints (np.ndarray): (17, 2) float32 image coordinates, 0 where v=0.
        visible (np.ndarray): (17,) int COCO flags 0/1/2.
        mask (np.ndarray): (H, W) bool, the pixels of this figure that show in
            the final image.
        full_mask (np.ndarray): (H, W) bool, every pixel the figure was drawn on.
        facing (int): +1 facing the camera, -1 facing away.
    """
    keypoints: np.ndarray
    visible: np.ndarray
    mask: np.ndarray
    full_mask: np.ndarray
    facing: int = 1


@dataclass
class ToyImage:
    """A rendered image and its people."""
    image: np.ndarray  # (H, W, 3) uint8 BGR
    people: list = field(default_factory=list)


def _rot(v, a):
    c, s = np.cos(a), np.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def articulate(height, pelvis, tilt, arms, legs, head_tilt=0.0, facing=1):
    """Joint positions of a figure from its joint angles (radians).

    Args:
        height (float): standing height in pixels.
        pelvis (tuple): (x, y) of the pelvis.
        tilt (float): torso lean from vertical.
        arms (np.ndarray): (2, 2) for (left, right) x (raise outwards from
            hanging down, elbow bend).
        legs (np.ndarray): (2, 2) for (left, right) x (spread outwards, knee bend).
        head_tilt (float): head lean relative to the torso.
        facing (int): +1 facing the camera (the person's left is on the image
            right), -1 facing away.

    Returns:
        tuple: ``(keypoints (17, 2) float64, head_center (2,), head_radius)``.
    """
    H = height
    pelvis = np.asarray(pelvis, dtype=np.float64)
    up = _rot(np.array([0.0, -1.0]), tilt)
    side = np.array([-up[1], up[0]]) * facing  # towards the person's left
    neck = pelvis + up * TORSO * H
    head = neck + _rot(up, head_tilt) * NECK_HEAD * H
    kp = np.zeros((17, 2))
    kp[5], kp[6] = neck + side * SHOULDER_HALF * H, neck - side * SHOULDER_HALF * H
    kp[11], kp[12] = pelvis + side * HIP_HALF * H, pelvis - side * HIP_HALF * H
    down = -up
    # Positive angles open the limb outwards on either side, mirrored for the right.
    for i, s, (root, mid, end), (l1, l2), ang in (
            (0, 1, (5, 7, 9), (UPPER_ARM, FOREARM), arms),
            (1, -1, (6, 8, 10), (UPPER_ARM, FOREARM), arms),
            (0, 1, (11, 13, 15), (THIGH, SHIN), legs),
            (1, -1, (12, 14, 16), (THIGH, SHIN), legs)):
        d1 = _rot(down, -ang[i][0] * s * facing)
        kp[mid] = kp[root] + d1 * l1 * H
        kp[end] = kp[mid] + _rot(d1, ang[i][1] * s * facing) * l2 * H
    hr = HEAD_R * H
    head_up = head - neck
    head_up /= np.linalg.norm(head_up) + 1e-9
    head_side = np.array([-head_up[1], head_up[0]]) * facing
    kp[0] = head - head_up * 0.25 * hr
    kp[1], kp[2] = (head + head_up * 0.2 * hr + head_side * 0.4 * hr,
                    head + head_up * 0.2 * hr - head_side * 0.4 * hr)
    kp[3], kp[4] = head + head_side * 0.95 * hr, head - head_side * 0.95 * hr
    return kp, head, hr


def sample_pose(rng, height, center, facing=1):
    """Joint positions of a figure in a random pose.

    Args:
        rng (np.random.Generator): the source of randomness.
        height (float): standing height in pixels.
        center (tuple): (x, y) of the pelvis.
        facing (int): +1 facing the camera, -1 facing away.

    Returns:
        tuple: ``(keypoints (17, 2) float64, head_center (2,), head_radius)``.
    """
    tilt = rng.normal(0, 0.12)
    arms = np.stack([rng.uniform(-0.4, 2.8, 2),
                     rng.uniform(0, 2.3, 2) * rng.choice([1, -1], 2, p=[0.8, 0.2])], 1)
    legs = np.stack([rng.uniform(-0.25, 0.9, 2),
                     rng.uniform(0, 1.6, 2) * rng.choice([1, -1], 2)], 1)
    return articulate(height, center, tilt, arms, legs, rng.normal(0, 0.15), facing)


def draw_figure(canvas, mask, kp, head, hr, height, colors, facing):
    """Draw one figure on ``canvas`` (BGR) and ``mask`` (uint8) in place."""
    shirt, pants, skin, hair = colors
    H = height
    t_arm, t_leg = max(2, int(0.055 * H)), max(2, int(0.075 * H))
    p = np.round(kp).astype(np.int32)
    for img, col in ((canvas, None), (mask, 255)):
        c = (lambda x: x) if col is None else (lambda x: col)
        for a, b in ((11, 13), (13, 15), (12, 14), (14, 16)):
            cv2.line(img, tuple(p[a]), tuple(p[b]), c(pants), t_leg, cv2.LINE_AA)
        torso = np.array([p[5], p[6], p[12], p[11]])
        cv2.fillConvexPoly(img, torso, c(shirt), cv2.LINE_AA)
        for a, b, col_ in ((5, 7, shirt), (6, 8, shirt), (7, 9, skin), (8, 10, skin)):
            cv2.line(img, tuple(p[a]), tuple(p[b]), c(col_), t_arm, cv2.LINE_AA)
        cv2.circle(img, tuple(np.round(head).astype(int)), int(round(hr)),
                   c(skin if facing > 0 else hair), -1, cv2.LINE_AA)
    if facing > 0:  # a face: eyes and nose
        r = max(1, int(0.12 * hr))
        for j in (1, 2):
            cv2.circle(canvas, tuple(p[j]), r, (40, 30, 30), -1, cv2.LINE_AA)
        cv2.circle(canvas, tuple(p[0]), r, (90, 110, 170), -1, cv2.LINE_AA)


def draw_background(rng, w, h):
    """A ``(h, w, 3)`` uint8 BGR room: a colour gradient, blocks and texture noise."""
    c0, c1 = rng.uniform(30, 230, 3), rng.uniform(30, 230, 3)
    vertical = rng.random() < 0.5
    t = np.linspace(0, 1, h if vertical else w)[:, None]
    grad = (c0 * (1 - t) + c1 * t).astype(np.uint8)
    img = np.empty((h, w, 3), np.uint8)
    img[:] = grad[:, None] if vertical else grad[None]
    for _ in range(rng.integers(2, 7)):  # furniture-like blocks
        x0, y0 = rng.integers(0, w), rng.integers(0, h)
        x1, y1 = x0 + rng.integers(10, w // 2), y0 + rng.integers(10, h // 2)
        cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)),
                      tuple(int(v) for v in rng.uniform(20, 235, 3)), -1)
    # Texture noise at half resolution from our own generator (cv2.randn
    # would draw from OpenCV's global RNG and break determinism).
    amp = int(rng.integers(3, 12))
    noise = rng.integers(-amp, amp + 1, size=((h + 1) // 2, (w + 1) // 2, 3), dtype=np.int16)
    noise = cv2.resize(noise, (w, h), interpolation=cv2.INTER_NEAREST)
    return cv2.add(img, noise, dtype=cv2.CV_8U)


def render_image(seed, index, max_people=3):
    """Render image ``index`` of the world ``seed``.

    Args:
        seed (int): world seed.
        index (int): image index; with ``seed`` it fixes everything drawn.
        max_people (int): at most this many figures.

    Returns:
        ToyImage: the BGR image and its people, in drawing order.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    w, h = IMAGE_SIZES[rng.integers(len(IMAGE_SIZES))]
    img = draw_background(rng, w, h)
    n = int(rng.integers(1, max_people + 1))
    people = []
    for _ in range(n):
        height = float(rng.uniform(0.35, 0.9) * h)
        center = (rng.uniform(0.1, 0.9) * w, rng.uniform(0.35, 0.75) * h)
        facing = 1 if rng.random() < 0.85 else -1
        kp, head, hr = sample_pose(rng, height, center, facing)
        colors = (tuple(int(v) for v in rng.uniform(0, 255, 3)),
                  tuple(int(v) for v in rng.uniform(0, 200, 3)),
                  tuple(int(v) for v in np.array([80, 120, 180]) * rng.uniform(0.4, 1.3)),
                  tuple(int(v) for v in rng.uniform(0, 80, 3)))
        mask = np.zeros((h, w), np.uint8)
        draw_figure(img, mask, kp, head, hr, height, colors, facing)
        people.append((kp, facing, mask > 127))
    # Foreground occluders (posts, boxes) hide parts of everyone.
    cover = np.zeros((h, w), np.uint8)
    for _ in range(rng.integers(0, 3)):
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        ow, oh = int(rng.integers(8, w // 4)), int(rng.integers(8, h // 2))
        col = tuple(int(v) for v in rng.uniform(0, 255, 3))
        cv2.rectangle(img, (x0, y0), (x0 + ow, y0 + oh), col, -1)
        cv2.rectangle(cover, (x0, y0), (x0 + ow, y0 + oh), 255, -1)
    cover = cover > 127
    out = []
    # Back to front: each figure is hidden by the occluders and by every
    # figure drawn after it.
    for kp, facing, full in reversed(people):
        vis = np.zeros(17, np.int64)
        xi, yi = np.floor(kp[:, 0]).astype(int), np.floor(kp[:, 1]).astype(int)
        inside = (xi >= 0) & (yi >= 0) & (xi < w) & (yi < h)
        vis[inside] = np.where(cover[yi[inside], xi[inside]], 1, 2)
        if facing < 0:  # the head hides the face of a figure facing away
            vis[:3] = np.minimum(vis[:3], 1)
        kps = kp.astype(np.float32)
        kps[vis == 0] = 0
        out.append(ToyPerson(kps, vis, full & ~cover, full, facing))
        cover = cover | full
    return ToyImage(img, out[::-1])


def person_annotation(person, image_id, ann_id):
    """COCO person-keypoint annotation of one figure, or None if nothing shows.

    Args:
        person (ToyPerson): the figure.
        image_id (int): COCO image id.
        ann_id (int): COCO annotation id.

    Returns:
        dict | None: with ``bbox`` (xywh, the figure's visible extent grown to
        contain every labelled keypoint), ``area`` (visible pixels),
        ``keypoints`` (51 values) and ``num_keypoints``.
    """
    ys, xs = np.nonzero(person.mask)
    labelled = person.visible > 0
    if len(xs) < 20 or labelled.sum() == 0:
        return None
    x0, y0 = min(xs.min(), person.keypoints[labelled, 0].min()), min(
        ys.min(), person.keypoints[labelled, 1].min())
    x1, y1 = max(xs.max() + 1, person.keypoints[labelled, 0].max()), max(
        ys.max() + 1, person.keypoints[labelled, 1].max())
    kps = np.concatenate([person.keypoints, person.visible[:, None]], 1)
    return dict(
        id=int(ann_id), image_id=int(image_id), category_id=1, iscrowd=0,
        bbox=[round(float(v), 2) for v in (x0, y0, x1 - x0, y1 - y0)],
        area=float(len(xs)),
        keypoints=[round(float(v), 2) for v in kps.reshape(-1)],
        num_keypoints=int(labelled.sum()),
        segmentation=[])


def detections_from_gt(annotations, seed, jitter=0.05):
    """A COCO-style person detection file from ground truth, like a detector's.

    Boxes are jittered by ``jitter`` of their size and scored in [0.5, 1.0].

    Args:
        annotations (list[dict]): COCO annotations.
        seed (int): seed for the jitter.
        jitter (float): relative box noise.

    Returns:
        list[dict]: ``{image_id, category_id, bbox, score}`` records.
    """
    rng = np.random.default_rng([int(seed), 7919])
    dets = []
    for ann in annotations:
        x, y, w, h = ann['bbox']
        dx, dy, dw, dh = rng.normal(0, jitter, 4)
        dets.append(dict(image_id=ann['image_id'], category_id=1,
                         bbox=[round(float(v), 2) for v in (
                             x + dx * w, y + dy * h, w * (1 + dw), h * (1 + dh))],
                         score=round(float(rng.uniform(0.5, 1.0)), 4)))
    return dets


def make_split(out_dir, split, num_images, seed, first_index=0, jpeg_quality=95,
               progress=None):
    """Render one split and write its images and COCO annotation file.

    Layout written under ``out_dir``: ``images/{split}/{index:06d}.jpg``,
    ``annotations/toy_{split}.json`` and ``annotations/toy_{split}_dets.json``.

    Args:
        out_dir (str): dataset root.
        split (str): split name, e.g. 'train' or 'val'.
        num_images (int): number of images.
        seed (int): world seed.
        first_index (int): index of the first image, so splits do not overlap.
        jpeg_quality (int): JPEG quality of the images.
        progress (callable, optional): called once per image.

    Returns:
        dict: the COCO annotation dict that was written.
    """
    if num_images < 1:
        raise ValueError(f'num_images must be >= 1, got {num_images}')
    img_dir = osp.join(out_dir, 'images', split)
    os.makedirs(img_dir, exist_ok=True)
    images, anns = [], []
    for i in range(first_index, first_index + num_images):
        toy = render_image(seed, i)
        name = f'{i:06d}.jpg'
        ok, buf = cv2.imencode('.jpg', toy.image, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if not ok:
            raise RuntimeError(f'JPEG encoding failed for image {i}')
        atomic_write_bytes(osp.join(img_dir, name), buf.tobytes())
        h, w = toy.image.shape[:2]
        images.append(dict(id=i + 1, file_name=name, width=w, height=h))
        for k, person in enumerate(toy.people):
            ann = person_annotation(person, i + 1, (i + 1) * 10 + k)
            if ann is not None:
                anns.append(ann)
        if progress is not None:
            progress()
    coco = dict(info=dict(description='lowlight_mm toy world', seed=int(seed)),
                images=images, annotations=anns, categories=[PERSON_CATEGORY])
    atomic_dump_json(coco, osp.join(out_dir, 'annotations', f'toy_{split}.json'))
    atomic_dump_json(detections_from_gt(anns, seed + first_index),
                     osp.join(out_dir, 'annotations', f'toy_{split}_dets.json'))
    return coco
