"""Benchmark: the online path, ours (ActionStream, ONNX Runtime and torch) against two MMLab flows.

Every contender gets the same two-person toy video (OpenCV MJPG ``.avi``),
the same models (random weights, seeded), the same threads, the same
detection schedule where it has one, and the same protocol: one warm-up
round, then ``--rounds`` rounds, interleaved; the figure is the median over
all rounds with its min-max.

Contenders, side by side in this process:

* ``ours-ort``: :class:`~lowlight_mm.apis.stream.ActionStream` with the
  lean path on ONNX Runtime (the defaults of ``video_actions.py``: detector
  every 5th frame, boxes following the poses in between, flip test off).
* ``ours-torch``: the same on torch.
* ``hand-loop``: the per-frame loop an MMLab user writes by hand:
  ``mmdet.apis.inference_detector`` every 5th frame (the last boxes kept in
  between), ``mmpose.apis.inference_topdown`` on every frame (flip off, as
  ours), and mmaction2's ``inference_skeleton`` on the last 48 frames' poses
  every 8 frames.
* ``demo-skeleton``: mmaction2 1.2.0's ``demo/demo_skeleton.py`` flow,
  offline: ``frame_extract`` (every frame to a JPEG), ``detection_inference``
  and ``pose_inference`` on every frame, ``inference_skeleton`` once.

Detectors: RTMDet-tiny (mmdet's config) and RTMDet-nano (mmpose's
``demo/mmdetection_cfg/rtmdet_nano_320-8xb32_coco-person.py``), test input
``--det-size`` square. At random weights every prior scores the same, so
the person logit and box biases are set (as in the tests) and the candidates
are capped for every contender alike: ``score_thr`` 0.3, ``nms_pre`` 30 per
level (at most 90 boxes reach NMS, the order of what a trained detector
sends), ``max_per_img`` 20. The detector's boxes are then replaced by the
rendered people's boxes (ours: ``boxes_hook``; the two flows: the same
replacement), so pose and action do the work of two people. The pose head's
random weights are scaled up (x3000, as in tests/apis/test_lean.py): at
mmpose's init no joint is confident, no box could follow a pose, and ours
would detect on every frame. Random poses do not follow their person, so
boxes that follow them would pile up beside the detections: ours keeps the
two best (``max_persons=2``), the two people every contender poses. Pose: the toy
SIKR FastPose-R18 at width 12 and 128x96 (the demo's,
configs/pose/sikr_fastpose-r18w12_toy-online-128x96.py) and FastPose-R50 at
256x192; action: the demo's toy ST-GCN (configs/action/stgcn_toy5-lit-keypoint-2d.py),
window 48, stride 8. Ours also reports its detector runs per frame: the
schedule's 1 in 5, plus the re-detections it asks for when a track is lost.

Figures: end-to-end frames/s, per-stage ms of ours, and the latency from the
first frame to the first action label. Usage::

    python benchmarks/bench_stream.py               # every row, 3 rounds of 48 frames
    python benchmarks/bench_stream.py --quick       # 640x480, tiny, toy models, 1 round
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
from bench_extract import quiet, rendered_xyxy  # noqa: E402
from lowlight_mm.apis.inference import (BatchTopdownPose, PersonDetector,  # noqa: E402
                                        resolve_config)
from lowlight_mm.apis.stream import STAGES, ActionModel, ActionStream  # noqa: E402
from lowlight_mm.testing.videos import ToyActor, write_toy_video  # noqa: E402

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
# The demo's models (make demo trains them): the toy SIKR FastPose-R18 at width 12
# and the toy ST-GCN; and FastPose-R50 at 256x192, the paper's pose model.
POSE_CONFIGS = {
    'toy-r18w12-128x96': osp.join(ROOT, 'configs/pose/sikr_fastpose-r18w12_toy-online-128x96.py'),
    'r50-256x192': osp.join(ROOT, 'configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py'),
}
ACTION_CONFIG = osp.join(ROOT, 'configs/action/stgcn_toy5-lit-keypoint-2d.py')
DETECTORS = {
    'rtmdet-tiny': 'mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py',
    'rtmdet-nano': 'mmpose::../demo/mmdetection_cfg/rtmdet_nano_320-8xb32_coco-person.py',
}
DET_EVERY, WINDOW, STRIDE = 5, 48, 8
CONTENDERS = ('ours-ort', 'ours-torch', 'hand-loop', 'demo-skeleton')


def det_config(name, size):
    from mmengine.config import Config
    spec = DETECTORS[name]
    if spec.startswith('mmpose::'):
        import mmpose
        path = osp.normpath(osp.join(osp.dirname(mmpose.__file__), '.mim', 'configs',
                                     spec.split('::', 1)[1]))
    else:
        path = resolve_config(spec)
    cfg = Config.fromfile(path)
    cfg.model.backbone.init_cfg = None
    cfg.model.test_cfg.update(score_thr=0.3, nms_pre=30, max_per_img=20)
    for t in cfg.test_dataloader.dataset.pipeline:
        if t['type'] == 'Resize':
            t['scale'] = (size, size)
        if t['type'] == 'Pad':
            t['size'] = (size, size)
    return cfg


def build(det_name, det_size, pose_name):
    import torch
    from mmaction.apis import init_recognizer
    from mmdet.apis import init_detector
    from mmpose.apis import init_model
    torch.manual_seed(0)
    with quiet():
        det = init_detector(det_config(det_name, det_size), None, device='cpu')
        with torch.no_grad():  # the test helper's biases: boxes with real sizes and scores
            for conv in det.bbox_head.rtm_cls:
                conv.bias[0] = 3.0
            for conv in det.bbox_head.rtm_reg:
                conv.bias.fill_(2.0)
        pose = init_model(POSE_CONFIGS[pose_name], None, device='cpu')
        pose.test_cfg = dict(pose.test_cfg or {}, flip_test=False)  # every contender: off
        with torch.no_grad():  # peaked heatmaps: confident joints spread over the crop,
            pose.head.final_layer.weight.mul_(3000)  # so boxes can follow poses (tests too)
        act = init_recognizer(ACTION_CONFIG, None, device='cpu')
    return det, pose, act


def ours(backend, threads):
    def run(video, boxes, det, pose, act):
        rec = ActionStream(PersonDetector(det, score_thr=0.3, backend=backend, threads=threads),
                           BatchTopdownPose(pose, backend=backend, flip_test=False,
                                            threads=threads),
                           ActionModel(act), boxes_hook=lambda i, _: boxes[i],
                           det_every=DET_EVERY, window=WINDOW, stride=STRIDE, max_persons=2)
        t0 = time.perf_counter()
        first, n = None, 0
        for ev in rec(video):
            n += 1
            if first is None and any(t['action'] for t in ev['tracks']):
                first = time.perf_counter() - t0
        st = {k: rec.timing_total[k] / n for k in STAGES}
        st['det_runs'] = rec.stats['detections'] / n
        return time.perf_counter() - t0, n, first, st
    return run


def hand_loop(video, boxes, det, pose, act):
    import cv2
    from mmaction.apis import inference_skeleton
    from mmdet.apis import inference_detector
    from mmengine.registry import DefaultScope
    from mmpose.apis import inference_topdown
    cap = cv2.VideoCapture(video)
    results, first, i = [], None, 0
    t0 = time.perf_counter()
    with quiet():
        while True:
            ok, img = cap.read()
            if not ok:
                break
            if i % DET_EVERY == 0:
                with DefaultScope.overwrite_default_scope('mmdet'):
                    inference_detector(det, img)
                last = boxes[i]  # the rendered people's boxes, as ours gets them
            samples = inference_topdown(pose, img, last[:, :4], bbox_format='xyxy')
            inst = [s.pred_instances for s in samples]
            results.append(dict(keypoints=np.concatenate([p.keypoints for p in inst]),
                                keypoint_scores=np.concatenate([p.keypoint_scores
                                                                for p in inst])))
            results = results[-WINDOW:]
            if i % STRIDE == STRIDE - 1 and len(results) >= WINDOW // 2:
                inference_skeleton(act, results, img.shape[:2])
                if first is None:
                    first = time.perf_counter() - t0
            i += 1
    cap.release()
    return time.perf_counter() - t0, i, first, None


def demo_skeleton(video, boxes, det, pose, act):
    from mmaction.apis import detection_inference, inference_skeleton, pose_inference
    from mmaction.utils import frame_extract
    from mmengine.registry import DefaultScope
    import copy
    # mmdet's inference_detector on an array rewrites model.cfg's loader in place (a
    # shallow Config.copy), which breaks its later calls on file paths: a fresh copy.
    det = copy.deepcopy(det)
    det.cfg.test_dataloader.dataset.pipeline[0].type = 'LoadImageFromFile'
    tmp = tempfile.mkdtemp(prefix='bench_stream_')
    try:
        t0 = time.perf_counter()
        with quiet():
            paths, frames = frame_extract(video, None, tmp)
            with DefaultScope.overwrite_default_scope('mmdet'):
                detection_inference(det, None, paths, 0.3, 0, 'cpu')
            results, _ = pose_inference(pose, None, paths,
                                        [b[:, :4] for b in boxes[:len(paths)]], 'cpu')
            inference_skeleton(act, results, frames[0].shape[:2])
        dt = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dt, len(paths), dt, None


def bench_row(args, det_name, size, pose_name, frames, tmp):
    h, w = size
    video = osp.join(tmp, f'two_people_{w}x{h}_{frames}.avi')
    truth = write_toy_video(video, [ToyActor('drink', (0.2, 0.45)),
                                    ToyActor('jump', (0.8, 0.55), height=0.55)], frames,
                            img_shape=(h, w), seed=0)
    boxes = rendered_xyxy(truth.boxes)
    models = build(det_name, args.det_size, pose_name)
    runs = dict(zip(CONTENDERS, (ours('onnxruntime', args.threads), ours('torch', args.threads),
                                 hand_loop, demo_skeleton)))
    fps = {c: [] for c in CONTENDERS}
    lat = {c: [] for c in CONTENDERS}
    stages = {c: [] for c in CONTENDERS[:2]}
    for r in range(args.rounds + 1):  # round 0 is the warm-up
        for c in CONTENDERS:
            dt, n, first, st = runs[c](video, boxes, *models)
            if r:
                fps[c].append(n / dt)
                lat[c].append(first if first is not None else float('nan'))
                if st:
                    stages[c].append(st)
    tag = f'{w}x{h} {det_name}@{args.det_size} + {pose_name} + stgcn-toy'
    med = {c: float(np.median(fps[c])) for c in CONTENDERS}
    for peer in CONTENDERS[1:]:
        print(f'stream {tag}: ours-ort {med["ours-ort"]:.2f} FPS, {peer} {med[peer]:.2f} FPS, '
              f'ratio {med["ours-ort"] / med[peer]:.2f} (ours-ort {min(fps["ours-ort"]):.2f}-'
              f'{max(fps["ours-ort"]):.2f}, {peer} {min(fps[peer]):.2f}-{max(fps[peer]):.2f})',
              flush=True)
    for c in CONTENDERS[:2]:
        ms = ', '.join(f'{k} {np.median([s[k] for s in stages[c]]):.1f}' for k in STAGES)
        tot = 1e3 / med[c]
        runs = np.median([s['det_runs'] for s in stages[c]])
        print(f'stream stages {tag} {c} (median of mean ms/frame; {tot:.1f} ms/frame in all; '
              f'{runs:.2f} detector runs a frame): {ms}', flush=True)
    print(f'stream first-label latency {tag}: ' + ', '.join(
        f'{c} {np.median(lat[c]):.2f} s' for c in CONTENDERS), flush=True)
    return med


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--frames', type=int, default=48)
    p.add_argument('--rounds', type=int, default=3)
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--det-size', type=int, default=320, help='detector test input (square)')
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    import onnxruntime
    import torch
    torch.set_num_threads(args.threads)
    rows = [((480, 640), 'rtmdet-tiny', 'toy-r18w12-128x96'),
            ((480, 640), 'rtmdet-nano', 'toy-r18w12-128x96'),
            ((720, 1280), 'rtmdet-tiny', 'toy-r18w12-128x96'),
            ((720, 1280), 'rtmdet-nano', 'toy-r18w12-128x96'),
            ((480, 640), 'rtmdet-tiny', 'r50-256x192')]
    if args.quick:
        rows, args.rounds = rows[:1], 1
    print(f'# threads {args.threads} (torch {torch.get_num_threads()}, onnxruntime '
          f'{onnxruntime.__version__} intra-op {args.threads}), os.cpu_count {os.cpu_count()}, '
          f'det_every {DET_EVERY}, flip test off, window {WINDOW}, stride {STRIDE}, detector '
          f'input {args.det_size}x{args.det_size}, {args.frames} frames, 1 warm-up + '
          f'{args.rounds} rounds, load average {os.getloadavg()[0]:.1f}', flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_stream_video_')
    try:
        for size, det_name, pose_name in rows:
            bench_row(args, det_name, size, pose_name, args.frames, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'# load average after: {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
