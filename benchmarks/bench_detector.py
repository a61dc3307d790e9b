"""Benchmark: one detector call (PersonDetector, lean path, ONNX Runtime) against its raw network.

The goal: the call, pre-processing + network + decoding + NMS,
at most 1.15x the network alone. Contenders, side by side in this process,
on the same 640x480 toy frame (two people), the same threads, one protocol
(``benchmarks/protocol.py``: warm-up, then interleaved rounds, median with
min-max):

* ``network``: the exported graph alone, in ONNX Runtime, on the frame's
  prepared input (resized, padded, normalised once, outside the timing);
* ``call``: ``PersonDetector.__call__`` on the frame, the lean path with the
  numpy box decoding and NMS (``lean.PointBoxDecoder``);
* ``call-torch-decoding``: the same graph, the head's own ``predict_by_feat``
  (torch) for decoding and NMS, what the lean path did before;
* ``inference_detector``: mmdet's own call (pipeline and torch network), as
  a reference.

All four get the same boxes: ``call``'s are compared with
``inference_detector``'s (max difference printed). Detectors: RTMDet-tiny
(mmdet's config) and RTMDet-nano (mmpose's person config) at random weights,
mmdet's initialisation (``init_weights``: every other class at its prior
score 0.01) and the person logit and box biases set as in the tests (boxes
of real sizes, scores spread by the random convolutions); test input
``--det-size`` square. Two test_cfg rows: the online caps
of bench_stream.py (``score_thr`` 0.3, ``nms_pre`` 30 per level,
``max_per_img`` 20: the order of candidates a trained detector sends) and
mmdet's own test_cfg with only ``score_thr`` raised to 0.3 (at random
weights every prior of the person class passes: the worst case, 2100 boxes
into NMS at 320). Two more rows build RTMDet-tiny as bench_stream.py does,
without mmdet's ``init_weights`` (torch's default init): there every class of
every prior passes 0.3, 128000 candidates per image, most of them tied at a
saturated score, the case where the decoding cost most. Usage::

    python benchmarks/bench_detector.py               # 30 rounds per row
    python benchmarks/bench_detector.py --quick       # tiny, caps, 5 rounds
"""
import argparse
import os
import os.path as osp
import sys
import tempfile

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

import lowlight_mm  # noqa: E402,F401
from bench_extract import quiet  # noqa: E402
from protocol import interleaved, load_average  # noqa: E402

DETECTORS = {
    'rtmdet-tiny': 'mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py',
    'rtmdet-nano': 'mmpose::demo/mmdetection_cfg/rtmdet_nano_320-8xb32_coco-person.py',
}
CAPS = {'online caps': dict(score_thr=0.3, nms_pre=30, max_per_img=20),
        "mmdet's test_cfg, score_thr 0.3": dict(score_thr=0.3)}


def det_config(name, size, test_cfg):
    from mmengine.config import Config
    from lowlight_mm.apis.inference import resolve_config
    from lowlight_mm.utils.pipelines import find_transform, model_test_pipeline
    spec = DETECTORS[name]
    if spec.startswith('mmpose::'):
        import mmpose
        path = osp.join(osp.dirname(mmpose.__file__), '.mim', spec.split('::', 1)[1])
    else:
        path = resolve_config(spec)
    cfg = Config.fromfile(path)
    cfg.model.backbone.init_cfg = None
    cfg.model.test_cfg.update(test_cfg)
    pipeline = model_test_pipeline(cfg)
    for step, key in (('Resize', 'scale'), ('Pad', 'size')):
        i = find_transform(pipeline, step)
        if i is None:
            raise SystemExit(f'{path}: no {step} in the test pipeline to set the size in')
        pipeline[i][key] = (size, size)
    return cfg


def build_detector(name, size, test_cfg, init=True):
    import torch
    from mmdet.apis import init_detector
    torch.manual_seed(0)
    with quiet():
        det = init_detector(det_config(name, size, test_cfg), None, device='cpu')
    # mmdet's own initialisation (init_detector without weights skips it): class
    # logits start at the focal-loss prior (score 0.01), so only the person class,
    # biased below, sends candidates, as a trained person detector does
    if init:
        det.init_weights()
    with torch.no_grad():  # the tests' biases: boxes with real sizes and scores
        for conv in det.bbox_head.rtm_cls:
            conv.bias[0] = 3.0
        for conv in det.bbox_head.rtm_reg:
            conv.bias.fill_(2.0)
    return det.eval()


