"""The numpy box decoding and NMS of the lean detector against mmdet's and mmcv's own.

Expected values come from the peer libraries: ``mmcv.ops.nms`` /
``batched_nms`` for the NMS, and ``mmdet.apis.inference_detector`` (mmdet's
pipeline and ``predict_by_feat``) for whole detections.
"""
import numpy as np
import pytest

from lowlight_mm.testing.videos import ToyActor, render_toy_frames
from toy_models import rtmdet_tiny_config, save_random_rtmdet_checkpoint


@pytest.fixture(scope='module')
def frames():
    toy = render_toy_frames([ToyActor('drink', (0.25, 0.3)), ToyActor('jump', (0.75, 0.7))],
                            num_frames=2, seed=5, img_shape=(240, 320))
    dark = [np.clip(f.astype(np.float32) * 0.3 + np.random.default_rng(i).normal(0, 6, f.shape),
                    0, 255).astype(np.uint8) for i, f in enumerate(toy.frames)]
    return list(toy.frames) + dark


def _random_boxes(rng, n, clusters=6):
    centres = rng.uniform(20, 300, (clusters, 2))
    c = centres[rng.integers(0, clusters, n)] + rng.normal(0, 6, (n, 2))
    wh = rng.uniform(10, 60, (n, 2))
    return np.concatenate([c - wh / 2, c + wh / 2], 1).astype(np.float32)


@pytest.mark.parametrize('kernel', ['numpy', 'auto'])
@pytest.mark.parametrize('offset', [0, 1])
def test_nms_keeps_what_mmcv_keeps(offset, kernel):
    import torch
    from mmcv.ops import nms as mmcv_nms
    from lowlight_mm.apis.lean import nms
    rng = np.random.default_rng(offset)
    for n in (1, 7, 100, 300, 1200):  # numpy: a matrix up to 128 boxes; 'auto': mmcv from 256
        boxes = _random_boxes(rng, n)
        scores = rng.uniform(0, 1, n).astype(np.float32)
        scores[: n // 3] = 0.5  # ties, ordered as torch orders them
        _, ref = mmcv_nms(torch.from_numpy(boxes), torch.from_numpy(scores), 0.5, offset=offset)
        got = nms(boxes, scores, 0.5, offset=offset, kernel=kernel)
        np.testing.assert_array_equal(got, ref.numpy())
        assert 0 < len(got) < n or n == 1


def test_batched_nms_keeps_what_mmcv_keeps():
    import torch
    from mmcv.ops import batched_nms as mmcv_batched
    from lowlight_mm.apis.lean import batched_nms
    rng = np.random.default_rng(3)
    boxes = _random_boxes(rng, 400)
    scores = rng.uniform(0, 1, 400).astype(np.float32)
    labels = rng.integers(0, 3, 400)
    _, ref = mmcv_batched(torch.from_numpy(boxes), torch.from_numpy(scores),
                          torch.from_numpy(labels), dict(type='nms', iou_threshold=0.6))
    got = batched_nms(boxes, scores, labels, 0.6, kernel='numpy')
    np.testing.assert_array_equal(got, ref.numpy())
    assert len(np.unique(labels[got])) == 3


def _nano_config():
    import os.path as osp
    import mmpose
    from mmengine.config import Config
    cfg = Config.fromfile(osp.join(osp.dirname(mmpose.__file__), '.mim', 'demo',
                                   'mmdetection_cfg', 'rtmdet_nano_320-8xb32_coco-person.py'))
    cfg.model.backbone.init_cfg = None
    return cfg


def _biased(model, person_logit=3.0, box_side=2.0):
    import torch
    with torch.no_grad():
        for conv in model.bbox_head.rtm_cls:
            conv.bias[0] = person_logit
        for conv in model.bbox_head.rtm_reg:
            conv.bias.fill_(box_side)
    return model


# test_cfg overrides: mmdet's defaults (score 0.001, nms_pre 30000, 300 boxes: the
# split-NMS branch with its thousands of candidates), the online caps of
# bench_stream.py, and a high threshold that leaves few boxes
CASES = {
    'tiny-default': ('tiny', {}),
    'tiny-online-caps': ('tiny', dict(score_thr=0.3, nms_pre=30, max_per_img=20)),
    'tiny-high-thr': ('tiny', dict(score_thr=0.9, max_per_img=5)),
    'nano-default': ('nano', {}),
}


@pytest.mark.parametrize('case', list(CASES))
def test_numpy_decoding_equals_inference_detector(case, frames, tmp_path):
    import torch
    from mmdet.apis import inference_detector, init_detector
    from lowlight_mm.apis.lean import LeanDetector
    arch, test_cfg = CASES[case]
    if arch == 'tiny':
        cfg = rtmdet_tiny_config()
        ckpt = save_random_rtmdet_checkpoint(tmp_path / 'rtmdet.pth')
        model = init_detector(cfg, None, device='cpu')
        model.load_state_dict(torch.load(ckpt)['state_dict'])
    else:
        cfg = _nano_config()
        torch.manual_seed(1)
        model = _biased(init_detector(cfg, None, device='cpu'), person_logit=1.5)
    model.cfg.model.test_cfg.update(test_cfg)
    model.bbox_head.test_cfg.update(test_cfg)
    model.eval()
    lean = LeanDetector(model)
    assert lean.decoding == 'numpy'
    total = 0
    # one lit and one dark frame; mmdet's own default-cfg run is slow (thousands of boxes)
    for img in (frames[2:3] if case == 'tiny-default' else frames[1:3]):
        boxes, scores, labels = lean([img])[0]
        ref = inference_detector(model, img).pred_instances.cpu().numpy()
        assert boxes.shape == ref.bboxes.shape, (len(boxes), len(ref.bboxes))
        np.testing.assert_array_equal(labels, ref.labels)
        np.testing.assert_allclose(scores, ref.scores, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(boxes, ref.bboxes, rtol=1e-5, atol=1e-3)
        total += len(boxes)
    assert total > 0
    # the torch decoding (the head's own predict_by_feat on the same outputs) agrees too
    first = lean([frames[0]])[0]
    lean.decoder = None
    assert lean.decoding == 'torch'
    for a, b in zip(lean([frames[0]])[0], first):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-3)


def test_heads_it_does_not_reproduce_are_named():
    """YOLOX decodes with its own predict_by_feat: the lean detector keeps torch decoding."""
    from mmdet.apis import init_detector
    from mmengine.config import Config
    from lowlight_mm.apis.inference import resolve_config
    from lowlight_mm.apis.lean import numpy_decode_support
    cfg = Config.fromfile(resolve_config('mmdet::yolox/yolox_tiny_8xb8-300e_coco.py'))
    cfg.model.backbone.init_cfg = None
    model = init_detector(cfg, None, device='cpu').eval()
    assert numpy_decode_support(model.bbox_head) == 'YOLOXHead overrides predict_by_feat'
    tiny = init_detector(rtmdet_tiny_config(), None, device='cpu')
    assert numpy_decode_support(tiny.bbox_head) is None
    tiny.bbox_head.test_cfg.nms = dict(type='soft_nms', iou_threshold=0.5)
    assert 'not plain nms' in numpy_decode_support(tiny.bbox_head)
