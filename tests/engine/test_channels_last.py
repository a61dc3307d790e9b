"""ChannelsLastHook: NHWC weights and batches for a whole run, same results to rounding.

The reference for every value is the same model run in PyTorch's default NCHW
layout, without the hook.
"""
import copy
from types import SimpleNamespace

import pytest
import torch
import torch.nn as nn
from mmengine.model import BaseDataPreprocessor, BaseModel
from mmengine.runner import Runner

import lowlight_mm  # noqa: F401
from lowlight_mm.engine import ChannelsLastHook

CL = torch.channels_last


class _Net(BaseModel):
    """conv-BN-ReLU-conv with a mean-squared loss; records the layout its first conv sees.

    (No bias before the BN: BN cancels its gradient, and Adam would turn that
    rounding noise into full-size steps.)
    """

    def __init__(self):
        super().__init__(data_preprocessor=BaseDataPreprocessor())
        self.body = nn.Sequential(nn.Conv2d(3, 8, 3, padding=1, bias=False), nn.BatchNorm2d(8),
                                  nn.ReLU(), nn.Conv2d(8, 4, 3, padding=1))
        self.seen = []
        self.body[0].register_forward_pre_hook(
            lambda m, args: self.seen.append(args[0].is_contiguous(memory_format=CL)))

    def forward(self, inputs, targets=None, mode='tensor'):
        out = self.body(inputs)
        if mode == 'loss':
            return dict(loss=((out - targets) ** 2).mean())
        return out


class _Data(torch.utils.data.Dataset):
    def __len__(self):
        return 8

    def __getitem__(self, i):
        g = torch.Generator().manual_seed(i)
        return dict(inputs=torch.randn(3, 12, 10, generator=g),
                    targets=torch.randn(4, 12, 10, generator=g))


def _train(tmp_path, name, hooks):
    torch.manual_seed(0)
    model = _Net()
    runner = Runner(
        model=model, work_dir=str(tmp_path / name),
        # unique per test: mmengine reuses the visualizer (and its save_dir) made under a name
        experiment_name=f'{name}-{tmp_path.name}',
        train_dataloader=dict(dataset=_Data(), batch_size=4, num_workers=0,
                              sampler=dict(type='DefaultSampler', shuffle=False),
                              collate_fn=dict(type='default_collate')),
        train_cfg=dict(by_epoch=True, max_epochs=2),
        optim_wrapper=dict(optimizer=dict(type='Adam', lr=1e-2)),
        custom_hooks=hooks, default_hooks=dict(checkpoint=dict(type='CheckpointHook',
                                                               interval=2)),
        default_scope='mmengine')
    runner.train()
    return model, runner


def test_a_run_trains_in_channels_last_to_the_nchw_result(tmp_path):
    ref, _ = _train(tmp_path, 'nchw', [])
    cl, _ = _train(tmp_path, 'cl', [dict(type='ChannelsLastHook')])
    assert ref.seen == [False] * 4 and cl.seen == [True] * 4  # 2 epochs x 2 batches
    w = cl.body[0].weight
    assert w.is_contiguous(memory_format=CL) and not w.is_contiguous()
    # The same four Adam steps from the same init: equal to rounding, not bit for bit.
    for (k, a), b in zip(ref.state_dict().items(), cl.state_dict().values()):
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5, msg=k)


def test_checkpoints_load_across_layouts(tmp_path):
    cl, _ = _train(tmp_path, 'cl', [dict(type='ChannelsLastHook')])
    ckpt = torch.load(str(tmp_path / 'cl' / 'epoch_2.pth'), map_location='cpu',
                      weights_only=False)
    plain = _Net()
    plain.load_state_dict(ckpt['state_dict'])
    x = torch.randn(2, 3, 12, 10)
    cl.eval()
    plain.eval()
    assert plain.body[0].weight.is_contiguous()
    torch.testing.assert_close(cl(x.contiguous(memory_format=CL)), plain(x),
                               rtol=1e-4, atol=1e-5)


def test_pose_model_sees_channels_last_and_gives_the_nchw_features():
    from mmengine.config import Config
    from mmengine.registry import init_default_scope
    from mmpose.registry import MODELS
    from mmpose.structures import PoseDataSample
    cfg = Config.fromfile(lowlight_mm.get_config_path(
        'pose/sikr_fastpose-r18w12_toy-online-128x96.py'))
    init_default_scope('mmpose')
    torch.manual_seed(0)
    ref = MODELS.build(cfg.model)
    ref.init_weights()
    ref.eval()
    cl = copy.deepcopy(ref)
    ChannelsLastHook().before_run(SimpleNamespace(model=cl))
    imgs = [torch.randint(0, 256, (3, 128, 96), dtype=torch.uint8) for _ in range(2)]

    def preprocess(model):
        samples = [PoseDataSample() for _ in imgs]
        return model.data_preprocessor(dict(inputs=imgs, data_samples=samples), False)['inputs']
    batch, ref_batch = preprocess(cl), preprocess(ref)
    assert batch.is_contiguous(memory_format=CL) and ref_batch.is_contiguous()
    torch.testing.assert_close(batch, ref_batch, rtol=0, atol=0)  # a copy, same values
    with torch.no_grad():
        out, ref_out = cl.extract_feat(batch), ref.extract_feat(ref_batch)
    for a, b in zip(out, ref_out):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


def test_builds_from_the_pose_and_action_registries():
    from mmaction.registry import HOOKS as A
    from mmpose.registry import HOOKS as P
    assert P.get('ChannelsLastHook') is ChannelsLastHook
    assert A.get('ChannelsLastHook') is ChannelsLastHook


def test_a_model_without_a_data_preprocessor_is_a_clear_error():
    with pytest.raises(TypeError, match='data_preprocessor'):
        ChannelsLastHook().before_run(SimpleNamespace(model=nn.Conv2d(3, 3, 1)))
