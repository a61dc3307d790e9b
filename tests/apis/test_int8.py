"""INT8 (ONNX Runtime static QDQ) back-end: calibration set, graphs, and poses against float32 torch."""
import os.path as osp

import numpy as np
import pytest

from helpers import ZOO_M_B
from lowlight_mm.testing.videos import ToyActor, render_toy_frames

ZOO_CONFIG, ZOO_CKPT = ZOO_M_B


@pytest.fixture(scope='module')
def toy():
    return render_toy_frames([ToyActor('drink', (0.3, 0.35)), ToyActor('jump', (0.7, 0.65))],
                             num_frames=3, seed=11)


def _boxes(toy):
    xywh = toy.boxes.transpose(1, 0, 2)
    xyxy = np.concatenate([xywh[..., :2], xywh[..., :2] + xywh[..., 2:]], -1)
    return [np.concatenate([b, np.full((len(b), 1), 0.9, np.float32)], 1) for b in xyxy]


def test_calibration_images_are_toy_people_day_and_night():
    from lowlight_mm.apis.calibration import CALIB_SEED, toy_calibration_images
    from lowlight_mm.datasets.toy import render_image
    assert CALIB_SEED != 0  # the val split is world 0: no evaluated image is calibrated on
    imgs = toy_calibration_images(4)
    assert len(imgs) == 4
    for i, (img, boxes) in enumerate(imgs):
        ref = render_image(CALIB_SEED, i)
        assert img.dtype == np.uint8 and img.shape == ref.image.shape
        assert len(boxes) == sum(bool(p.mask.any()) for p in ref.people)
        for b, p in zip(boxes, (p for p in ref.people if p.mask.any())):
            ys, xs = np.nonzero(p.mask)
            np.testing.assert_array_equal(b, [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        if i % 2:  # the night ISP darkens every second image
            assert img.mean() < 0.6 * ref.image.mean()
        else:
            np.testing.assert_array_equal(img, ref.image)
    with pytest.raises(ValueError):
        toy_calibration_images(0)


@pytest.fixture(scope='module')
def zoo_graphs(tmp_path_factory):
    """The zoo's M_b exported float32 and INT8 by the tool."""
    from helpers import load_tool
    d = tmp_path_factory.mktemp('int8')
    tool = load_tool('deployment/export_onnx.py')
    fp32, int8 = str(d / 'pose.onnx'), str(d / 'pose_int8.onnx')
    assert tool.main(['pose', ZOO_CONFIG, ZOO_CKPT, fp32]) == 0
    assert tool.main(['pose', ZOO_CONFIG, ZOO_CKPT, int8, '--int8', '--calib-images', '8']) == 0
    return fp32, int8


def test_the_int8_graph_is_quantised_and_the_float_one_is_not(zoo_graphs):
    import onnx
    from lowlight_mm.apis.backends import is_int8_graph
    fp32, int8 = zoo_graphs
    assert not is_int8_graph(fp32) and is_int8_graph(int8)
    ops = [n.op_type for n in onnx.load(int8).graph.node]
    convs = ops.count('Conv')
    # every convolution's weight is stored quantised (a DequantizeLinear feeds it)
    assert convs > 10 and ops.count('DequantizeLinear') >= 2 * convs
    assert osp.getsize(int8) < 0.5 * osp.getsize(fp32)  # INT8 weights: a quarter, plus scales


def test_int8_poses_stay_near_the_float_torch_path(zoo_graphs, toy):
    """The zoo model's keypoints under INT8 against torch float32 (mmpose's own arithmetic)."""
    from lowlight_mm.apis.inference import BatchTopdownPose
    _, int8 = zoo_graphs
    boxes = _boxes(toy)
    ref = BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, flip_test=False)(toy.frames, boxes)
    q = BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, flip_test=False, backend='onnxruntime-int8',
                         onnx_file=int8, threads=1)
    assert q.path == 'lean numpy, onnxruntime-int8, flip off'
    got = q(toy.frames, boxes)
    err = np.concatenate([np.linalg.norm(a.keypoints - b.keypoints, axis=-1).ravel()
                          for a, b in zip(got, ref)])
    conf = np.concatenate([b.keypoint_scores.ravel() for b in ref]) > 0.5
    size = float(np.median([b[:, 3] - b[:, 1] for b in boxes]))  # person height, px
    # confident joints move by a small part of the person's height; not all are equal
    assert conf.sum() > 10 and np.median(err[conf]) < 0.02 * size and err.max() > 0
    dscore = np.concatenate([np.abs(a.keypoint_scores - b.keypoint_scores).ravel()
                             for a, b in zip(got, ref)])
    assert np.median(dscore) < 0.05


