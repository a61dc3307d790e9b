"""The lean numpy path and the ONNX Runtime back-end against mmpose's and mmdet's own pipelines."""
import sys

import numpy as np
import pytest

from lowlight_mm.testing.videos import ToyActor, render_toy_frames
from toy_models import TOY_POSE_CONFIG, rtmdet_tiny_config, save_random_rtmdet_checkpoint

TOL_PX = 0.05  # the bar: keypoints within 0.05 px of the reference path


@pytest.fixture(scope='module')
def toy():
    return render_toy_frames([ToyActor('drink', (0.25, 0.3)), ToyActor('jump', (0.75, 0.7))],
                             num_frames=3, seed=3)


@pytest.fixture(scope='module')
def pose_model():
    """The toy SIKR model with a sharpened random head: varied, peaked heatmaps to decode.

    At mmpose's init (std 0.001) every logit is near 0 and every keypoint sits at
    the crop centre, which would leave the soft-argmax untested.
    """
    import torch
    import lowlight_mm  # noqa: F401
    from mmpose.apis import init_model
    torch.manual_seed(0)
    model = init_model(TOY_POSE_CONFIG, None, device='cpu')
    with torch.no_grad():
        model.head.final_layer.weight.mul_(3000)
    return model.eval()


def _boxes(toy):
    xywh = toy.boxes.transpose(1, 0, 2)
    xyxy = np.concatenate([xywh[..., :2], xywh[..., :2] + xywh[..., 2:]], -1)
    return [np.concatenate([b, np.full((len(b), 1), 0.9, np.float32)], 1) for b in xyxy]


@pytest.mark.parametrize('flip', [False, True])
def test_lean_pose_equals_the_mmpose_pipeline(pose_model, toy, flip):
    from mmpose.apis import inference_topdown
    from lowlight_mm.apis.inference import BatchTopdownPose
    lean = BatchTopdownPose(pose_model, flip_test=flip, batch_size=3)
    assert lean.lean and lean.path == f'lean numpy, torch, flip {"on" if flip else "off"}'
    boxes = _boxes(toy)
    preds = lean(toy.frames, boxes)
    spread = []
    for img, b, p in zip(toy.frames, boxes, preds):
        ref = inference_topdown(pose_model, img, b[:, :4], bbox_format='xyxy')
        kp = np.concatenate([r.pred_instances.keypoints for r in ref])
        sc = np.concatenate([r.pred_instances.keypoint_scores for r in ref])
        assert np.abs(p.keypoints - kp).max() < TOL_PX
        np.testing.assert_allclose(p.keypoint_scores, sc, atol=1e-5)
        spread.append(kp.std(1).mean())
    assert min(spread) > 1.0  # the joints are spread out, not all at the crop centre


def test_flip_test_changes_the_poses(pose_model, toy):
    from lowlight_mm.apis.inference import BatchTopdownPose
    boxes = _boxes(toy)
    on = BatchTopdownPose(pose_model, flip_test=True)(toy.frames, boxes)[0].keypoints
    off = BatchTopdownPose(pose_model, flip_test=False)(toy.frames, boxes)[0].keypoints
    assert np.abs(on - off).max() > 1.0  # so the equality above holds for each on its own


def test_onnxruntime_pose_equals_torch(pose_model, toy, tmp_path, monkeypatch):
    import tempfile
    from lowlight_mm.apis.inference import BatchTopdownPose
    boxes = _boxes(toy)
    torch_p = BatchTopdownPose(pose_model, flip_test=False)(toy.frames, boxes)
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    ort = BatchTopdownPose(pose_model, flip_test=False, backend='onnxruntime', threads=1)
    assert ort.path == 'lean numpy, onnxruntime, flip off'
    # the exported graph is gone once the session holds it (a killed run leaks nothing),
    # and the session still runs without it
    assert list(tmp_path.iterdir()) == []
    for a, b in zip(ort(toy.frames, boxes), torch_p):
        assert np.abs(a.keypoints - b.keypoints).max() < TOL_PX
        np.testing.assert_allclose(a.keypoint_scores, b.keypoint_scores, atol=1e-4)


def test_export_tool_writes_graphs_the_backend_loads(pose_model, toy, tmp_path, capsys):
    """tools/deployment/export_onnx.py: the file it writes gives the torch path's poses."""
    import torch
    from helpers import load_tool
    from lowlight_mm.apis.inference import BatchTopdownPose
    ckpt = tmp_path / 'pose.pth'
    torch.save({'state_dict': pose_model.state_dict(),
                'meta': {'dataset_meta': pose_model.dataset_meta}}, str(ckpt))
    out = tmp_path / 'pose.onnx'
    tool = load_tool('deployment/export_onnx.py')
    assert tool.main(['pose', TOY_POSE_CONFIG, str(ckpt), str(out)]) == 0
    assert 'max |onnxruntime - torch|' in capsys.readouterr().out
    boxes = _boxes(toy)
    ort = BatchTopdownPose(TOY_POSE_CONFIG, str(ckpt), flip_test=False, backend='onnxruntime',
                           onnx_file=str(out))
    ref = BatchTopdownPose(pose_model, flip_test=False)(toy.frames, boxes)
    for a, b in zip(ort(toy.frames, boxes), ref):
        assert np.abs(a.keypoints - b.keypoints).max() < TOL_PX
    assert tool.main(['pose', TOY_POSE_CONFIG, str(tmp_path / 'none.pth'), str(out)]) == 2
    assert 'none.pth' in capsys.readouterr().err


