"""One toy training step: BF16OptimWrapper (bf16 autocast) vs mmengine's fp32 OptimWrapper.

Both wrappers drive the same model from a shipped toy config (the real
``TopdownPoseEstimator.train_step``: data preprocessor, forward, loss,
backward, Adam) on one fixed batch of the toy world's shape, on the CPU.
Peer: ``mmengine.optim.OptimWrapper`` in fp32, the default of every mmpose
config; mmengine's own ``AmpOptimWrapper`` refuses to run without a GPU.
Steps run interleaved after a warm-up; medians are reported.

    python benchmarks/bench_bf16.py                  # both toy pose configs, batch 32
    python benchmarks/bench_bf16.py --quick          # the SIKR config, batch 4
"""
import argparse
import statistics
import sys
import time

import numpy as np
import torch
from mmengine.config import Config
from mmengine.optim import OptimWrapper
from mmengine.registry import init_default_scope
from mmengine.structures import InstanceData, PixelData

import lowlight_mm  # noqa: F401
from lowlight_mm.engine import BF16OptimWrapper
from lowlight_mm.engine.optim_wrappers import cpu_has_bf16
from mmpose.registry import KEYPOINT_CODECS, MODELS
from mmpose.structures import PoseDataSample

CONFIGS = ('configs/pose/td-hm_res18_toy-128x96.py',
           'configs/pose/sikr_fastpose-r18_toy-128x96.py')


def _batch(cfg, batch_size, rng):
    # The head's decoder: a child config's top-level `codec` is merged with its base's.
    codec_cfg = cfg.model.head.decoder
    codec = KEYPOINT_CODECS.build(codec_cfg)
    w, h = codec_cfg['input_size']
    samples = []
    for _ in range(batch_size):
        kpts = rng.uniform([0, 0], [w, h], (1, 17, 2)).astype(np.float32)
        vis = np.ones((1, 17), np.float32)
        enc = codec.encode(kpts, vis)
        s = PoseDataSample(metainfo=dict(input_size=(w, h), flip_indices=list(range(17))))
        s.gt_instances = InstanceData(keypoints=kpts)
        s.gt_instance_labels = InstanceData(
            keypoint_weights=torch.from_numpy(enc['keypoint_weights']))
        if 'heatmaps' in enc:
            s.gt_fields = PixelData(heatmaps=torch.from_numpy(enc['heatmaps']))
        else:
            s.gt_instance_labels.keypoint_labels = torch.from_numpy(enc['keypoint_labels'])
        samples.append(s)
    inputs = [torch.from_numpy(rng.integers(0, 256, (3, h, w), dtype=np.uint8))
              for _ in range(batch_size)]
    return dict(inputs=inputs, data_samples=samples)


def bench(config, batch_size, steps):
    cfg = Config.fromfile(config)
    init_default_scope('mmpose')
    rng = np.random.default_rng(0)
    data = _batch(cfg, batch_size, rng)
    runs = {}
    # ours: the default policy (fp32 where the CPU has no native bf16);
    # emulated: bf16 autocast forced, which is what such a CPU would run.
    for name in ('ours', 'emulated', 'peer'):
        torch.manual_seed(0)
        model = MODELS.build(cfg.model)
        model.train()
        opt = torch.optim.Adam(model.parameters(), lr=1e-4)
        if name != 'peer':
            wrapper = BF16OptimWrapper(optimizer=opt,
                                       fp32_modules=cfg.optim_wrapper.get('fp32_modules', ()),
                                       unsupported='fp32' if name == 'ours' else 'emulate')
        else:
            wrapper = OptimWrapper(optimizer=opt)
        runs[name] = (model, wrapper, [])
    for _ in range(2):  # warm-up: oneDNN builds its kernels on first use
        for model, wrapper, _t in runs.values():
            model.train_step(data, wrapper)
    for i in range(steps):
        order = list(runs.values()) if i % 2 == 0 else list(runs.values())[::-1]
        for model, wrapper, times in order:
            t0 = time.perf_counter()
            model.train_step(data, wrapper)
            times.append(time.perf_counter() - t0)
    return {k: statistics.median(v[2]) * 1e3 for k, v in runs.items()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='SIKR config, batch 4, 3 steps')
    p.add_argument('--steps', type=int, default=8)
    args = p.parse_args(argv)
    configs = CONFIGS[1:] if args.quick else CONFIGS
    batch, steps = (4, 3) if args.quick else (32, args.steps)
    with open('/proc/cpuinfo') as f:
        cpuinfo = f.read()
    flags = [f for f in ('amx_bf16', 'avx512_bf16') if f in cpuinfo]
    for config in configs:
        r = bench(config, batch, steps)
        name = config.split('/')[-1].removesuffix('.py')
        print(f'bf16_train_step[{name}, batch {batch}]: ours {r["ours"]:.1f} ms, bf16 forced '
              f'{r["emulated"]:.1f} ms, peer {r["peer"]:.1f} ms (fp32 OptimWrapper), speed-up '
              f'{r["peer"] / r["ours"]:.2f}x (forced: {r["peer"] / r["emulated"]:.2f}x)'
              f'  (cpu: {", ".join(flags) or "no bf16 units"}, native bf16: {cpu_has_bf16()})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
