"""One FastPose training step with SIKRHead vs mmpose's heatmap and integral heads.

Same FastPose backbone and DUC neck, three heads, each with its own loss:

(a) ours: ``SIKRHead`` + ``SIKRLoss`` (symmetric integral backward);
(b) peer: mmpose ``HeatmapHead`` (the same 3x3 conv, no deconvs) +
    ``KeypointMSELoss`` on MSRA Gaussian targets;
(c) peer: mmpose ``IntegralRegressionHead`` (the same 3x3 conv) +
    ``SmoothL1Loss``.

A step is forward + loss + backward + Adam update, on CPU; the head figures
time the head alone (logits, loss and backward to fixed neck features). The
variants run on one protocol (benchmarks/protocol.py): a warm-up step each,
then interleaved rounds in a rotating order; each figure is the median over
all rounds with its min-max, and the ratio (ours / peer, time) comes with a
95 % bootstrap interval over the paired rounds. When that interval covers 1
the line says ``parity``: the two cannot be told apart on this machine (shared
with other jobs; the load average is printed). Goal: (a) <= 1.0x (b).

    python benchmarks/bench_sikr_head.py            # FastPose-R50, batch 8, 256x192
    python benchmarks/bench_sikr_head.py --quick    # R18, batch 2, 128x96
"""
import argparse
import os.path as osp
import sys

import numpy as np
import torch
from mmengine.registry import init_default_scope
from mmengine.structures import InstanceData, PixelData

import lowlight_mm  # noqa: F401
from mmpose.codecs import MSRAHeatmap, RegressionLabel
from mmpose.registry import MODELS
from mmpose.structures import PoseDataSample

sys.path.insert(0, osp.dirname(osp.abspath(__file__)))  # benchmarks/protocol.py
from protocol import bootstrap_ratio_ci, interleaved, load_average, verdict  # noqa: E402

K = 17


def _heads(conv_dim, heatmap_size):
    final = dict(kernel_size=3, padding=1)
    return {
        'sikr': dict(type='SIKRHead', in_channels=conv_dim, num_joints=K),
        'heatmap': dict(
            type='HeatmapHead', in_channels=conv_dim, out_channels=K,
            deconv_out_channels=None, final_layer=final,
            loss=dict(type='KeypointMSELoss', use_target_weight=True)),
        'integral': dict(
            type='IntegralRegressionHead', in_channels=conv_dim,
            in_featuremap_size=heatmap_size, num_joints=K,
            deconv_out_channels=None, final_layer=final,
            loss=dict(type='SmoothL1Loss', use_target_weight=True)),
    }


def build_models(depth, input_size):
    """Three TopdownPoseEstimators sharing a backbone/neck architecture."""
    init_default_scope('mmpose')
    w, h = input_size
    heatmap_size = (w // 4, h // 4)
    in_channels = 2048 if depth >= 50 else 512
    neck = dict(type='DUCNeck', in_channels=in_channels,
                duc_channels=None if depth >= 50 else (512, 512))
    models = {}
    for name, head in _heads(128, heatmap_size).items():
        torch.manual_seed(0)  # identical backbone/neck weights in all three
        models[name] = MODELS.build(dict(
            type='TopdownPoseEstimator',
            backbone=dict(type='FastPoseResNet', depth=depth),
            neck=neck, head=head))
        models[name].train()
    return models, heatmap_size


def make_samples(batch, input_size, heatmap_size, seed=0):
    """Data samples carrying both heatmap and regression targets."""
    rng = np.random.default_rng(seed)
    hm_codec = MSRAHeatmap(input_size, heatmap_size, sigma=2)
    reg_codec = RegressionLabel(input_size)
    samples = []
    for _ in range(batch):
        kpts = rng.uniform(0, 1, (1, K, 2)) * (np.array(input_size) - 1)
        vis = np.ones((1, K), np.float32)
        hm = hm_codec.encode(kpts, vis)
        reg = reg_codec.encode(kpts, vis)
        s = PoseDataSample()
        s.gt_fields = PixelData(heatmaps=torch.from_numpy(hm['heatmaps']))
        s.gt_instance_labels = InstanceData(
            keypoint_labels=torch.from_numpy(reg['keypoint_labels']),
            keypoint_weights=torch.from_numpy(hm['keypoint_weights']))
        samples.append(s)
    return samples


def make_step(model, inputs, samples):
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)

    def step():
        opt.zero_grad(set_to_none=True)
        losses = model.loss(inputs, samples)
        losses['loss_kpt'].backward()
        opt.step()
    return step


def make_head_step(model, feats, samples):
    # The head alone, from fixed neck features: where the three differ.
    def step():
        feats[0].grad = None
        model.head.loss(feats, samples)['loss_kpt'].backward()
    return step


def compare(name, times, peer, what):
    """Print ``name: ours X ms (min-max), peer Y ms (min-max), ratio Z`` (ours / peer).

    The verdict is ``parity`` unless the bootstrap interval of the ratio excludes 1.
    """
    ours, other = times['sikr'], times[peer]
    speedup_ci = bootstrap_ratio_ci(ours.times, other.times)  # peer / ours
    lo, hi = 1 / speedup_ci[1], 1 / speedup_ci[0]
    # A bootstrap over a handful of rounds has too few distinct resamples to separate.
    call = verdict(speedup_ci) if len(ours.times) >= 8 else 'parity (too few rounds to separate)'
    print(f'{name}: ours {ours.fmt(1e3, "ms")}, peer {other.fmt(1e3, "ms")} ({what}), '
          f'ratio {ours.median / other.median:.3f}  [95% CI {lo:.3f}-{hi:.3f} over '
          f'{len(ours.times)} paired rounds: {call}]', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true',
                        help='FastPose-R18, batch 2, 128x96 (a smoke run)')
    parser.add_argument('--repeats', type=int, default=None,
                        help='timed rounds of every variant (default 15, quick 10); the '
                        'head-only figures use at least 20')
    args = parser.parse_args(argv)
    depth, batch, input_size = ((18, 2, (96, 128)) if args.quick else
                                (50, 8, (192, 256)))
    repeats = args.repeats or (10 if args.quick else 15)
    print(f'# {load_average()}', flush=True)
    models, heatmap_size = build_models(depth, input_size)
    inputs = torch.randn(batch, 3, input_size[1], input_size[0])
    samples = make_samples(batch, input_size, heatmap_size)
    steps = {n: make_step(m, inputs, samples) for n, m in models.items()}
    times = interleaved(steps, repeats, warmup=1)
    h, w = input_size[1] // 4, input_size[0] // 4
    feats = (torch.randn(batch, 128, h, w, requires_grad=True), )
    head_steps = {n: make_head_step(m, feats, samples)
                  for n, m in models.items()}
    head_times = interleaved(head_steps, max(repeats, 20), warmup=1)
    print(f'# FastPose-R{depth} batch {batch} {input_size[0]}x{input_size[1]}, CPU, '
          f'{torch.get_num_threads()} threads; every variant: 1 warm-up step, then '
          f'{repeats} interleaved rounds (head alone: {max(repeats, 20)})')
    heatmap, integral = 'HeatmapHead+KeypointMSELoss', 'IntegralRegressionHead+SmoothL1Loss'
    compare('sikr_train_step_vs_heatmap', times, 'heatmap', heatmap)
    compare('sikr_train_step_vs_integral', times, 'integral', integral)
    compare('sikr_head_step_vs_heatmap', head_times, 'heatmap', heatmap)
    compare('sikr_head_step_vs_integral', head_times, 'integral', integral)
    print(f'# {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