def test_onnxruntime_detector_equals_mmdet(toy, tmp_path):
    from mmdet.apis import inference_detector
    from lowlight_mm.apis.inference import PersonDetector
    ckpt = save_random_rtmdet_checkpoint(tmp_path / 'rtmdet.pth')
    cfg = rtmdet_tiny_config()
    cfg.model.test_cfg.max_per_img = 10
    ort = PersonDetector(cfg, ckpt, score_thr=0.3, backend='onnxruntime', threads=1)
    assert ort.path == 'lean numpy, onnxruntime'
    got = ort(toy.frames)
    total = 0
    for img, boxes in zip(toy.frames, got):
        inst = inference_detector(ort.model, img).pred_instances.cpu().numpy()
        keep = (inst.labels == 0) & (inst.scores >= 0.3)
        ref = np.concatenate([inst.bboxes[keep], inst.scores[keep, None]], 1)
        ref = ref[np.argsort(-ref[:, 4], kind='stable')]
        assert boxes.shape == ref.shape
        np.testing.assert_allclose(boxes, ref, rtol=1e-4, atol=1e-2)
        total += len(boxes)
    assert total > 0


def test_the_lean_path_names_what_it_cannot_run(toy):
    import lowlight_mm  # noqa: F401
    from mmpose.apis import init_model
    from helpers import ROOT
    from lowlight_mm.apis.inference import BatchTopdownPose
    from lowlight_mm.utils.cli import InputError
    heatmap = init_model(f'{ROOT}/configs/pose/td-hm_res18_toy-128x96.py', None, device='cpu')
    fallback = BatchTopdownPose(heatmap)
    assert not fallback.lean and fallback.path.startswith('mmpose pipeline')
    with pytest.raises(InputError, match='its head is HeatmapHead'):
        BatchTopdownPose(heatmap, lean=True)
    with pytest.raises(InputError, match='its head is HeatmapHead'):
        BatchTopdownPose(heatmap, backend='onnxruntime')
    with pytest.raises(ValueError, match='backend must be one of'):
        BatchTopdownPose(heatmap, backend='tensorrt')


def test_a_missing_onnxruntime_is_one_line(monkeypatch, tmp_path):
    from lowlight_mm.apis.backends import OnnxNet
    from lowlight_mm.utils.cli import InputError
    monkeypatch.setitem(sys.modules, 'onnxruntime', None)  # import now raises ImportError
    with pytest.raises(InputError, match="needs the onnxruntime package"):
        OnnxNet(str(tmp_path / 'x.onnx'))


def test_onnxruntime_threads_do_not_spin_between_runs(pose_model, tmp_path):
    """Idle pool threads would spin between runs and take the cores torch needs next:
    they may spin within a run (between its operators) but stop when it returns."""
    import time

    import onnxruntime as ort
    from lowlight_mm.apis.backends import OnnxNet
    from lowlight_mm.apis.lean import PoseNetwork
    from lowlight_mm.apis.backends import export_onnx
    path = export_onnx(PoseNetwork(pose_model), np.zeros((1, 3, 128, 96), np.float32),
                       str(tmp_path / 'p.onnx'), ['logits'])
    x = np.zeros((2, 3, 128, 96), np.float32)

    def cpu_ms_idle_after_a_run(run):
        for _ in range(3):
            run()
        worst = 0.0
        for _ in range(3):
            run()
            c0 = time.process_time()
            time.sleep(0.1)  # the process idle: only spinning pool threads use the CPU
            worst = max(worst, (time.process_time() - c0) * 1e3)
        return worst

    for spin in (True, False):
        net = OnnxNet(path, threads=2, spin=spin)
        opts = net.session.get_session_options()
        assert opts.intra_op_num_threads == 2
        assert opts.get_session_config_entry('session.intra_op.allow_spinning') == \
            ('1' if spin else '0')
        assert cpu_ms_idle_after_a_run(lambda: net(x)) < 5, spin
    # the check can fail: ONNX Runtime's own default (spinning, no stop) spins after a run
    opts = ort.SessionOptions()
    opts.intra_op_num_threads, opts.inter_op_num_threads = 2, 1
    raw = ort.InferenceSession(path, opts, providers=['CPUExecutionProvider'])
    assert cpu_ms_idle_after_a_run(lambda: raw.run(None, {'input': x})) > 10


def test_the_lean_detector_reproduces_one_resize_then_one_pad():
    from types import SimpleNamespace

    from mmengine.config import Config
    from lowlight_mm.apis.lean import _det_steps, lean_detector_support

    def model(*kinds):
        pipe = [dict(type='LoadImageFromFile')] + [dict(type=k, size=(32, 32)) for k in kinds] \
            + [dict(type='PackDetInputs')]
        return SimpleNamespace(cfg=Config(dict(test_dataloader=dict(dataset=dict(pipeline=pipe)))))
    resize, pad = _det_steps(model('mmdet.Resize', 'Pad'))
    assert resize['type'] == 'mmdet.Resize' and pad['type'] == 'Pad'
    assert _det_steps(model('Resize')) == (dict(type='Resize', size=(32, 32)), None)
    assert "one Resize then one Pad, its test pipeline has ['LoadImageFromFile', 'Pad', " \
        "'Resize'" in lean_detector_support(model('Pad', 'Resize'))
    assert 'one Resize then one Pad' in lean_detector_support(model('Resize', 'Resize', 'Pad'))
    assert 'its test pipeline has RandomFlip' in lean_detector_support(model('Resize',
                                                                             'RandomFlip'))
