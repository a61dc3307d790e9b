"""Benchmark: INT8 (ONNX Runtime static QDQ) against float32 ONNX Runtime: speed and the zoo's AP.

Three parts, each pairing its contenders in one process:

* ``speed``: each network alone, fp32 and INT8 graphs side by side
  (``benchmarks/protocol.py``: warm-up, interleaved rounds, median with
  min-max): the zoo's two pose models (FastPose-R18 width 12, 128x96) and
  FastPose-R50 at 256x192 (random weights: no trained R50 exists here) on a
  batch of two person crops, RTMDet-tiny at 320 (random weights, mmdet's
  init) on one frame. The INT8 graphs are calibrated on toy-world images
  (``lowlight_mm.apis.calibration``, world seed 1, half of them dark); a
  pose network's is quantised from its graph rewritten for ONNX Runtime's
  INT8 convolution kernel (``lowlight_mm.apis.int8_graph``), and that
  rewritten graph also runs in float beside the exported one, so the float
  peer is the faster of the two.
* ``ap``: the zoo's pose models on the toy val split (``make_toy_coco.py
  --num-val 200 --seed 0``) and its night twin (``coco_to_night.py --seed
  0``), scored as ``tools/test.py`` scores them: the day/night test config
  (``configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py``),
  its dataset, mmpose's pipeline with the flip test, the detected boxes of
  ``toy_val_dets.json`` and ``DomainCocoMetric``, in mmengine's test loop.
  Only the network is swapped: torch (which is ``tools/test.py`` itself,
  and must give the metafile's AP), the fp32 ONNX graph, the INT8 one.
* ``r50``: the online loop with FastPose-R50 at 256x192 and two people at
  640x480 (RTMDet-tiny every 5th frame, the pose network on every frame,
  flip off; the action model is not in it), torch against fp32 and INT8
  ONNX Runtime; frames/s of the loop and of the pose stage alone.

Usage::

    python benchmarks/bench_int8.py --data /tmp/toy_coco   # all parts; makes the data if absent
    python benchmarks/bench_int8.py --parts speed r50
"""
import argparse
import os
import os.path as osp
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

import lowlight_mm  # noqa: E402,F401
from bench_extract import quiet  # noqa: E402
from protocol import interleaved, load_average  # noqa: E402

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
ZOO = {
    'M_b (day)': ('configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py',
                  'checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96'
                  '_20261221-f5aba87f.pth'),
    'M_a (night)': ('configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15'
                    '-128x96.py',
                    'checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-night-arid15-'
                    '128x96_20261221-03e94c42.pth'),
}
R50 = 'configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py'
TEST_CONFIG = 'configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py'
DET = 'mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py'


def _p(rel):
    return osp.join(ROOT, rel)


def random_checkpoint(config, path, seed=0):
    import torch
    from mmpose.apis import init_model
    torch.manual_seed(seed)
    with quiet():
        model = init_model(_p(config), None, device='cpu')
    torch.save({'state_dict': model.state_dict(), 'meta': {'dataset_meta': model.dataset_meta}},
               path)
    return path


def detector(size=320):
    import torch
    from bench_detector import build_detector
    torch.manual_seed(0)
    return build_detector('rtmdet-tiny', size, dict(score_thr=0.3, nms_pre=30, max_per_img=20))


def graphs(kind, config, ckpt, tmp, tag, calib):
    """fp32 and INT8 graphs of a model, by the export tool's own function."""
    from lowlight_mm.apis.export import export_network
    fp32, int8 = osp.join(tmp, f'{tag}.onnx'), osp.join(tmp, f'{tag}_int8.onnx')
    with quiet():
        export_network(kind, config, ckpt, fp32, check=False)
        d = export_network(kind, config, ckpt, int8, check=True, int8=True, calib_images=calib)
    return fp32, int8, d


def aligned_fp32(config, ckpt, path):
    """The float graph the INT8 pose graph is quantised from (export_network's rewrites)."""
    from lowlight_mm.apis.export import build_model
    from lowlight_mm.apis.int8_graph import export_int8_ready
    from lowlight_mm.apis.lean import PoseNetwork, find_step
    from lowlight_mm.utils.pipelines import model_test_pipeline
    with quiet():
        model = build_model('pose', config, ckpt)
    w, h = (int(v) for v in find_step(model_test_pipeline(model.cfg),
                                      'TopdownAffine')['input_size'])
    x = np.zeros((2, 3, h, w), np.float32)
    return export_int8_ready(PoseNetwork(model), x, path, ['logits'])


