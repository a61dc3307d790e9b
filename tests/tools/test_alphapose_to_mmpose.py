"""AlphaPose FastPose -> mmpose conversion against an independent reference.

The reference below is written from AlphaPose's architecture description
(SE-ResNet ``preact``, PixelShuffle ``suffle1``, ``duc1``/``duc2``,
``conv_out``) as plain functional torch over the AlphaPose state dict; it
shares no code with lowlight_mm's modules.
"""
import os.path as osp
from collections import OrderedDict

import pytest
import torch
import torch.nn.functional as F
from mmengine.config import Config
from mmengine.registry import DefaultScope, init_default_scope

from mmpose.registry import MODELS

import lowlight_mm  # noqa: F401
from lowlight_mm.models.utils.alphapose_keys import convert_fastpose_checkpoint

from helpers import ROOT, load_tool

MB_CONFIG = osp.join(ROOT, 'configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py')

tool = load_tool('model_converters/alphapose_to_mmpose.py')

R50_BLOCKS = (3, 4, 6, 3)


# --------------------------------------------------------------- reference
def _bn(sd, name, c, gen):
    sd[f'{name}.weight'] = 1 + 0.1 * torch.randn(c, generator=gen)
    sd[f'{name}.bias'] = 0.1 * torch.randn(c, generator=gen)
    sd[f'{name}.running_mean'] = 0.1 * torch.randn(c, generator=gen)
    sd[f'{name}.running_var'] = 0.5 + torch.rand(c, generator=gen)
    sd[f'{name}.num_batches_tracked'] = torch.tensor(7)


def _conv(sd, name, cout, cin, k, gen):
    sd[name] = torch.randn(cout, cin, k, k, generator=gen) * (2 / (cin * k * k))**.5


def alphapose_fastpose_r50(num_joints=17, conv_dim=128, seed=0):
    """A random state dict with exactly AlphaPose FastPose-R50's keys/shapes."""
    gen = torch.Generator().manual_seed(seed)
    sd = OrderedDict()
    _conv(sd, 'preact.conv1.weight', 64, 3, 7, gen)
    _bn(sd, 'preact.bn1', 64, gen)
    inplanes = 64
    for stage, n in enumerate(R50_BLOCKS):
        planes = 64 * 2**stage
        for i in range(n):
            p = f'preact.layer{stage + 1}.{i}'
            _conv(sd, f'{p}.conv1.weight', planes, inplanes, 1, gen)
            _bn(sd, f'{p}.bn1', planes, gen)
            _conv(sd, f'{p}.conv2.weight', planes, planes, 3, gen)
            _bn(sd, f'{p}.bn2', planes, gen)
            _conv(sd, f'{p}.conv3.weight', planes * 4, planes, 1, gen)
            _bn(sd, f'{p}.bn3', planes * 4, gen)
            if i == 0:
                _conv(sd, f'{p}.downsample.0.weight', planes * 4, inplanes, 1, gen)
                _bn(sd, f'{p}.downsample.1', planes * 4, gen)
                c = planes * 4
                for j in (0, 2):
                    sd[f'{p}.se.fc.{j}.weight'] = torch.randn(c, c, generator=gen) / c**.5
                    sd[f'{p}.se.fc.{j}.bias'] = 0.1 * torch.randn(c, generator=gen)
            inplanes = planes * 4
    _conv(sd, 'duc1.conv.weight', 1024, 512, 3, gen)
    _bn(sd, 'duc1.bn', 1024, gen)
    _conv(sd, 'duc2.conv.weight', 4 * conv_dim, 256, 3, gen)
    _bn(sd, 'duc2.bn', 4 * conv_dim, gen)
    _conv(sd, 'conv_out.weight', num_joints, conv_dim, 3, gen)
    sd['conv_out.bias'] = 0.1 * torch.randn(num_joints, generator=gen)
    return sd


