"""FastPose backbone and neck: torchvision layout, SE placement, shapes, configs."""
import os.path as osp

import pytest
import torch
import torchvision
from mmengine.config import Config
from mmengine.registry import init_default_scope

from mmpose.registry import MODELS
from mmpose.structures import PoseDataSample

import lowlight_mm  # noqa: F401

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
MB_CONFIG = osp.join(ROOT, 'configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py')


def _se_blocks(state_dict):
    return sorted({k.split('.se.')[0] for k in state_dict if '.se.' in k})


@pytest.mark.parametrize('depth', [18, 50])
def test_backbone_has_torchvision_names_and_se_only_with_downsample(depth):
    ours = MODELS.build(dict(type='FastPoseResNet', depth=depth)).state_dict()
    tv = getattr(torchvision.models, f'resnet{depth}')(weights=None).state_dict()
    tv = {k: v for k, v in tv.items() if not k.startswith('fc.')}
    for k, v in tv.items():
        assert k in ours and ours[k].shape == v.shape, k
    extra = set(ours) - set(tv)
    assert all('.se.fc.' in k for k in extra)
    expected = ([f'layer{i}.0' for i in (1, 2, 3, 4)] if depth == 50 else
                [f'layer{i}.0' for i in (2, 3, 4)])
    assert _se_blocks(ours) == expected
    c = 2048 if depth == 50 else 512
    assert ours['layer4.0.se.fc.0.weight'].shape == (c, c)
    assert ours['layer4.0.se.fc.2.weight'].shape == (c, c)


def test_backbone_outputs_and_bn_momentum():
    net = MODELS.build(dict(type='FastPoseResNet', depth=18,
                            out_indices=(0, 1, 2, 3)))
    outs = net(torch.randn(1, 3, 64, 48))
    assert [tuple(o.shape) for o in outs] == [
        (1, 64, 16, 12), (1, 128, 8, 6), (1, 256, 4, 3), (1, 512, 2, 2)]
    assert {m.momentum for m in net.modules()
            if isinstance(m, torch.nn.BatchNorm2d)} == {0.1}
    with pytest.raises(KeyError, match='invalid depth 20'):
        MODELS.build(dict(type='FastPoseResNet', depth=20))


def test_frozen_stages_and_norm_eval():
    net = MODELS.build(dict(type='FastPoseResNet', depth=18, frozen_stages=1,
                            norm_eval=True))
    net.train()
    assert not net.conv1.weight.requires_grad
    assert not any(p.requires_grad for p in net.layer1.parameters())
    assert all(p.requires_grad for p in net.layer2.parameters())
    assert not net.layer3[0].bn1.training


def test_duc_neck_shapes_and_keys():
    neck = MODELS.build(dict(type='DUCNeck'))
    sd = neck.state_dict()
    assert sd['duc1.conv.weight'].shape == (1024, 512, 3, 3)
    assert sd['duc2.conv.weight'].shape == (512, 256, 3, 3)
    assert 'duc1.conv.bias' not in sd
    (out, ) = neck((torch.randn(1, 2048, 8, 6), ))
    assert out.shape == (1, 128, 64, 48)
    wide = MODELS.build(dict(type='DUCNeck', conv_dim=256))
    assert wide.state_dict()['duc2.conv.weight'].shape == (1024, 256, 3, 3)
    assert wide((torch.randn(1, 2048, 8, 6), ))[0].shape == (1, 256, 64, 48)
    with pytest.raises(ValueError, match='divisible'):
        MODELS.build(dict(type='DUCNeck', in_channels=2050))


def test_mb_config_model_and_alphapose_normalisation():
    cfg = Config.fromfile(MB_CONFIG)
    assert cfg.train_dataloader.batch_size == 76
    assert cfg.optim_wrapper.optimizer == dict(type='Adam', lr=1e-4)
    assert cfg.train_cfg.max_epochs == 120
    assert cfg.param_scheduler[0].milestones == [90, 120]
    assert cfg.val_dataloader.dataset.bbox_file == (
        'data/coco/person_detection_results/'
        'COCO_val2017_detections_AP_H_56_person.json')
    for name in ('codec', 'train_pipeline', 'val_pipeline', 'data_root'):
        assert name in cfg
    cfg.model.backbone.init_cfg = None  # no download in tests
    init_default_scope('mmpose')
    model = MODELS.build(cfg.model)
    bgr = torch.randint(0, 256, (1, 3, 256, 192), dtype=torch.uint8)
    data = model.data_preprocessor(
        dict(inputs=[bgr[0]], data_samples=[PoseDataSample()]))
    rgb = bgr[0].flip(0).float() / 255
    mean = torch.tensor([0.406, 0.457, 0.480])[:, None, None]
    torch.testing.assert_close(data['inputs'][0], rgb - mean)
    model.eval()
    with torch.no_grad():
        logits = model.head(model.neck(model.backbone(data['inputs'])))
    assert logits.shape == (1, 17, 64, 48)