def part_speed(args, tmp):
    from lowlight_mm.apis.backends import OnnxNet
    from lowlight_mm.apis.calibration import toy_calibration_images
    from lowlight_mm.apis.lean import LeanDetector
    print('\n## speed: network alone, fp32 vs INT8 ONNX Runtime\n')
    print('| network | input | fp32 | fp32, INT8\'s rewritten graph | INT8 | INT8 speed-up '
          '(over the faster fp32) | max abs diff on the input |')
    print('|---|---|---|---|---|---|---|')
    det_model = detector()
    det_ckpt = osp.join(tmp, 'det.pth')
    import torch
    torch.save({'state_dict': det_model.state_dict(), 'meta': {}}, det_ckpt)
    img, _ = toy_calibration_images(1, seed=7)[0]  # not a calibration image
    items = [(name, 'pose', _p(c), _p(k)) for name, (c, k) in ZOO.items()]
    items.append(('FastPose-R50 256x192 (random weights)', 'pose', _p(R50),
                  random_checkpoint(R50, osp.join(tmp, 'r50.pth'))))
    items.append(('RTMDet-tiny 320 (random weights)', 'det', det_model.cfg, det_ckpt))
    for name, kind, cfg, ckpt in items:
        fp32, int8, _ = graphs(kind, cfg, ckpt, tmp, name.split()[0], args.calib)
        if kind == 'pose':
            from lowlight_mm.apis.inference import BatchTopdownPose
            pose = BatchTopdownPose(cfg, ckpt, flip_test=False)
            boxes = _toy_boxes()
            frame = _toy_frame()
            x = pose._lean._normalise(pose._lean.crops([frame], [boxes[:, :4]])[0])
            what = f'{len(x)} crops {x.shape[3]}x{x.shape[2]}'
        else:
            x = LeanDetector(det_model).prepare([img])[0]
            what = f'1 frame {x.shape[3]}x{x.shape[2]}'
        nets = {'fp32': OnnxNet(fp32, args.threads), 'int8': OnnxNet(int8, args.threads)}
        if kind == 'pose':
            nets['fp32 rewritten'] = OnnxNet(aligned_fp32(cfg, ckpt, osp.join(
                tmp, name.split()[0] + '_aligned.onnx')), args.threads)
        t = interleaved({k: (lambda n: lambda: n(x))(n) for k, n in nets.items()}, args.rounds,
                        warmup=3)
        diff = max(float(np.abs(u - v).max()) for u, v in zip(t['fp32'].result, t['int8'].result))
        best = min(t[k].median for k in t if k.startswith('fp32'))
        rew = t['fp32 rewritten'].fmt(1e3, 'ms', '.3g') if 'fp32 rewritten' in t else '-'
        print(f'| {name} | {what} | {t["fp32"].fmt(1e3, "ms", ".3g")} | {rew} | '
              f'{t["int8"].fmt(1e3, "ms", ".3g")} | '
              f'**{best / t["int8"].median:.2f}x** | {diff:.3g} |', flush=True)


def _toy():
    from lowlight_mm.testing.videos import ToyActor, render_toy_frames
    return render_toy_frames([ToyActor('drink', (0.3, 0.4)), ToyActor('jump', (0.7, 0.6))],
                             num_frames=args_frames(), img_shape=(480, 640), seed=2)


_FRAMES = [48]


def args_frames():
    return _FRAMES[0]


def _toy_frame():
    return _toy().frames[0]


def _toy_boxes(t=0):
    toy = _toy()
    xywh = toy.boxes[:, t]
    return np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:],
                           np.ones((len(xywh), 1))], 1).astype(np.float32)


