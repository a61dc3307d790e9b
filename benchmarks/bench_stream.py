"""Benchmark: online recognition FPS, ours (ActionStream) against mmaction2's demo_skeleton flow.

One 320x240 toy video with two people (OpenCV-written MJPG ``.avi``), the same
models on both sides, side by side in this process:

* ours: :class:`lowlight_mm.apis.stream.ActionStream`, frame by frame: decode,
  detect, pose (both people in one forward pass), track, and the ST-GCN on
  each track's 48-frame window every 8 frames.
* peer: mmaction2 1.2.0's ``demo/demo_skeleton.py`` flow with its functions:
  ``mmaction.utils.frame_extract`` (every frame to a JPEG), then
  ``detection_inference``, ``pose_inference`` and ``inference_skeleton`` once
  on the whole video. It is offline: its first (and only) label comes after
  the last frame.

Detector: mmdet's RTMDet-tiny architecture at random weights, with its
``test_cfg.score_thr`` at 0.3 and its test input at 320x320 (the frame's own
scale; a robot would not upsample 320x240 to 640) on both sides. It runs on
every frame, then its boxes are replaced by the rendered people's boxes, so the
pose and action stages do the work of two people. Pose models: the demo's toy
SIKR FastPose-R18 at 128x96, and SIKR FastPose-R50 at 256x192; action model:
the toy ST-GCN (configs/action/stgcn_toy5-keypoint-2d.py). All at random weights.

Figures: end-to-end frames/s (median over ``--rounds`` after a warm-up, with
min-max), our mean per-stage milliseconds, and the latency from the first
frame to the first action label (ours: wall time until the first event that
carries one; peer: until inference_skeleton returns).

Usage::

    python benchmarks/bench_stream.py            # 48 frames (R50: 24), 2 rounds
    python benchmarks/bench_stream.py --quick    # 24 frames, 1 round, no R50
"""
import argparse
import os
import os.path as osp
import shutil
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

import lowlight_mm  # noqa: E402,F401
from bench_extract import POSE_CONFIGS, RTMDET, quiet, rendered_xyxy  # noqa: E402
from lowlight_mm.apis.inference import (BatchTopdownPose, PersonDetector,  # noqa: E402
                                        resolve_config)
from lowlight_mm.apis.stream import STAGES, ActionModel, ActionStream  # noqa: E402
from lowlight_mm.testing.videos import ToyActor, write_toy_video  # noqa: E402

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
ACTION_CONFIG = osp.join(ROOT, 'configs/action/stgcn_toy5-keypoint-2d.py')


def build(pose_name):
    import torch
    from mmaction.apis import init_recognizer
    from mmdet.apis import init_detector
    from mmengine.config import Config
    from mmpose.apis import init_model
    torch.manual_seed(0)
    cfg = Config.fromfile(resolve_config(RTMDET))
    cfg.model.backbone.init_cfg = None
    cfg.model.test_cfg.score_thr = 0.3  # see bench_extract.build_models
    for t in cfg.test_dataloader.dataset.pipeline:
        if t['type'] == 'Resize':
            t['scale'] = (320, 320)
        if t['type'] == 'Pad':
            t['size'] = (320, 320)
    with quiet():
        det = init_detector(cfg, None, device='cpu')
        pose = init_model(POSE_CONFIGS[pose_name], None, device='cpu')
        act = init_recognizer(ACTION_CONFIG, None, device='cpu')
    return det, pose, act


def ours(video, boxes, det_model, pose_model, act_model, window, stride):
    rec = ActionStream(PersonDetector(det_model), BatchTopdownPose(pose_model),
                       ActionModel(act_model), boxes_hook=lambda i, _: boxes[i],
                       window=window, stride=stride)
    t0 = time.perf_counter()
    first, n = None, 0
    for ev in rec(video):
        n += 1
        if first is None and any(t['action'] for t in ev['tracks']):
            first = time.perf_counter() - t0
    dt = time.perf_counter() - t0
    return dt, n, first, {k: rec.timing_total[k] / n for k in STAGES}


