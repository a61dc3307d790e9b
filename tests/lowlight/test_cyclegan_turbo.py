"""CycleGANTurboTranslator against stand-ins with img2img-turbo's interface.

The real CycleGAN-Turbo (sd-turbo weights, day2night.pkl, CUDA) cannot run
here; these tests exercise only the adapter: pre/post-processing, batching,
fp16, geometry checks, loading from a checkout and the error messages.
"""
import os
import os.path as osp
import sys
import textwrap

import numpy as np
import pytest
import torch

from lowlight_mm.lowlight import cyclegan_turbo as ct
from lowlight_mm.lowlight.cyclegan_turbo import (CycleGANTurboTranslator,
                                                 MissingCycleGANTurboError)


class StandIn(torch.nn.Module):
    """``model(x_t, direction, caption)`` halving brightness, like a 'night'."""

    def __init__(self, zero_red=False, bad_shape=False):
        super().__init__()
        self.calls = []
        self.zero_red, self.bad_shape = zero_red, bad_shape
        self.halved = False

    def half(self):
        self.halved = True
        return self

    def forward(self, x_t, direction=None, caption=None):
        self.calls.append(dict(shape=tuple(x_t.shape), dtype=x_t.dtype,
                               lo=float(x_t.min()), hi=float(x_t.max()),
                               direction=direction, caption=caption))
        y = x_t * 0.5 - 0.5  # [-1, 1] -> [-1, 0]: brightness x 0.5
        if self.zero_red:
            y = y.clone()
            y[:, 0] = -1.0  # channel 0 of the model's RGB input
        if self.bad_shape:
            y = y[..., :-1]
        return y


def _images():
    rng = np.random.default_rng(0)
    base = [np.full((37, 53, 3), 200, np.uint8), np.full((64, 48, 3), 100, np.uint8),
            rng.integers(0, 256, (20, 90, 3), dtype=np.uint8)]
    return base + [b.copy() for b in base[:2]]


def test_geometry_values_and_batching():
    model = StandIn()
    tr = CycleGANTurboTranslator(model=model, device='cpu', batch_size=2,
                                 size=64)
    imgs = _images()
    outs = tr(imgs)
    assert [o.shape for o in outs] == [i.shape for i in imgs]
    assert all(o.dtype == np.uint8 for o in outs)
    # Flat images survive the Lanczos round trip: half brightness, 1-level
    # truncation of ToPILImage.
    assert np.abs(outs[0].astype(int) - 100).max() <= 1
    assert np.abs(outs[1].astype(int) - 50).max() <= 1
    assert [c['shape'] for c in model.calls] == [(2, 3, 64, 64)] * 2 + [(1, 3, 64, 64)]
    assert all(c['direction'] == 'a2b' for c in model.calls)
    assert [c['caption'] for c in model.calls] == [
        ['driving in the night'] * 2] * 2 + [['driving in the night']]
    # Normalize([0.5], [0.5]): 200 -> 0.568..., 100 -> -0.216...
    assert model.calls[0]['hi'] == pytest.approx(200 / 255 * 2 - 1, abs=1e-3)
    assert model.calls[0]['lo'] == pytest.approx(100 / 255 * 2 - 1, abs=1e-3)
    assert tr.describe()['backend'] == 'cyclegan_turbo'


def test_fp16_and_channel_order():
    model = StandIn(zero_red=True)
    tr = CycleGANTurboTranslator(model=model, device='cpu', fp16=True, size=32,
                                 channel_order='bgr')
    img = np.full((30, 40, 3), 180, np.uint8)
    out = tr([img])[0]
    assert model.halved and model.calls[0]['dtype'] == torch.float16
    # The model's red channel is the last one of a BGR image.
    assert out[..., 2].max() == 0 and out[..., 0].min() >= 88


def test_bad_inputs_and_outputs():
    tr = CycleGANTurboTranslator(model=StandIn(bad_shape=True), device='cpu',
                                 size=32)
    with pytest.raises(ValueError, match=r'returned a batch of shape \(1, 3, 32, 31\)'):
        tr([np.zeros((8, 8, 3), np.uint8)])
    with pytest.raises(ValueError, match=r'image 1 must be \(H, W, 3\) uint8'):
        tr([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.uint8)])
    with pytest.raises(ValueError, match='batch_size'):
        CycleGANTurboTranslator(model=StandIn(), device='cpu', batch_size=0)


