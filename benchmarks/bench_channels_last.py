"""One toy training step with ChannelsLastHook vs PyTorch's default NCHW layout.

Both drive the same model, built from the demo's pose config (the real
``TopdownPoseEstimator.train_step``: data preprocessor, forward, SIKR loss,
backward, Adam) on one fixed batch of the toy world's shape, on the CPU, with
one torch thread by default (the demo trains each model on one core).
Peer: the same model left in NCHW, what every mmpose config runs. The rounds
are interleaved after a warm-up (benchmarks/protocol.py); the figure is the
median over all rounds with the min-max spread.

    python benchmarks/bench_channels_last.py             # batch 32, 20 rounds
    python benchmarks/bench_channels_last.py --quick     # batch 4, 3 rounds
"""
import argparse
import sys
from functools import partial
from types import SimpleNamespace

import numpy as np
import torch
from mmengine.config import Config
from mmengine.optim import OptimWrapper
from mmengine.registry import init_default_scope

import lowlight_mm  # noqa: F401
from bench_bf16 import _batch
from lowlight_mm.engine import ChannelsLastHook
from mmpose.registry import MODELS
from protocol import bootstrap_ratio_ci, interleaved, load_average, ratio_line, verdict

CONFIG = 'configs/pose/sikr_fastpose-r18w12_toy-online-128x96.py'


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='batch 4, 3 rounds')
    p.add_argument('--rounds', type=int, default=20)
    p.add_argument('--batch', type=int, default=32)
    p.add_argument('--threads', type=int, default=1)
    args = p.parse_args(argv)
    batch, rounds = (4, 3) if args.quick else (args.batch, args.rounds)
    torch.set_num_threads(args.threads)
    cfg = Config.fromfile(CONFIG)
    init_default_scope('mmpose')
    data = _batch(cfg, batch, np.random.default_rng(0))
    steps = {}
    for name in ('ours', 'peer'):
        torch.manual_seed(0)
        model = MODELS.build(cfg.model)
        model.init_weights()
        model.train()
        if name == 'ours':
            ChannelsLastHook().before_run(SimpleNamespace(model=model))
        wrapper = OptimWrapper(optimizer=torch.optim.Adam(model.parameters(), lr=1e-4))
        steps[name] = partial(model.train_step, data, wrapper)
    t = interleaved(steps, rounds, warmup=2)  # oneDNN builds its kernels on first use
    ci = bootstrap_ratio_ci(t['ours'].times, t['peer'].times)
    name = CONFIG.split('/')[-1].removesuffix('.py')
    ratio_line(f'channels_last_train_step[{name}, batch {batch}, {args.threads} thread(s)]',
               t['ours'], t['peer'], scale=1e3, unit='ms',
               note=f'peer: NCHW; speed-up 95% CI [{ci[0]:.3g}, {ci[1]:.3g}], {verdict(ci)}; '
                    f'{load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