def reference_forward(sd, x):
    """AlphaPose FastPose-R50 in eval mode, from the architecture description."""
    def bn(t, name):
        return F.batch_norm(t, sd[f'{name}.running_mean'], sd[f'{name}.running_var'],
                            sd[f'{name}.weight'], sd[f'{name}.bias'], False, 0.1, 1e-5)

    x = F.relu(bn(F.conv2d(x, sd['preact.conv1.weight'], stride=2, padding=3), 'preact.bn1'))
    x = F.max_pool2d(x, 3, 2, 1)
    for stage, n in enumerate(R50_BLOCKS):
        for i in range(n):
            p = f'preact.layer{stage + 1}.{i}'
            stride = 2 if (i == 0 and stage > 0) else 1
            out = F.relu(bn(F.conv2d(x, sd[f'{p}.conv1.weight']), f'{p}.bn1'))
            out = F.relu(bn(F.conv2d(out, sd[f'{p}.conv2.weight'], stride=stride, padding=1),
                            f'{p}.bn2'))
            out = bn(F.conv2d(out, sd[f'{p}.conv3.weight']), f'{p}.bn3')
            if i == 0:  # the SE block sits where the downsample is
                y = out.mean((2, 3))
                y = F.relu(F.linear(y, sd[f'{p}.se.fc.0.weight'], sd[f'{p}.se.fc.0.bias']))
                y = torch.sigmoid(F.linear(y, sd[f'{p}.se.fc.2.weight'], sd[f'{p}.se.fc.2.bias']))
                out = out * y[:, :, None, None]
                res = bn(F.conv2d(x, sd[f'{p}.downsample.0.weight'], stride=stride),
                         f'{p}.downsample.1')
            else:
                res = x
            x = F.relu(out + res)
    x = F.pixel_shuffle(x, 2)
    for d in ('duc1', 'duc2'):
        x = F.conv2d(x, sd[f'{d}.conv.weight'], padding=1)
        x = F.pixel_shuffle(F.relu(bn(x, f'{d}.bn')), 2)
    return F.conv2d(x, sd['conv_out.weight'], sd['conv_out.bias'], padding=1)


def alphapose_fastpose_r18(num_joints=17, seed=0):
    """A random state dict with AlphaPose FastPose-R18's keys/shapes.

    SE-ResNet-18 has basic blocks (two 3x3 convs, the stride on the first);
    only a block with a downsample (the first of layers 2-4) has an SE layer.
    FastPose-R18's neck is narrower than R50's: DUC 128->256 and 64->128
    (inputs after each PixelShuffle), and conv_out takes 32 channels.
    """
    gen = torch.Generator().manual_seed(seed)
    sd = OrderedDict()
    _conv(sd, 'preact.conv1.weight', 64, 3, 7, gen)
    _bn(sd, 'preact.bn1', 64, gen)
    inplanes = 64
    for stage in range(4):
        planes = 64 * 2**stage
        for i in range(2):
            p = f'preact.layer{stage + 1}.{i}'
            _conv(sd, f'{p}.conv1.weight', planes, inplanes if i == 0 else planes, 3, gen)
            _bn(sd, f'{p}.bn1', planes, gen)
            _conv(sd, f'{p}.conv2.weight', planes, planes, 3, gen)
            _bn(sd, f'{p}.bn2', planes, gen)
            if i == 0 and stage > 0:
                _conv(sd, f'{p}.downsample.0.weight', planes, inplanes, 1, gen)
                _bn(sd, f'{p}.downsample.1', planes, gen)
                for j in (0, 2):
                    sd[f'{p}.se.fc.{j}.weight'] = (torch.randn(planes, planes, generator=gen)
                                                   / planes**.5)
                    sd[f'{p}.se.fc.{j}.bias'] = 0.1 * torch.randn(planes, generator=gen)
        inplanes = planes
    _conv(sd, 'duc1.conv.weight', 256, 128, 3, gen)
    _bn(sd, 'duc1.bn', 256, gen)
    _conv(sd, 'duc2.conv.weight', 128, 64, 3, gen)
    _bn(sd, 'duc2.bn', 128, gen)
    _conv(sd, 'conv_out.weight', num_joints, 32, 3, gen)
    sd['conv_out.bias'] = 0.1 * torch.randn(num_joints, generator=gen)
    return sd