def test_a_graph_of_the_other_kind_is_refused(zoo_graphs):
    from lowlight_mm.apis.inference import BatchTopdownPose
    from lowlight_mm.utils.cli import InputError
    fp32, int8 = zoo_graphs
    with pytest.raises(InputError, match='wants an INT8 graph'):
        BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, backend='onnxruntime-int8', onnx_file=fp32)
    with pytest.raises(InputError, match='this one is INT8'):
        BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, backend='onnxruntime', onnx_file=int8)


def test_int8_quantised_at_start_up_leaves_no_file(toy, tmp_path, monkeypatch):
    """Without onnx_file the detector is exported and quantised on toy images in a temp dir."""
    import tempfile
    from lowlight_mm.apis import lean
    from lowlight_mm.apis.inference import PersonDetector
    from toy_models import rtmdet_tiny_config, save_random_rtmdet_checkpoint
    ckpt = save_random_rtmdet_checkpoint(tmp_path / 'rtmdet.pth')
    work = tmp_path / 'tmp'
    work.mkdir()
    monkeypatch.setattr(tempfile, 'tempdir', str(work))
    monkeypatch.setattr(lean, 'CALIB_IMAGES', 2)
    calls = []
    real = lean.quantize_onnx
    monkeypatch.setattr(lean, 'quantize_onnx',
                        lambda src, dst, inputs: calls.append(len(inputs)) or real(src, dst, inputs))
    det = PersonDetector(rtmdet_tiny_config(), ckpt, score_thr=0.3, backend='onnxruntime-int8',
                         threads=1)
    assert det.path == 'lean numpy, onnxruntime-int8'
    assert calls == [lean.CALIB_IMAGES] and list(work.iterdir()) == []
    out = det(toy.frames[:1])
    assert out[0].ndim == 2 and out[0].shape[1] == 5


def test_int8_pose_quantised_at_start_up_equals_the_tools_graph(zoo_graphs, toy, monkeypatch):
    """Without onnx_file the pose network is quantised from the kernel-aligned float graph,
    as ``export_onnx.py --int8`` writes it: with the same 8 calibration images the poses
    equal those of the tool's graph, and the float graph handed to the quantiser carries
    the rewrite's SpaceToDepth stem."""
    import onnx
    from lowlight_mm.apis import lean
    from lowlight_mm.apis.inference import BatchTopdownPose
    _, int8 = zoo_graphs
    monkeypatch.setattr(lean, 'CALIB_IMAGES', 8)
    ops = []
    real = lean.quantize_onnx
    monkeypatch.setattr(lean, 'quantize_onnx', lambda src, dst, inputs: ops.extend(
        n.op_type for n in onnx.load(src).graph.node) or real(src, dst, inputs))
    boxes = _boxes(toy)
    start_up = BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, flip_test=False,
                                backend='onnxruntime-int8', threads=1)(toy.frames, boxes)
    tool = BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, flip_test=False, backend='onnxruntime-int8',
                            onnx_file=int8, threads=1)(toy.frames, boxes)
    assert 'SpaceToDepth' in ops
    for a, b in zip(start_up, tool):
        np.testing.assert_array_equal(a.keypoints, b.keypoints)
        np.testing.assert_array_equal(a.keypoint_scores, b.keypoint_scores)


# ---------------------------------------------------------------------------
# the float graph rewritten for ONNX Runtime's INT8 convolution kernel
# ---------------------------------------------------------------------------
def _ort(path, x):
    import onnxruntime as ort
    s = ort.InferenceSession(path, providers=['CPUExecutionProvider'])
    return s.run(None, {s.get_inputs()[0].name: x})


def test_se_as_convolutions_equals_the_se_layer():
    """conv_se's pooling + 1x1 convolutions against the model's own SELayer forward."""
    import torch
    from lowlight_mm.apis.int8_graph import conv_se
    from lowlight_mm.models.backbones import SELayer
    torch.manual_seed(0)
    se = SELayer(24).eval()
    block = torch.nn.Sequential(torch.nn.Conv2d(3, 24, 3), se).eval()
    x = torch.randn(2, 3, 20, 16)
    got = conv_se(block)
    assert not any(isinstance(m, SELayer) for m in got.modules())
    assert any(isinstance(m, SELayer) for m in block.modules())  # the original is kept
    with torch.no_grad():
        np.testing.assert_allclose(got(x).numpy(), block(x).numpy(), rtol=1e-5, atol=1e-6)


