"""Benchmark: the keypoint-score filter's accuracy cost, top-1 of the toy ST-GCN on labelled toy clips.

The online path can put a :class:`~lowlight_mm.action.KeypointScoreFilter`
in the recogniser's pipeline (``ActionStream(thresholds=...)``). Whether it
helps the schedule's agreement is bench_schedule.py's measure; this script
measures what it costs (or gains) in accuracy, with labels that do not come
from the code under test: each clip is one person rendered by
:func:`~lowlight_mm.testing.videos.render_toy_frames` doing a known toy
action (``--clips`` seeds per action, the person's path and height drawn
from the seed), 640x480, 48 frames (the stream's window), written as MJPG
``.avi`` and read back as the stream reads it, lit and darkened
(``testing.videos.darken``). The zoo's M_b (day) and M_a (night) pose
models give its poses on the rendered box of every frame (ONNX Runtime,
flip off, as the every-frame stream), and the zoo's toy ST-GCN
(``ActionModel``, ONNX Runtime) labels the whole clip once, with no filter
and with each ``--thresholds`` (floats, or ``FILE:METHOD`` for a thresholds
JSON that ``fit_threshold.py`` wrote; ``M_b=...`` / ``M_a=...`` for one pose
model only). Prints top-1 per pose model, light and threshold, the clips
the filter changes (right to wrong and wrong to right), and a McNemar exact
p of the pair. One thread. Usage::

    python benchmarks/bench_action_filter.py --clips 20 --thresholds 0.3 \\
        M_b=/tmp/t_mb.json:otsu M_a=/tmp/t_ma.json:otsu
"""
import argparse
import os
import os.path as osp
import shutil
import sys
import tempfile
from math import comb

import cv2
import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

import lowlight_mm  # noqa: E402,F401
from bench_extract import quiet  # noqa: E402
from bench_schedule import ACTION, POSES, ROOT, build_models  # noqa: E402
from lowlight_mm.datasets.toy_actions import ACTIONS  # noqa: E402
from lowlight_mm.testing.videos import ToyActor, darken, render_toy_frames, write_video  # noqa: E402,E501


def clip(action, seed, size, frames, tmp, light):
    """(frames read back from the .avi, rendered boxes (T, 4) xyxy) of one labelled clip."""
    rng = np.random.default_rng([int(seed), 4242, ACTIONS.index(action)])
    x0 = rng.uniform(0.25, 0.75)
    x1 = float(np.clip(x0 + rng.uniform(-0.2, 0.2), 0.15, 0.85))
    toy = render_toy_frames([ToyActor(action, (x0, x1), height=rng.uniform(0.5, 0.75))],
                            frames, img_shape=size, seed=seed)
    imgs = toy.frames if light == 'lit' else darken(toy.frames, seed=seed)
    path = write_video(osp.join(tmp, 'clip.avi'), imgs)
    cap = cv2.VideoCapture(path)
    read = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        read.append(img)
    cap.release()
    b = toy.boxes[0]
    return read, np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], 1)


def mcnemar(b, c):
    """Two-sided exact McNemar p of b and c discordant pairs."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2 ** n)


def parse_thresholds(items):
    """[(name, pose or None, spec)]: the no-filter baseline first."""
    out = [('none', None, None)]
    for it in items:
        pose, _, spec = it.rpartition('=') if '=' in it.split(':')[0] else ('', '', it)
        try:
            value = float(spec)
        except ValueError:
            f, _, m = spec.partition(':')
            value = dict(file=f, method=m or 'otsu')
        out.append((it, pose or None, value))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--clips', type=int, default=20, help='clips (seeds) per action')
    p.add_argument('--first', type=int, default=1000, help='first seed')
    p.add_argument('--frames', type=int, default=48)
    p.add_argument('--size', type=int, nargs=2, default=(480, 640), metavar=('H', 'W'))
    p.add_argument('--poses', nargs='+', default=['M_b', 'M_a'], choices=sorted(POSES))
    p.add_argument('--lights', nargs='+', default=['dark', 'lit'], choices=['lit', 'dark'])
    p.add_argument('--thresholds', nargs='*', default=[],
                   help='VALUE, FILE:METHOD, or POSE=VALUE / POSE=FILE:METHOD')
    p.add_argument('--threads', type=int, default=1)
    args = p.parse_args(argv)
    import torch
    torch.set_num_threads(args.threads)
    size = tuple(args.size)
    specs = parse_thresholds(args.thresholds)
    poses, _ = build_models(args.poses, None, args.threads)
    models = {}
    for name, _, spec in specs:
        with quiet():
            models[name] = build_models([], spec, args.threads)[1]
    print(f'# {args.clips} clips per action x {len(ACTIONS)} actions (seeds {args.first}..'
          f'{args.first + args.clips - 1}), one person, {size[1]}x{size[0]}, {args.frames} '
          f'frames, MJPG avi; poses on the rendered boxes (ONNX Runtime, flip off), the toy '
          f'ST-GCN ({ACTION[1]}) on the whole clip; filters: '
          + '; '.join(f'{n}: {m.filter_note}' for n, m in models.items())
          + f'; {args.threads} thread(s); load average {os.getloadavg()[0]:.1f}', flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_action_filter_')
    try:
        for light in args.lights:
            data = [(a, s) + clip(a, s, size, args.frames, tmp, light) for a in ACTIONS
                    for s in range(args.first, args.first + args.clips)]
            for pm in args.poses:
                windows, labels, mean_sc = [], [], []
                for a, s, imgs, boxes in data:
                    n = min(len(imgs), len(boxes))
                    preds = poses[pm](imgs[:n], [np.r_[b, 1.0][None].astype(np.float32)
                                                 for b in boxes[:n]])
                    kp = np.stack([q.keypoints[0] for q in preds])[None].astype(np.float32)
                    sc = np.stack([q.keypoint_scores[0] for q in preds])[None].astype(np.float32)
                    windows.append((kp, sc))
                    labels.append(ACTIONS.index(a))
                    mean_sc.append(float(sc.mean()))
                labels = np.array(labels)
                right = {}
                for name, pose, _ in specs:
                    if pose is not None and pose != pm:
                        continue
                    prob = models[name](windows, size)
                    right[name] = prob.argmax(1) == labels
                    line = (f'filter {pm} {light} threshold {name}: top-1 '
                            f'{right[name].mean():.3f} ({int(right[name].sum())}/{len(labels)}), '
                            f'per action ' + ', '.join(
                                f'{c} {right[name][labels == i].mean():.2f}'
                                for i, c in enumerate(ACTIONS)))
                    if name != 'none':
                        b = int((right['none'] & ~right[name]).sum())
                        c = int((~right['none'] & right[name]).sum())
                        line += (f'; against none: {b} right->wrong, {c} wrong->right, '
                                 f'McNemar exact p {mcnemar(b, c):.3g}')
                    else:
                        line += f'; mean joint score {np.mean(mean_sc):.3f}'
                    print(line, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'# load average after: {os.getloadavg()[0]:.1f}  (ROOT {ROOT})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