def reference_forward_r18(sd, x):
    """AlphaPose FastPose-R18 in eval mode, from the architecture description."""
    def bn(t, name):
        return F.batch_norm(t, sd[f'{name}.running_mean'], sd[f'{name}.running_var'],
                            sd[f'{name}.weight'], sd[f'{name}.bias'], False, 0.1, 1e-5)

    x = F.relu(bn(F.conv2d(x, sd['preact.conv1.weight'], stride=2, padding=3), 'preact.bn1'))
    x = F.max_pool2d(x, 3, 2, 1)
    for stage in range(4):
        for i in range(2):
            p = f'preact.layer{stage + 1}.{i}'
            stride = 2 if (i == 0 and stage > 0) else 1
            out = F.relu(bn(F.conv2d(x, sd[f'{p}.conv1.weight'], stride=stride, padding=1),
                            f'{p}.bn1'))
            out = bn(F.conv2d(out, sd[f'{p}.conv2.weight'], padding=1), f'{p}.bn2')
            if f'{p}.downsample.0.weight' in sd:
                y = out.mean((2, 3))
                y = F.relu(F.linear(y, sd[f'{p}.se.fc.0.weight'], sd[f'{p}.se.fc.0.bias']))
                y = torch.sigmoid(F.linear(y, sd[f'{p}.se.fc.2.weight'], sd[f'{p}.se.fc.2.bias']))
                out = out * y[:, :, None, None]
                res = bn(F.conv2d(x, sd[f'{p}.downsample.0.weight'], stride=stride),
                         f'{p}.downsample.1')
            else:
                res = x
            x = F.relu(out + res)
    x = F.pixel_shuffle(x, 2)  # 512 -> 128 channels
    for d in ('duc1', 'duc2'):
        x = F.conv2d(x, sd[f'{d}.conv.weight'], padding=1)
        x = F.pixel_shuffle(F.relu(bn(x, f'{d}.bn')), 2)
    return F.conv2d(x, sd['conv_out.weight'], sd['conv_out.bias'], padding=1)


# ------------------------------------------------------------------- tests
@pytest.fixture(scope='module', autouse=True)
def _mmpose_scope():
    # Type names resolve in mmpose's registry whatever an earlier test left current.
    with DefaultScope.overwrite_default_scope('mmpose'):
        yield


@pytest.fixture(scope='module')
def r50_state_dict():
    return alphapose_fastpose_r50()


def _model(cfg_path=MB_CONFIG, **head):
    cfg = Config.fromfile(cfg_path)
    cfg.model.backbone.init_cfg = None
    cfg.model.head.update(head)
    init_default_scope('mmpose')
    return MODELS.build(cfg.model)