def test_the_int8_aligned_zoo_graph_has_the_float_outputs(zoo_graphs, toy, tmp_path):
    """M_b's float graph after kernel_aligned: every convolution fits MLAS's symmetric INT8
    kernel (input channels % 4, output channels % 8 and >= 16), and the logits on toy crops
    equal the exported graph's as ONNX Runtime runs it."""
    import onnx
    from onnx import numpy_helper
    from lowlight_mm.apis.inference import BatchTopdownPose
    from lowlight_mm.apis.int8_graph import kernel_aligned
    fp32, _ = zoo_graphs
    before = onnx.load(fp32)
    shapes = {i.name: i.dims for i in before.graph.initializer}
    misfits = [n.name for n in before.graph.node if n.op_type == 'Conv'
               and (shapes[n.input[1]][1] % 4 or shapes[n.input[1]][0] % 8
                    or shapes[n.input[1]][0] < 16)]
    assert len(misfits) == 6  # the stem, the first stage's four, the head
    out = str(tmp_path / 'aligned.onnx')
    info = kernel_aligned(fp32, out)
    assert info['space_to_depth'] and info['padded'] == 6
    after = onnx.load(out)
    assert after.graph.node[0].op_type == 'SpaceToDepth'
    ws = {i.name: numpy_helper.to_array(i) for i in after.graph.initializer}
    for n in after.graph.node:
        if n.op_type == 'Conv':
            co, ci = ws[n.input[1]].shape[:2]
            assert ci % 4 == 0 and co % 8 == 0 and co >= 16, n.name
    pose = BatchTopdownPose(ZOO_CONFIG, ZOO_CKPT, flip_test=False)
    x = pose._lean._normalise(pose._lean.crops(toy.frames[:2], _boxes(toy)[:2])[0])
    ref, got = _ort(fp32, x)[0], _ort(out, x)[0]
    assert got.shape == ref.shape == (4, 17, 32, 24)
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-4 * np.abs(ref).max())


def test_kernel_aligned_leaves_channels_it_cannot_carry(tmp_path):
    """A 12-channel output read by a concatenation or a depthwise convolution keeps its
    width (padding it would shift the concatenation's channels); a plain chain is padded;
    a stride-1 stem is not rewritten; the outputs stay the float graph's."""
    import onnx
    import torch
    from torch import nn
    from lowlight_mm.apis.backends import export_onnx
    from lowlight_mm.apis.int8_graph import kernel_aligned

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.stem = nn.Conv2d(3, 12, 3, 1, 1)
            self.a = nn.Conv2d(12, 12, 3, 1, 1)      # -> concatenated
            self.b = nn.Conv2d(12, 12, 3, 1, 1)      # -> depthwise
            self.dw = nn.Conv2d(12, 12, 3, 1, 1, groups=12)
            self.c = nn.Conv2d(12, 10, 1)            # plain chains to the outputs
            self.d = nn.Conv2d(12 * 3, 8, 1)

        def forward(self, x):
            s = torch.relu(self.stem(x))
            c = torch.relu(self.c(s))
            return self.d(torch.cat([self.a(s), s, self.dw(self.b(s))], 1)), c

    torch.manual_seed(0)
    x = np.random.default_rng(1).standard_normal((2, 3, 16, 12)).astype(np.float32)
    src = export_onnx(Net().eval(), x, str(tmp_path / 'net.onnx'), ['y', 'c'])
    out = str(tmp_path / 'aligned.onnx')
    info = kernel_aligned(src, out)
    assert not info['space_to_depth']
    g = onnx.load(out).graph
    shapes = {i.name: list(i.dims) for i in g.initializer}
    outs = {n.input[1].split('.')[0]: shapes[n.input[1]][0] for n in g.node
            if n.op_type == 'Conv'}  # by weight name ('stem.weight', ...)
    # the stem feeds the concatenation itself: kept; a, b likewise (concat, depthwise)
    assert outs['stem'] == 12 and outs['a'] == 12 and outs['b'] == 12
    # plain chains to the outputs are padded (10 -> 16, 8 -> 16) and sliced back there
    assert outs['c'] == 16 and outs['d'] == 16 and info['padded'] == 2
    for r, o in zip(_ort(src, x), _ort(out, x)):
        assert r.shape == o.shape
        np.testing.assert_allclose(o, r, rtol=1e-5, atol=1e-5)
