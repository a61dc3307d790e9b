"""What a run's numbers are made of, hashed, so that two machines can be compared.

Used by ``tools/misc/repro_fingerprint.py`` (its doc says what each field
shows); docs/demo.md ("Why another machine's numbers differ") has this
host's values.
"""
import hashlib
import os
import platform

import numpy as np

from ..datasets import toy
from ..datasets import toy_videos as tv
from ..lowlight import isp

__all__ = ['digest', 'cpu_model', 'data_hashes', 'model_hashes', 'fingerprint']


def digest(arrays):
    """sha256 (16 hex digits) of the arrays' bytes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def cpu_model():
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def data_hashes(n, preset):
    """Hashes of the toy world's first ``n`` images, their twins and a clip."""
    imgs = [toy.render_image(0, i).image for i in range(n)]
    night = [isp.synthesize(im, 0, i, preset=preset, channel_order='bgr')[0]
             for i, im in enumerate(imgs)]
    clip = tv.render_clip(0, 0, 0, num_frames=8)
    return dict(toy_images=digest(imgs), night_twins=digest(night),
                toy_clip=digest([clip.frames]))


def model_hashes(config, steps):
    """Weights after ``steps`` AdamW steps on one seeded batch.

    One thread, seed 0 and the mmpose scope hold only inside: the caller's
    thread count, random state and default scope are as they were after it.
    """
    import torch
    from mmengine.registry import DefaultScope
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        with torch.random.fork_rng(devices=[]), \
                DefaultScope.overwrite_default_scope('mmpose'):
            return _model_hashes(config, steps)
    finally:
        torch.set_num_threads(threads)


def _model_hashes(config, steps):
    import torch
    from mmengine.config import Config
    from mmpose.registry import MODELS
    cfg = Config.fromfile(config)
    torch.manual_seed(0)
    model = MODELS.build(cfg.model)
    h, w = cfg.codec['input_size'][::-1]
    x = torch.rand(8, 3, h, w, generator=torch.Generator().manual_seed(1))

    def forward():
        out = model.head.forward(model.extract_feat(x))
        return out[0] if isinstance(out, tuple) else out

    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    for _ in range(steps):
        loss = forward().float().abs().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return dict(train_steps=digest([v.detach().contiguous().numpy() for _, v in
                                    sorted(model.state_dict().items())]))


def fingerprint(config, steps=3, images=20, preset='arid15'):
    """The fingerprint document: versions, CPU, data and weight hashes.

    Args:
        config (str): pose config whose model takes the training steps.
        steps (int): AdamW steps on one seeded batch (0: the built weights).
        images (int): toy images hashed.
        preset (str): ISP preset of the night twins.

    Returns:
        dict: JSON-ready.
    """
    import cv2
    import torch
    import mmcv
    import mmengine
    import mmpose
    doc = dict(
        versions=dict(python=platform.python_version(), numpy=np.__version__,
                      opencv=cv2.__version__, torch=torch.__version__, mmcv=mmcv.__version__,
                      mmengine=mmengine.__version__, mmpose=mmpose.__version__),
        cpu=dict(model=cpu_model(), torch_capability=torch.backends.cpu.get_cpu_capability(),
                 ATEN_CPU_CAPABILITY=os.environ.get('ATEN_CPU_CAPABILITY'),
                 ONEDNN_MAX_CPU_ISA=os.environ.get('ONEDNN_MAX_CPU_ISA')),
        **data_hashes(images, preset),
        **model_hashes(config, steps),
        settings=dict(config=config, steps=steps, images=images, preset=preset))
    return doc