def test_converted_model_reproduces_alphapose_logits(tmp_path, r50_state_dict):
    src, dst = tmp_path / 'fastpose.pth', tmp_path / 'out' / 'mmpose.pth'
    # DataParallel prefix on half the keys: both spellings are accepted
    sd = OrderedDict((('module.' + k) if i % 2 else k, v)
                     for i, (k, v) in enumerate(r50_state_dict.items()))
    torch.save(sd, src)
    assert tool.main([str(src), str(dst), '--num-keypoints', '17']) == 0

    ckpt = torch.load(dst, map_location='cpu', weights_only=True)
    assert ckpt['meta']['dataset_meta']['num_keypoints'] == 17
    assert ckpt['meta']['dataset_meta']['dataset_name'] == 'coco'
    model = _model()
    result = model.load_state_dict(ckpt['state_dict'], strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    model.eval()
    x = torch.randn(2, 3, 128, 96, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        ours = model.head(model.neck(model.backbone(x)))
        ref = reference_forward(r50_state_dict, x)
    assert ours.shape == ref.shape == (2, 17, 32, 24)
    torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-4 * ref.abs().max().item())


def test_converted_checkpoint_loads_with_init_model(tmp_path, r50_state_dict):
    from mmpose.apis import init_model
    src, dst = tmp_path / 'fastpose.pth', tmp_path / 'mmpose.pth'
    torch.save(r50_state_dict, src)
    assert tool.main([str(src), str(dst)]) == 0
    model = init_model(MB_CONFIG, str(dst), device='cpu')
    assert model.dataset_meta['num_keypoints'] == 17
    torch.testing.assert_close(model.head.final_layer.bias,
                               r50_state_dict['conv_out.bias'])
    torch.testing.assert_close(model.backbone.layer4[0].se.fc[2].weight,
                               r50_state_dict['preact.layer4.0.se.fc.2.weight'])


def test_converts_fastpose_r18_and_reproduces_its_logits(tmp_path):
    sd = alphapose_fastpose_r18(seed=5)
    src, dst = tmp_path / 'fastpose_r18.pth', tmp_path / 'fastpose_r18_mmpose.pth'
    torch.save(sd, src)
    arch = convert_fastpose_checkpoint(str(src), str(dst))
    assert arch == dict(depth=18, num_keypoints=17, conv_dim=32, duc_channels=(256, 128))
    ckpt = torch.load(dst, map_location='cpu', weights_only=True)
    init_default_scope('mmpose')
    model = torch.nn.Module()
    model.backbone = MODELS.build(dict(type='FastPoseResNet', depth=18))
    model.neck = MODELS.build(dict(type='DUCNeck', in_channels=512, duc_channels=(256, 128)))
    model.head = MODELS.build(dict(type='SIKRHead', in_channels=32, num_joints=17))
    result = model.load_state_dict(ckpt['state_dict'], strict=True)
    assert not result.missing_keys and not result.unexpected_keys
    model.eval()
    x = torch.randn(2, 3, 128, 96, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        ours = model.head(model.neck(model.backbone(x)))
        ref = reference_forward_r18(sd, x)
    assert ours.shape == ref.shape == (2, 17, 32, 24)
    torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-4 * ref.abs().max().item())


def test_detects_halpe_and_wide_neck(tmp_path):
    sd = alphapose_fastpose_r50(num_joints=26, conv_dim=256, seed=3)
    src, dst = tmp_path / 'halpe.pth', tmp_path / 'halpe_mmpose.pth'
    torch.save(sd, src)
    arch = convert_fastpose_checkpoint(str(src), str(dst))
    assert arch == dict(depth=50, num_keypoints=26, conv_dim=256,
                        duc_channels=(1024, 1024))
    ckpt = torch.load(dst, map_location='cpu', weights_only=True)
    assert ckpt['meta']['dataset_meta']['num_keypoints'] == 26
    model = _model(num_joints=26, in_channels=256)
    model.neck = MODELS.build(dict(type='DUCNeck', conv_dim=256))
    assert not model.load_state_dict(ckpt['state_dict'], strict=True).missing_keys


def test_rejects_wrong_k(tmp_path, r50_state_dict, capsys):
    src = tmp_path / 'in.pth'
    torch.save(r50_state_dict, src)
    assert tool.main([str(src), str(tmp_path / 'o.pth'), '--num-keypoints', '26']) == 2
    assert 'conv_out has 17 keypoints but 26 were expected' in capsys.readouterr().err
    odd = dict(r50_state_dict)
    odd['conv_out.weight'] = torch.zeros(20, 128, 3, 3)
    odd['conv_out.bias'] = torch.zeros(20)
    torch.save(odd, src)
    assert tool.main([str(src), str(tmp_path / 'o.pth')]) == 2
    err = capsys.readouterr().err
    assert 'conv_out has 20 keypoints; expected one of 17 (coco)' in err
    assert str(src) in err
    assert not (tmp_path / 'o.pth').exists()


def test_rejects_missing_unexpected_and_misshapen_keys(tmp_path, r50_state_dict, capsys):
    bad = dict(r50_state_dict)
    del bad['preact.layer2.0.se.fc.0.bias']
    bad['preact.layer3.1.conv2_offset.weight'] = torch.zeros(18, 256, 3, 3)
    bad['duc1.bn.weight'] = torch.ones(512)
    src = tmp_path / 'bad.pth'
    torch.save(bad, src)
    assert tool.main([str(src), str(tmp_path / 'o.pth')]) == 2
    err = capsys.readouterr().err
    assert '3 problem(s)' in err
    assert "missing key 'preact.layer2.0.se.fc.0.bias'" in err
    assert "unexpected key 'preact.layer3.1.conv2_offset.weight'" in err
    assert "'duc1.bn.weight' has shape (512,), expected (1024,)" in err
    assert not (tmp_path / 'o.pth').exists()


def test_rejects_checkpoints_of_other_models(tmp_path, capsys):
    src = tmp_path / 'resnet.pth'
    # an mmpose heatmap model's checkpoint
    torch.save({'state_dict': {'backbone.conv1.weight': torch.zeros(64, 3, 7, 7),
                               'head.final_layer.weight': torch.zeros(17, 256, 1, 1)}}, src)
    assert tool.main([str(src), str(tmp_path / 'o.pth')]) == 2
    assert 'already an mmpose-style checkpoint' in capsys.readouterr().err
    # a plain classifier's state dict
    torch.save({'conv1.weight': torch.zeros(64, 3, 7, 7), 'fc.weight': torch.zeros(10, 512)}, src)
    assert tool.main([str(src), str(tmp_path / 'o.pth')]) == 2
    assert 'not an AlphaPose FastPose checkpoint' in capsys.readouterr().err
    assert tool.main([str(tmp_path / 'nope.pth'), str(tmp_path / 'o.pth')]) == 2
    assert 'no such file' in capsys.readouterr().err
    (tmp_path / 'junk.pth').write_text('not a checkpoint')
    assert tool.main([str(tmp_path / 'junk.pth'), str(tmp_path / 'o.pth')]) == 2
    err = capsys.readouterr().err
    assert 'junk.pth' in err and 'cannot read as a torch checkpoint' in err


def test_help_names_the_arguments(capsys):
    with pytest.raises(SystemExit) as exc:
        tool.main(['--help'])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert 'src' in out and 'dst' in out and '--num-keypoints' in out