# ---------------------------------------------------------------------------
# AP: tools/test.py's evaluation with the network swapped
# ---------------------------------------------------------------------------
def make_data(root):
    if osp.isfile(osp.join(root, 'annotations', 'toy_val_night.json')):
        return
    env = dict(os.environ, OMP_NUM_THREADS='1')
    py = sys.executable
    subprocess.run([py, 'tools/dataset_converters/make_toy_coco.py', '--out', root,
                    '--num-train', '1', '--num-val', '200', '--seed', '0', '--force'],
                   cwd=ROOT, env=env, check=True)
    subprocess.run([py, 'tools/dataset_converters/coco_to_night.py', '--ann',
                    f'{root}/annotations/toy_val.json', '--img-dir', f'{root}/images/val',
                    '--out-img-dir', f'{root}/images/val_night', '--out-ann',
                    f'{root}/annotations/toy_val_night.json', '--seed', '0'],
                   cwd=ROOT, env=env, check=True)


def swap_network(model, net):
    """The estimator's backbone, neck and head forward replaced by ``net`` (numpy in, logits out)."""
    import torch
    model.extract_feat = lambda x: (x,)
    model.head.forward = lambda feats: torch.from_numpy(
        net(feats[-1].detach().cpu().numpy())[0])


def test_ap(config, ckpt, data, work_dir, net=None):
    """``tools/test.py config ckpt`` on the toy val split, day and night; ``net`` swapped in."""
    from mmengine.config import Config
    from lowlight_mm.engine.runner_utils import build_runner
    from lowlight_mm.evaluation.run_test import apply_test_args
    cfg = Config.fromfile(_p(TEST_CONFIG))
    apply_test_args(cfg, ckpt, work_dir=work_dir, cfg_options={
        'test_dataloader.dataset.data_root': f'{data}/',
        'test_dataloader.dataset.bbox_file': f'{data}/annotations/toy_val_dets.json',
        'test_evaluator.0.ann_file': f'{data}/annotations/toy_val.json',
        'test_evaluator.1.ann_file': f'{data}/annotations/toy_val.json',
        'test_evaluator.0.outfile_prefix': f'{work_dir}/day',
        'test_evaluator.1.outfile_prefix': f'{work_dir}/night'})
    with quiet():
        runner = build_runner(cfg)
        if net is not None:
            swap_network(runner.model, net)
        t0 = time.perf_counter()
        metrics = runner.test()
    return metrics['coco/AP'], metrics['coco-night/AP'], time.perf_counter() - t0


def part_ap(args, tmp):
    import logging
    from lowlight_mm.apis.backends import OnnxNet
    from mmengine.logging import MMLogger
    make_data(args.data)
    print(f'\n## AP on the toy val split ({args.data}), tools/test.py\'s evaluation, '
          'network swapped\n')
    print('| model | metafile AP day / night | network | AP day | AP night | '
          'INT8 - fp32 day / night | test loop s |')
    print('|---|---|---|---|---|---|---|')
    import yaml
    meta = {m['Config']: m for m in yaml.safe_load(open(_p('configs/pose/metafile.yml')))['Models']}
    for name, (cfg, ckpt) in ZOO.items():
        fp32, int8, _ = graphs('pose', _p(cfg), _p(ckpt), tmp, name.split()[0], args.calib)
        res = meta[cfg]['Results']
        want = [next(r['Metrics']['AP'] for r in res if ('night' in r['Dataset']) == n)
                for n in (False, True)]
        got = {}
        for net_name, net in (('torch (tools/test.py)', None),
                              ('ONNX Runtime fp32', OnnxNet(fp32, args.threads)),
                              ('ONNX Runtime INT8', OnnxNet(int8, args.threads))):
            logging.disable(logging.INFO)
            got[net_name] = test_ap(_p(cfg), _p(ckpt), args.data,
                                    osp.join(tmp, f'wd_{len(got)}_{name[:3]}'), net)
            logging.disable(logging.NOTSET)
            day, night, sec = got[net_name]
            gap = ''
            if 'INT8' in net_name:
                f = got['ONNX Runtime fp32']
                gap = f'**{day - f[0]:+.4f} / {night - f[1]:+.4f}**'
            print(f'| {name} | {want[0]:.4f} / {want[1]:.4f} | {net_name} | {day:.4f} | '
                  f'{night:.4f} | {gap} | {sec:.0f} |', flush=True)
        MMLogger._instance_dict.clear()