def test_toy_config_swaps_model_and_target_encoder_only():
    cfg = Config.fromfile(osp.join(ROOT, 'configs/pose/sikr_fastpose-r18_toy-128x96.py'))
    base = Config.fromfile(osp.join(ROOT, 'configs/pose/td-hm_res18_toy-128x96.py'))
    ours = cfg.train_dataloader.dataset.pipeline
    theirs = base.train_dataloader.dataset.pipeline
    assert [t['type'] for t in ours] == [t['type'] for t in theirs]
    (gen, ) = [t for t in ours if t['type'] == 'GenerateTarget']
    assert gen['encoder'] == dict(type='RegressionLabel', input_size=(96, 128))
    assert cfg.val_dataloader.dataset.pipeline == base.val_dataloader.dataset.pipeline
    assert cfg.model.test_cfg == dict(flip_test=True, shift_coords=True)
    init_default_scope('mmpose')
    model = MODELS.build(cfg.model).eval()
    assert type(model.head).__name__ == 'SIKRHead'
    with torch.no_grad():
        logits = model.head(model.neck(model.backbone(torch.randn(1, 3, 128, 96))))
    assert logits.shape == (1, 17, 32, 24)


def test_base_channels_scales_every_stage_and_the_demo_config_fits():
    net = MODELS.build(dict(type='FastPoseResNet', depth=18, base_channels=16,
                            out_indices=(0, 1, 2, 3)))
    outs = net(torch.randn(2, 3, 64, 48))
    assert [tuple(o.shape) for o in outs] == [
        (2, 16, 16, 12), (2, 32, 8, 6), (2, 64, 4, 3), (2, 128, 2, 2)]
    assert net.conv1.out_channels == 16 and net.out_channels == (16, 32, 64, 128)
    # a quarter width has 1/16 of the conv weights of each layer
    full = MODELS.build(dict(type='FastPoseResNet', depth=18))
    assert full.layer3[1].conv1.weight.numel() == 16 * net.layer3[1].conv1.weight.numel()
    with pytest.raises(ValueError, match='base_channels'):
        MODELS.build(dict(type='FastPoseResNet', depth=18, base_channels=0))
    init_default_scope('mmpose')
    cfg = Config.fromfile(osp.join(ROOT, 'configs/pose/sikr_fastpose-r18w12_toy-online-128x96.py'))
    model = MODELS.build(cfg.model)
    feats = model.extract_feat(torch.randn(1, 3, 128, 96))
    # Output stride 8 (strides (1, 2, 1, 1)): stage 4 is 16x12 at width 12
    # (96 channels), and the neck's PixelShuffle(2) gives the head's exact
    # stride 4: 32x24 logits of 24 channels' features.
    assert tuple(feats[-1].shape) == (1, 24, 32, 24)
    assert tuple(model.head(feats).shape) == (1, 17, 32, 24)
    assert model.neck.num_ducs == 0



def test_strides_set_each_stage_and_keep_the_weights():
    # (1, 2, 2, 1): stage 4 stays at stride 16, so a 64x48 input gives 4x3
    # cells there (64 / 16, 48 / 16) instead of a padded 2x2.
    net = MODELS.build(dict(type='FastPoseResNet', depth=18, base_channels=16,
                            strides=(1, 2, 2, 1), out_indices=(0, 1, 2, 3)))
    outs = net(torch.randn(2, 3, 64, 48))
    assert [tuple(o.shape) for o in outs] == [
        (2, 16, 16, 12), (2, 32, 8, 6), (2, 64, 4, 3), (2, 128, 4, 3)]
    assert net.layer4[0].conv1.stride == (1, 1)
    assert net.layer4[0].downsample[0].stride == (1, 1)
    # Same parameters as the default strides: a checkpoint loads either way.
    default = MODELS.build(dict(type='FastPoseResNet', depth=18, base_channels=16))
    assert {k: v.shape for k, v in net.state_dict().items()} == {
        k: v.shape for k, v in default.state_dict().items()}
    for bad in [(1, 2, 2), (1, 2, 3, 2)]:
        with pytest.raises(ValueError, match='strides'):
            MODELS.build(dict(type='FastPoseResNet', depth=18, strides=bad))