def toy_frame(shape=(480, 640)):
    from lowlight_mm.testing.videos import ToyActor, render_toy_frames
    toy = render_toy_frames([ToyActor('drink', (0.3, 0.35)), ToyActor('jump', (0.7, 0.65))],
                            num_frames=1, img_shape=shape, seed=0)
    return toy.frames[0]


def bench_row(args, name, cap, init, frame, tmp):
    from mmdet.apis import inference_detector
    from lowlight_mm.apis.backends import export_onnx
    from lowlight_mm.apis.inference import PersonDetector
    from lowlight_mm.apis.lean import DetectorNetwork
    model = build_detector(name, args.det_size, CAPS[cap], init)
    det = PersonDetector(model, score_thr=0.3, backend='onnxruntime', threads=args.threads)
    lean = det._lean
    assert lean.decoding == 'numpy', det.path
    batch, _ = lean.prepare([frame])
    onnx = osp.join(tmp, f'{name}.onnx')
    export_onnx(DetectorNetwork(model), batch, onnx, [f'out{i}' for i in range(sum(lean.groups))],
                dynamic_hw=True)
    torch_dec = PersonDetector(model, score_thr=0.3, backend='onnxruntime', threads=args.threads,
                               onnx_file=onnx)
    torch_dec._lean.decoder = None
    net = lean.net
    runs = {'network': lambda: net(batch),
            'call': lambda: det([frame]),
            'call-torch-decoding': lambda: torch_dec([frame]),
            'inference_detector': lambda: inference_detector(model, frame)}
    t = interleaved(runs, args.rounds, warmup=2)
    got = t['call'].result[0]
    inst = t['inference_detector'].result.pred_instances.cpu().numpy()
    keep = (inst.labels == 0) & (inst.scores >= 0.3)
    ref = np.concatenate([inst.bboxes[keep], inst.scores[keep, None]], 1)
    same = got.shape == ref.shape
    # as sets: boxes of exactly equal score may come in another order (saturated
    # scores at torch's default init), so both are ordered by score, then coordinates
    def rows(x):
        return x[np.lexsort((x[:, 3], x[:, 2], x[:, 1], x[:, 0], -x[:, 4]))]
    diff = float(np.abs(rows(got) - rows(ref)).max()) if same and len(ref) else float('nan')
    ratios = np.array(t['call'].times) / np.array(t['network'].times)
    print(f'| {name} | {"mmdet" if init else "torch default (as bench_stream.py)"} | {cap} | {t["network"].fmt(1e3, "ms", ".3g")} | '
          f'{t["call"].fmt(1e3, "ms", ".3g")} | {t["call-torch-decoding"].fmt(1e3, "ms", ".3g")} | '
          f'{t["inference_detector"].fmt(1e3, "ms", ".3g")} | '
          f'**{t["call"].median / t["network"].median:.3f}x** (rounds {np.median(ratios):.3f}, '
          f'{ratios.min():.3f}-{ratios.max():.3f}) | '
          f'{t["call-torch-decoding"].median / t["network"].median:.3f}x | '
          f'{len(got)} boxes, {"equal shapes" if same else "SHAPES DIFFER"}, max diff {diff:.2g} |',
          flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--rounds', type=int, default=30)
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--det-size', type=int, default=320, help='detector test input (square)')
    p.add_argument('--rows', type=int, nargs='+', help='run only these rows (0-based)')
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    import onnxruntime
    import torch
    torch.set_num_threads(args.threads)
    rows = [(n, c, True) for n in DETECTORS for c in CAPS] + \
        [('rtmdet-tiny', c, False) for c in CAPS]
    if args.rows:
        rows = [rows[i] for i in args.rows]
    if args.quick:
        rows, args.rounds = rows[:1], 5
    frame = toy_frame()
    print(f'# threads {args.threads} (torch {torch.get_num_threads()}, onnxruntime '
          f'{onnxruntime.__version__} intra-op {args.threads}, pools spinning within a run only), '
          f'frame {frame.shape[1]}x{frame.shape[0]}, detector input '
          f'{args.det_size}x{args.det_size}, random weights (biased), 2 warm-up + '
          f'{args.rounds} interleaved rounds, {load_average()}', flush=True)
    print('| detector | init | test_cfg | network | call (numpy decoding) | call, torch decoding | '
          'inference_detector | call / network | torch decoding / network | boxes vs '
          'inference_detector |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    with tempfile.TemporaryDirectory(prefix='bench_detector_') as tmp:
        for name, cap, init in rows:
            bench_row(args, name, cap, init, frame, tmp)
    print(f'# after: {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
