"""Benchmark: the online path on the zoo's trained models, lit and dark: ours against the hand loop.

Every contender gets the same two-person toy video (640x480 by default,
OpenCV MJPG ``.avi``), the same models, the same threads, the same
detection schedule where it has one, and the same protocol: one warm-up
round, then ``--rounds`` rounds (default 5), interleaved; the figure is the
median over all rounds with its min-max.

Contenders, side by side in this process:

* ``ours-ort``: :class:`~lowlight_mm.apis.stream.ActionStream` with the
  lean path on ONNX Runtime (the defaults of ``video_actions.py``: detector
  every 5th frame, boxes following the tracks in between, flip test off),
  and the recogniser's network on ONNX Runtime too (``ActionModel(...,
  backend='onnxruntime')``, what ``ActionStream(build=dict(backend=
  'onnxruntime'))`` builds; its test pipeline is mmaction's own).
* ``ours-torch``: the same on torch (the recogniser's ``test_step``).
* ``hand-loop``: the per-frame loop an MMLab user writes by hand:
  ``mmdet.apis.inference_detector`` every 5th frame (the last boxes kept in
  between), ``mmpose.apis.inference_topdown`` on every frame (flip off, as
  ours), and mmaction2's ``inference_skeleton`` on the last 48 frames' poses
  every 8 frames.
* ``every-frame``: ours-ort detecting on every frame (``det_every=1``), the
  reference of the schedule's measures (below); timed too.

How each reads the video and is warmed. The ``ours`` contenders read it
through the stream's own source (``ActionStream(...)(path)``), which decodes
up to ``--prefetch`` frames (default 2, ActionStream's default) ahead in a
background thread (OpenCV's decoder releases the GIL) while the models run
on the current frame: the same frames and times, so the same events. Their
ONNX Runtime pools spin between a run's operators and stop when it returns
(``OnnxNet``; ``--ort-spin off``: they sleep between operators). The hand
loop reads ``cv2.VideoCapture.read`` in its loop, as a hand-written loop
does. Every contender's models are built once per row
(ours: the detector, pose and recogniser objects with their ONNX Runtime
sessions) and the warm-up round runs each contender once on them, so every
timed round runs on warmed models; building is never timed.

Models. Pose and action are the model zoo's trained checkpoints
(``checkpoints/``): M_b (day) and M_a (night, 'arid15') toy SIKR
FastPose-R18 at width 12 and 128x96, and the toy ST-GCN
(stgcn_toy5-lit-keypoint-2d), window 48, stride 8. Random weights remain
only where the zoo has no model, and each row says so: the detector
(RTMDet-tiny, mmdet's config; test input ``--det-size`` square), and
FastPose-R50 at 256x192 (``--r50``). The detector is built as the tests
build it: mmdet's ``init_weights`` (every class at its prior), then the
person logit and box biases set and the candidates are capped for every contender alike:
``score_thr`` 0.3, ``nms_pre`` 30 per level, ``max_per_img`` 20; its boxes
are then replaced by the rendered people's boxes (ours: ``boxes_hook``; the
hand loop: the same replacement), so pose and action do the work of two
people and the detector's cost stays a trained one's. No pose head is
scaled: the schedule no longer asks a detection of a weak pose, so the x3000
trick (which made an untrained head's joints confident) is left to the tests
that need confident joints on an untrained head (tests/apis/test_lean.py).

Videos: the rendered one (``lit``) and the same frames darkened
(``dark``: :func:`lowlight_mm.testing.videos.darken`, gamma 2, x0.35,
Gaussian noise of 4 levels; mean luma about 20 of 255).

Figures per row: end-to-end frames/s of each contender and ours-ort's ratio
to each peer; ours-ort's per-stage ms; and the schedule's measures
(:func:`lowlight_mm.apis.stream_eval.compare_runs`) of ours-ort against
the every-frame run and the rendered boxes: detector runs per frame, mean
IoU of the followed boxes with the rendered ones, ID switches (ours and the
every-frame run's), and the share of the every-frame run's labelled
track-frames whose action ours gives too. Usage::

    python benchmarks/bench_stream.py           # M_b and M_a, lit and dark, 5 rounds of 96 frames
    python benchmarks/bench_stream.py --quick   # M_a, lit and dark, 1 round
    python benchmarks/bench_stream.py --rows M_b:lit --rounds 3   # one row
    python benchmarks/bench_stream.py --prefetch 0 --ort-spin off   # as ours ran before
    python benchmarks/bench_stream.py --r50     # and FastPose-R50 (random) at 256x192, lit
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
import bench_detector  # noqa: E402
from bench_extract import quiet, rendered_xyxy  # noqa: E402
from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector  # noqa: E402
from lowlight_mm.apis.stream import STAGES, ActionModel, ActionStream  # noqa: E402
from lowlight_mm.apis.stream_eval import compare_runs  # noqa: E402
from lowlight_mm.testing.videos import (ToyActor, darken, render_toy_frames,  # noqa: E402
                                        write_video)

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
# (config, checkpoint): the zoo's trained models; None: random weights (no zoo model)
POSES = {
    'M_b': ('configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py',
            'checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96_'
            '20261221-f5aba87f.pth'),
    'M_a': ('configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96.py',
            'checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-128x96_'
            '20261221-03e94c42.pth'),
    'r50-256x192': ('configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py', None),
}
ACTION = ('configs/action/stgcn_toy5-lit-keypoint-2d.py',
          'checkpoints/stgcn_toy5-lit-keypoint-2d_20261223-7c719443.pth')
DET_EVERY, WINDOW, STRIDE = 5, 48, 8
CONTENDERS = ('ours-ort', 'ours-torch', 'hand-loop', 'every-frame')


def _path(rel):
    return None if rel is None else osp.join(ROOT, rel)


def det_config(size):
    """RTMDet-tiny at ``size`` with the online caps, as bench_detector.py builds it."""
    return bench_detector.det_config('rtmdet-tiny', size, bench_detector.CAPS['online caps'])


def build(det_size, pose_name):
    """(detector, pose, recogniser): a random detector, the zoo's (or a random R50) pose, zoo ST-GCN."""
    import torch
    from mmaction.apis import init_recognizer
    from mmdet.apis import init_detector
    from mmpose.apis import init_model
    torch.manual_seed(0)
    with quiet():
        det = init_detector(det_config(det_size), None, device='cpu')
        # mmdet's own initialisation first (every class at its prior, as the tests and
        # bench_detector.py build it): without it every class of every prior passes 0.3,
        # and the tie-breaking sort of ~128 000 equal scores, an artefact no trained
        # detector has, costs the detector call half its network again
        det.init_weights()
        with torch.no_grad():  # the test helper's biases: boxes with real sizes and scores
            for conv in det.bbox_head.rtm_cls:
                conv.bias[0] = 3.0
            for conv in det.bbox_head.rtm_reg:
                conv.bias.fill_(2.0)
        cfg, ckpt = POSES[pose_name]
        pose = init_model(_path(cfg), _path(ckpt), device='cpu')
        pose.test_cfg = dict(pose.test_cfg or {}, flip_test=False)  # every contender: off
        act = init_recognizer(_path(ACTION[0]), _path(ACTION[1]), device='cpu')
    return det, pose, act