# ---------------------------------------------------------------------------
# R50 online
# ---------------------------------------------------------------------------
def part_r50(args, tmp):
    import torch
    from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector
    print(f'\n## FastPose-R50 256x192 online, two people, 640x480, {args.frames} frames, '
          'detector every 5th frame\n')
    print('| back-end (pose and detector) | loop frames/s | pose stage ms/frame | '
          'pose-only frames/s | detector ms/call |')
    print('|---|---|---|---|---|')
    toy = _toy()
    boxes = [_toy_boxes(t) for t in range(len(toy.frames))]
    r50_ckpt = random_checkpoint(R50, osp.join(tmp, 'r50.pth'))
    det_model = detector()
    det_ckpt = osp.join(tmp, 'det.pth')
    torch.save({'state_dict': det_model.state_dict(), 'meta': {}}, det_ckpt)
    fp32, int8, _ = graphs('pose', _p(R50), r50_ckpt, tmp, 'r50', args.calib)
    dfp32, dint8, _ = graphs('det', det_model.cfg, det_ckpt, tmp, 'det', args.calib)
    stacks = {}
    for backend, pf, df in (('torch', None, None), ('onnxruntime', fp32, dfp32),
                            ('onnxruntime-int8', int8, dint8)):
        with quiet():
            pose = BatchTopdownPose(_p(R50), r50_ckpt, flip_test=False, backend=backend,
                                    onnx_file=pf, threads=args.threads)
            det = PersonDetector(det_model, score_thr=0.3, backend=backend, onnx_file=df,
                                 threads=args.threads)
        stacks[backend] = (pose, det)
    stage = {k: {'pose': [], 'det': []} for k in stacks}

    def loop(backend):
        pose, det = stacks[backend]
        def run():
            for i, f in enumerate(toy.frames):
                if i % 5 == 0:
                    t0 = time.perf_counter()
                    det([f])  # its boxes are replaced by the rendered ones
                    stage[backend]['det'].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                pose([f], [boxes[i]])
                stage[backend]['pose'].append(time.perf_counter() - t0)
        return run
    t = interleaved({k: loop(k) for k in stacks}, args.r50_rounds, warmup=1)
    n = len(toy.frames)
    for k in stacks:
        p = np.median(stage[k]['pose'])
        d = np.median(stage[k]['det'])
        lo, hi = t[k].spread
        print(f'| {k} | **{n / t[k].median:.2f}** ({n / hi:.2f}-{n / lo:.2f}) | {p * 1e3:.1f} | '
              f'{1 / p:.2f} | {d * 1e3:.1f} |', flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--parts', nargs='+', default=['speed', 'ap', 'r50'],
                   choices=('speed', 'ap', 'r50'))
    p.add_argument('--data', default=osp.join(tempfile.gettempdir(), 'bench_int8_toy_coco'),
                   help='toy COCO root (made when absent)')
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--rounds', type=int, default=30, help='speed: rounds per network')
    p.add_argument('--r50-rounds', type=int, default=3, help='r50: rounds of the whole video')
    p.add_argument('--frames', type=int, default=20, help='r50: video frames')
    p.add_argument('--calib', type=int, default=32, help='toy calibration images for INT8')
    args = p.parse_args(argv)
    _FRAMES[0] = args.frames
    import onnxruntime
    import torch
    from lowlight_mm.apis import backends
    torch.set_num_threads(args.threads)
    # every OnnxNet here takes backends.DEFAULT_SPIN: the pools spin between a run's
    # operators and stop when it returns (session.force_spinning_stop), or sleep between them
    spin = ('spinning between a run\'s operators, stopped at its return' if backends.DEFAULT_SPIN
            else 'sleeping between a run\'s operators')
    print(f'# threads {args.threads} (torch {torch.get_num_threads()}, onnxruntime '
          f'{onnxruntime.__version__} intra-op {args.threads}, {spin}), INT8: static QDQ, '
          f'weights s8 per channel 7-bit, activations u8 MinMax, {args.calib} toy calibration '
          f'images (seed 1, every second dark), pose graphs rewritten for the INT8 kernel '
          f'(apis.int8_graph); {load_average()}', flush=True)
    with tempfile.TemporaryDirectory(prefix='bench_int8_') as tmp:
        for part in args.parts:
            dict(speed=part_speed, ap=part_ap, r50=part_r50)[part](args, tmp)
    print(f'\n# after: {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