def peer(video, boxes, det_model, pose_model, act_model):
    from mmaction.apis import detection_inference, inference_skeleton, pose_inference
    from mmaction.utils import frame_extract
    from mmengine.registry import DefaultScope
    tmp = tempfile.mkdtemp(prefix='bench_stream_')
    try:
        t0 = time.perf_counter()
        with quiet():
            paths, frames = frame_extract(video, None, tmp)
            with DefaultScope.overwrite_default_scope('mmdet'):
                detection_inference(det_model, None, paths, 0.3, 0, 'cpu')
            results, _ = pose_inference(pose_model, None, paths,
                                        [b[:, :4] for b in boxes[:len(paths)]], 'cpu')
            h, w = frames[0].shape[:2]
            inference_skeleton(act_model, results, (h, w))
        dt = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dt, len(paths), dt


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--frames', type=int, default=48)
    p.add_argument('--r50-frames', type=int, default=24)
    p.add_argument('--rounds', type=int, default=2)
    p.add_argument('--window', type=int, default=48)
    p.add_argument('--stride', type=int, default=8)
    p.add_argument('--no-r50', action='store_true')
    p.add_argument('--threads', type=int,
                   help='torch threads (default: torch\'s own); 1 avoids thread thrashing '
                        'on a machine loaded by other jobs')
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    if args.quick:
        args.frames, args.rounds, args.no_r50 = 24, 1, True
    import torch
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f'# torch threads {torch.get_num_threads()}, os.cpu_count {os.cpu_count()}, '
          f'load average {os.getloadavg()[0]:.1f} (the machine is shared with other jobs)',
          flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_stream_video_')
    try:
        plan = [('toy-r18-128x96', args.frames)]
        if not args.no_r50:
            plan.append(('r50-256x192', args.r50_frames))
        for pose_name, frames in plan:
            video = osp.join(tmp, f'two_people_{frames}.avi')
            truth = write_toy_video(video, [ToyActor('drink', (0.2, 0.45)),
                                            ToyActor('jump', (0.8, 0.55), height=0.55)],
                                    frames, seed=0)
            boxes = rendered_xyxy(truth.boxes)
            det, pose, act = build(pose_name)
            ours(video, boxes, det, pose, act, args.window, args.stride)   # warm-up
            peer(video, boxes, det, pose, act)
            fo, fp, lo, lp, stages = [], [], [], [], []
            for _ in range(args.rounds):
                dt, n, first, st = ours(video, boxes, det, pose, act, args.window, args.stride)
                fo.append(n / dt)
                lo.append(first if first is not None else float('nan'))
                stages.append(st)
                dt, n, first = peer(video, boxes, det, pose, act)
                fp.append(n / dt)
                lp.append(first)
            mo, mp = float(np.median(fo)), float(np.median(fp))
            ms = ', '.join(f'{k} {np.median([s[k] for s in stages]):.1f}' for k in STAGES)
            print(f'stream rtmdet-tiny+{pose_name}+stgcn-toy: ours {mo:.2f} FPS, peer {mp:.2f} '
                  f'FPS, ratio {mo / mp:.2f} (ours {min(fo):.2f}-{max(fo):.2f}, peer '
                  f'{min(fp):.2f}-{max(fp):.2f}; {args.rounds} rounds of {frames} frames, '
                  f'2 people)', flush=True)
            print(f'stream stages {pose_name} (ours, median of mean ms/frame): {ms}', flush=True)
            print(f'stream first-label latency {pose_name}: ours {np.median(lo):.2f} s, peer '
                  f'{np.median(lp):.2f} s, ratio {np.median(lo) / np.median(lp):.2f} (ours: '
                  f'window {args.window}, stride {args.stride}: first label at frame '
                  f'{max(args.window // 2, args.stride) - 1} or so)', flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'# load average after: {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