def ours(backend, threads, models, det_every=DET_EVERY, prefetch=2):
    """A contender running ActionStream; its detector, pose and recogniser (and their ONNX
    Runtime sessions) are built once, here, so the warm-up round warms the sessions the
    timed rounds run, as it warms the hand loop's torch models."""
    det, pose, act = models
    parts = (PersonDetector(det, score_thr=0.3, backend=backend, threads=threads),
             BatchTopdownPose(pose, backend=backend, flip_test=False, threads=threads),
             ActionModel(act, backend='torch' if backend == 'torch' else 'onnxruntime',
                         threads=threads))

    def run(video, boxes, *_):
        rec = ActionStream(*parts, boxes_hook=lambda i, _: boxes[i],
                           schedule=dict(det_every=det_every),
                           recognition=dict(window=WINDOW, stride=STRIDE))
        t0 = time.perf_counter()
        events = list(rec(video, prefetch=prefetch))
        dt = time.perf_counter() - t0
        n = len(events)
        st = {k: rec.timing_total[k] / n for k in STAGES}
        return dt, n, st, events
    return run


def hand_loop(video, boxes, det, pose, act):
    import cv2
    from mmaction.apis import inference_skeleton
    from mmdet.apis import inference_detector
    from mmengine.registry import DefaultScope
    from mmpose.apis import inference_topdown
    cap = cv2.VideoCapture(video)
    results, i = [], 0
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
            i += 1
    cap.release()
    return time.perf_counter() - t0, i, None, None