def _fake_checkout(tmp_path):
    """A stand-in checkout with img2img-turbo's module layout: ``model.py``
    holds ``make_1step_sched()``, which loads the scheduler from the
    hard-coded hub name through model.py's own ``DDPMScheduler``;
    ``cyclegan_turbo.py`` imports it (and its transformers/diffusers classes)
    by name. Every ``from_pretrained`` of the stand-in behaves like the hub in
    offline mode: a name that is not a local directory with the subfolder
    fails."""
    repo = tmp_path / 'img2img-turbo'
    (repo / 'src').mkdir(parents=True)
    (repo / 'src' / 'hub.py').write_text(textwrap.dedent('''
        import os
        LOADED = []

        class Pretrained:
            @classmethod
            def from_pretrained(cls, name, subfolder=None):
                if not os.path.isdir(os.path.join(name, subfolder or "")):
                    raise OSError(f"offline: {name}/{subfolder} is not cached")
                LOADED.append((cls.__name__, name, subfolder))
                return cls()
        '''))
    (repo / 'src' / 'model.py').write_text(textwrap.dedent('''
        from hub import Pretrained

        class DDPMScheduler(Pretrained):
            pass

        def make_1step_sched():
            return DDPMScheduler.from_pretrained("stabilityai/sd-turbo",
                                                 subfolder="scheduler")
        '''))
    (repo / 'src' / 'cyclegan_turbo.py').write_text(textwrap.dedent('''
        import torch
        from hub import Pretrained
        from model import make_1step_sched

        class AutoTokenizer(Pretrained):
            pass

        class UNet2DConditionModel(Pretrained):
            pass

        class CycleGAN_Turbo(torch.nn.Module):
            def __init__(self, pretrained_name=None, pretrained_path=None,
                         ckpt_folder="checkpoints", lora_rank_unet=8,
                         lora_rank_vae=4):
                super().__init__()
                self.tok = AutoTokenizer.from_pretrained(
                    "stabilityai/sd-turbo", subfolder="tokenizer")
                self.sched = make_1step_sched()
                self.unet = UNet2DConditionModel.from_pretrained(
                    "stabilityai/sd-turbo", subfolder="unet")
                self.pretrained_path = pretrained_path

            def forward(self, x_t, direction=None, caption=None):
                return -x_t
        '''))
    sd = tmp_path / 'sd-turbo'
    for sub in ('tokenizer', 'text_encoder', 'vae', 'unet', 'scheduler'):
        (sd / sub).mkdir(parents=True)
    ckpt = tmp_path / 'day2night.pkl'
    ckpt.write_bytes(b'x')
    return str(repo), str(sd), str(ckpt)


_STAND_IN_MODULES = ('cyclegan_turbo', 'model', 'hub')


def test_loads_a_checkout_with_local_weights_only(tmp_path, monkeypatch):
    repo, sd, ckpt = _fake_checkout(tmp_path)
    monkeypatch.setattr(ct, '_have_package', lambda name: True)
    monkeypatch.setattr(sys, 'path', list(sys.path))
    for mod in _STAND_IN_MODULES:
        monkeypatch.delitem(sys.modules, mod, raising=False)
    monkeypatch.delenv('HF_HUB_OFFLINE', raising=False)
    try:
        tr = CycleGANTurboTranslator(repo=repo, sd_turbo=sd, checkpoint=ckpt,
                                     device='cpu', size=16)
        # Every hard-coded hub load was redirected to the local snapshot,
        # the scheduler's (made in model.py) included.
        assert sys.modules['hub'].LOADED == [
            ('AutoTokenizer', sd, 'tokenizer'), ('DDPMScheduler', sd, 'scheduler'),
            ('UNet2DConditionModel', sd, 'unet')]
        assert tr.model.pretrained_path == ckpt and not tr.model.training
        import os
        assert os.environ['HF_HUB_OFFLINE'] == '1'
        out = tr([np.full((10, 12, 3), 255, np.uint8)])[0]
        assert out.shape == (10, 12, 3) and out.max() == 0  # -x: white -> black
    finally:
        for mod in _STAND_IN_MODULES:
            sys.modules.pop(mod, None)


def test_a_second_load_uses_its_own_snapshot_and_refuses_another_checkout(tmp_path,
                                                                          monkeypatch):
    import shutil
    repo, sd, ckpt = _fake_checkout(tmp_path / 'a')
    sd2 = str(tmp_path / 'sd-turbo-2')
    shutil.copytree(sd, sd2)
    other_repo, _, _ = _fake_checkout(tmp_path / 'b')
    monkeypatch.setattr(ct, '_have_package', lambda name: True)
    monkeypatch.setattr(sys, 'path', list(sys.path))
    for mod in _STAND_IN_MODULES:
        monkeypatch.delitem(sys.modules, mod, raising=False)
    try:
        for snapshot in (sd, sd2):
            CycleGANTurboTranslator(repo=repo, sd_turbo=snapshot, checkpoint=ckpt,
                                    device='cpu', size=16)
        # the second translator's three loads came from its own snapshot
        assert [name for _, name, _ in sys.modules['hub'].LOADED] == [sd] * 3 + [sd2] * 3
        with pytest.raises(MissingCycleGANTurboError, match='already imported img2img-turbo'
                           ) as e:
            CycleGANTurboTranslator(repo=other_repo, sd_turbo=sd, checkpoint=ckpt,
                                    device='cpu', size=16)
        assert osp.join(other_repo, 'src') in str(e.value) and '\n' not in str(e.value)
    finally:
        for mod in _STAND_IN_MODULES:
            sys.modules.pop(mod, None)


def test_missing_pieces_fail_with_one_clear_line(tmp_path, monkeypatch):
    repo, sd, ckpt = _fake_checkout(tmp_path)

    def err(**kw):
        args = dict(repo=repo, sd_turbo=sd, checkpoint=ckpt, device='cpu')
        args.update(kw)
        with pytest.raises(MissingCycleGANTurboError) as e:
            CycleGANTurboTranslator(**args)
        msg = str(e.value)
        assert '\n' not in msg
        return msg

    assert 'no img2img-turbo checkout' in err(repo=str(tmp_path / 'nope'))
    assert 'not a local sd-turbo snapshot' in err(sd_turbo=str(tmp_path))
    import shutil
    shutil.rmtree(osp.join(sd, 'scheduler'))
    msg = err()
    assert 'not a local sd-turbo snapshot' in msg and "no 'scheduler/'" in msg
    os.makedirs(osp.join(sd, 'scheduler'))
    assert 'day2night.pkl' in err(checkpoint=str(tmp_path / 'missing.pkl'))
    monkeypatch.setattr(ct, '_have_package', lambda name: name != 'peft')
    assert "package 'peft' is missing" in err()
    monkeypatch.setattr(ct, '_have_package', lambda name: True)
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: False)
    assert 'CUDA is not available' in err(device='cuda')
