"""Write toy action video sets: clips, boxes, labels and ground truth on disk.

The layout under ``out_dir/<set>/`` (one set per call of :func:`make_set`):

* ``videos/<video id>.avi``: MJPG clips, 320x240;
* ``boxes.json``: simulated detections in the boxes schema that
  ``tools/dataset_converters/extract_poses.py --boxes`` reads (its COCO-style
  form: ``images`` naming ``video`` and ``frame``, ``annotations`` with
  ``bbox`` xywh and ``score``), with an ``info`` record that says how the
  boxes were made (ground truth + jitter + misses, not a detector);
* ``labels.json``: ``{video id: label}``, ARID-5 order;
* ``gt.pkl``: per video the ground truth (keypoints, flags, boxes, label,
  sensor parameters of a dark clip).

Clip ``k`` of a set has label ``k % 5`` and world index ``first_index + k``,
so sets with different ``first_index`` never share a clip.
"""
import os
import os.path as osp
import pickle

import numpy as np

from ..fileio import atomic_dump_json, atomic_dump_pickle, atomic_path
from .toy_actions import ACTIONS
from .toy_videos import (clip_name, detections_from_clip, luminance, render_clip,
                         write_video)

__all__ = ['make_set']


def make_set(out_dir, name, num_clips, seed, first_index, dark, num_frames=32,
             box_jitter=0.05, miss_rate=0.1, two_people_prob=0.3, progress=None):
    """Render one set of clips (resumable: videos already written are kept).

    Args:
        out_dir (str): root of the sets.
        name (str): set name, e.g. ``'lit_train'`` or ``'dark_test'``.
        num_clips (int): clips, balanced over the five classes.
        seed (int): world seed.
        first_index (int): world index of the set's first clip.
        dark (bool): capture with the dim-light sensor model.
        num_frames (int): frames per clip.
        box_jitter (float): relative std of the simulated box noise.
        miss_rate (float): fraction of person-frames with no box.
        two_people_prob (float): probability of a bystander.
        progress (callable, optional): called once per clip.

    Returns:
        dict: ``{'videos': [ids], 'mean_luminance': float}``.
    """
    if num_clips < 1:
        raise ValueError(f'num_clips must be >= 1, got {num_clips}')
    root = osp.join(out_dir, name)
    vid_dir = osp.join(root, 'videos')
    os.makedirs(vid_dir, exist_ok=True)
    gt_path = osp.join(root, 'gt.pkl')
    old = {}
    if osp.isfile(gt_path):
        with open(gt_path, 'rb') as f:
            old = pickle.load(f)
    images, anns, labels, gt, lum = [], [], {}, {}, []
    for k in range(num_clips):
        label = k % len(ACTIONS)
        vid = clip_name(first_index + k, label, dark)
        path = osp.join(vid_dir, vid + '.avi')
        # Done before (video and its luminance on record): only the ground truth again.
        done = osp.isfile(path) and 'luminance' in old.get(vid, {})
        clip = render_clip(seed, first_index + k, label, num_frames=num_frames, dark=dark,
                           two_people_prob=two_people_prob, capture=not done)
        if done:
            lum_k = old[vid]['luminance']
        else:
            with atomic_path(path) as tmp:
                write_video(tmp, clip.frames)
            lum_k = luminance(clip.frames)
        rng = np.random.default_rng([int(seed), 15485863, first_index + k])
        frame_ids = {}
        for det in detections_from_clip(clip, rng, box_jitter, miss_rate):
            if det['frame'] not in frame_ids:
                images.append(dict(id=len(images) + 1, video=det['video'], frame=det['frame']))
                frame_ids[det['frame']] = images[-1]['id']
            anns.append(dict(id=len(anns) + 1, image_id=frame_ids[det['frame']],
                             bbox=det['bbox'], score=det['score'], category_id=1))
        labels[clip.name] = clip.label
        gt[clip.name] = dict(keypoints=clip.keypoints, visible=clip.visible,
                             boxes=clip.boxes, label=clip.label, sensor=clip.sensor,
                             img_shape=clip.frames.shape[1:3], luminance=lum_k)
        lum.append(lum_k)
        if progress is not None:
            progress()
    info = dict(description=f'lowlight_mm toy action videos, set {name!r}',
                boxes='simulated detections: ground-truth boxes of what shows, '
                      f'jittered by N(0, {box_jitter}) of their size, {miss_rate:.0%} of '
                      'person-frames missed, scores U(0.6, 1); not a detector',
                seed=int(seed), first_index=int(first_index), dark=bool(dark),
                num_frames=int(num_frames))
    atomic_dump_json(dict(info=info, images=images, annotations=anns),
                     osp.join(root, 'boxes.json'))
    atomic_dump_json(labels, osp.join(root, 'labels.json'), indent=0)
    atomic_dump_pickle(gt, gt_path)
    return dict(videos=list(labels), mean_luminance=float(np.mean(lum)))