def videos(size, frames, tmp):
    """The lit and dark videos of two people, and their rendered boxes (P, T, 4) xywh."""
    h, w = size
    truth = render_toy_frames([ToyActor('drink', (0.2, 0.45)),
                               ToyActor('jump', (0.8, 0.55), height=0.55)], frames,
                              img_shape=(h, w), seed=0)
    lit = write_video(osp.join(tmp, f'two_people_{w}x{h}_{frames}_lit.avi'), truth.frames)
    dark = write_video(osp.join(tmp, f'two_people_{w}x{h}_{frames}_dark.avi'),
                       darken(truth.frames, seed=0))
    return dict(lit=lit, dark=dark), truth.boxes


def _rng(v):
    return f'{min(v):.2f}-{max(v):.2f}'


def bench_row(args, size, pose_name, light, video, truth_boxes, models):
    h, w = size
    boxes = rendered_xyxy(truth_boxes)
    runs = dict(zip(CONTENDERS, (ours('onnxruntime', args.threads, models,
                                      prefetch=args.prefetch),
                                 ours('torch', args.threads, models, prefetch=args.prefetch),
                                 hand_loop,
                                 ours('onnxruntime', args.threads, models, det_every=1,
                                      prefetch=args.prefetch))))
    fps = {c: [] for c in CONTENDERS}
    stages, measures = [], []
    for r in range(args.rounds + 1):  # round 0 is the warm-up
        out = {}
        for c in CONTENDERS:
            dt, n, st, events = runs[c](video, boxes, *models)
            out[c] = events
            if r:
                fps[c].append(n / dt)
                if c == 'ours-ort':
                    stages.append(st)
        if r:
            measures.append(compare_runs(out['ours-ort'], out['every-frame'], truth_boxes))
    weights = 'zoo' if POSES[pose_name][1] else 'random weights (no zoo model)'
    tag = (f'{w}x{h} {light} rtmdet-tiny@{args.det_size} (random weights, rendered boxes) + '
           f'{pose_name} ({weights}) + stgcn-toy (zoo)')
    med = {c: float(np.median(fps[c])) for c in CONTENDERS}
    for peer in CONTENDERS[1:]:
        print(f'stream {tag}: ours-ort {med["ours-ort"]:.2f} FPS, {peer} {med[peer]:.2f} FPS, '
              f'ratio {med["ours-ort"] / med[peer]:.2f} (ours-ort {_rng(fps["ours-ort"])}, '
              f'{peer} {_rng(fps[peer])})', flush=True)
    ms = ', '.join(f'{k} {np.median([s[k] for s in stages]):.1f}' for k in STAGES)
    print(f'stream stages {tag} ours-ort (median of mean ms/frame; '
          f'{1e3 / med["ours-ort"]:.1f} ms/frame in all): {ms}', flush=True)
    m = measures[-1]  # the schedule is deterministic: every round gives these
    same = all(x == m or (x['box_iou'] == m['box_iou'] and x['det_runs'] == m['det_runs'])
               for x in measures)
    print(f'stream schedule {tag}: {m["det_runs"]:.3f} detector runs a frame, box IoU '
          f'{m["box_iou"]:.3f} over {m["followed"]} followed track-frames, ID switches '
          f'{m["id_switches"]} (every-frame run {m["ref_id_switches"]}), action agreement '
          f'{m["action_agreement"]:.3f} of {m["labelled"]} labelled track-frames'
          + ('' if same else ' (rounds differ: last round shown)'), flush=True)
    return med, m


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--frames', type=int, default=96)
    p.add_argument('--rounds', type=int, default=5,
                   help='timed rounds after the warm-up (5: the run-to-run spread of 2 '
                   'rounds moved the ratio by up to 0.65x on a shared host)')
    p.add_argument('--rows', nargs='+', metavar='POSE:LIGHT',
                   help='only these rows, e.g. M_b:lit M_a:dark (default: every pose, lit '
                   'and dark)')
    p.add_argument('--prefetch', type=int, default=2,
                   help="frames the stream's video source decodes ahead in a background "
                   'thread (ActionStream\'s default 2; 0: in the loop, as the hand loop '
                   'reads)')
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--det-size', type=int, default=320, help='detector test input (square)')
    p.add_argument('--size', type=int, nargs=2, default=(480, 640), metavar=('H', 'W'))
    p.add_argument('--poses', nargs='+', default=['M_b', 'M_a'], choices=sorted(POSES))
    p.add_argument('--r50', action='store_true', help='add FastPose-R50 (random) at 256x192, lit')
    p.add_argument('--quick', action='store_true', help='M_a only, 1 round')
    p.add_argument('--ort-spin', choices=('on', 'off'), default='on',
                   help="ONNX Runtime pools spinning between a run's operators (on: OnnxNet's "
                   'default; off: sleeping between them, as before 75ae1c6); they stop when a '
                   'run returns either way')
    args = p.parse_args(argv)
    from lowlight_mm.apis import backends
    backends.DEFAULT_SPIN = args.ort_spin == 'on'
    import onnxruntime
    import torch
    torch.set_num_threads(args.threads)
    size = tuple(args.size)
    rows = [(pose, light) for pose in args.poses for light in ('lit', 'dark')]
    if args.r50:
        rows.append(('r50-256x192', 'lit'))
    if args.quick:
        rows, args.rounds = [('M_a', 'lit'), ('M_a', 'dark')], 1
    if args.rows:
        want = [tuple(r.split(':', 1)) for r in args.rows]
        bad = [r for r, w in zip(args.rows, want)
               if len(w) != 2 or w[0] not in POSES or w[1] not in ('lit', 'dark')]
        if bad:
            p.error(f'--rows {bad}: give POSE:LIGHT, POSE one of {sorted(POSES)}, LIGHT '
                    'lit or dark')
        rows = want
    print(f'# threads {args.threads} (torch {torch.get_num_threads()}, onnxruntime '
          f'{onnxruntime.__version__} intra-op {args.threads}), os.cpu_count {os.cpu_count()}, '
          f'det_every {DET_EVERY}, flip test off, window {WINDOW}, stride {STRIDE}, detector '
          f'input {args.det_size}x{args.det_size}, {size[1]}x{size[0]}, {args.frames} frames, '
          f'1 warm-up + {args.rounds} rounds, dark = gamma 2, x0.35, noise 4; ours: video '
          f'decoded {args.prefetch} frame(s) ahead in a background thread'
          f'{" (none: in the loop)" if not args.prefetch else ""}, ONNX Runtime pools '
          f'{"spinning" if args.ort_spin == "on" else "sleeping"} between a run\'s operators '
          f'and stopped when it returns, models built once per row '
          f'and warmed by the warm-up round; hand loop: cv2 read in the loop, models '
          f'warmed by the warm-up round; load average {os.getloadavg()[0]:.1f}', flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_stream_video_')
    try:
        vids, truth = videos(size, args.frames, tmp)
        built = {}
        for pose_name, light in rows:
            if pose_name not in built:
                built = {pose_name: build(args.det_size, pose_name)}
            bench_row(args, size, pose_name, light, vids[light], truth, built[pose_name])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'# load average after: {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
