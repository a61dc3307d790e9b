"""ClassSubsetGCNHead: the NTU-60 ST-GCN answering among the ARID-5 classes."""
import os.path as osp

import numpy as np
import pytest
import torch

import lowlight_mm  # noqa: F401
from helpers import ROOT
from lowlight_mm.datasets.arid import ARID5_NTU60

CONFIG = osp.join(ROOT, 'configs/action/stgcn_ntu60-xsub-keypoint-2d_arid5.py')


def _models():
    from mmengine.config import Config
    from mmengine.registry import DefaultScope
    from mmaction.registry import MODELS
    cfg = Config.fromfile(CONFIG)
    full_cfg = cfg.model.copy()
    full_cfg['cls_head'] = dict(type='GCNHead', num_classes=60, in_channels=256)
    with DefaultScope.overwrite_default_scope('mmaction'):
        torch.manual_seed(0)
        full = MODELS.build(full_cfg)
        full.init_weights()
        with torch.no_grad():  # random, not tiny, logits: the argmax must matter
            full.cls_head.fc.weight.normal_(0, 3.0)
            full.cls_head.fc.bias.zero_()
        sub = MODELS.build(cfg.model)
    # The published 60-way weights load into the subset head as they are.
    missing, unexpected = sub.load_state_dict(full.state_dict(), strict=True)
    assert not missing and not unexpected
    return full.eval(), sub.eval()


@pytest.mark.parametrize('num_clips', [1, 3])
def test_subset_prediction_is_argmax_of_the_five_full_logits(num_clips):
    from mmaction.structures import ActionDataSample
    full, sub = _models()
    n = 8
    g = torch.Generator().manual_seed(1)
    # A per-clip offset and scale: pooled features of pure noise look alike.
    inputs = (torch.randn(n, num_clips, 2, 20, 17, 3, generator=g)
              * 4 * torch.rand(n, num_clips, 1, 1, 1, 3, generator=g)
              + 4 * torch.randn(n, num_clips, 1, 1, 17, 3, generator=g))
    samples = [ActionDataSample().set_gt_label(0) for _ in range(n)]
    with torch.no_grad():
        out = sub.predict(inputs, samples)
        feats = full.extract_feat(inputs)[0]
        logits = full.cls_head(feats).numpy()        # (n * num_clips, 60)
    assert logits.shape == (n * num_clips, 60)
    five = logits[:, list(ARID5_NTU60)].reshape(n, num_clips, 5)
    # Independent: softmax over the five per clip, then the clip mean ('prob').
    e = np.exp(five - five.max(-1, keepdims=True))
    expect_score = (e / e.sum(-1, keepdims=True)).mean(1)
    pred = np.array([int(s.pred_label.item()) for s in out])
    score = np.stack([s.pred_score.numpy() for s in out])
    np.testing.assert_allclose(score, expect_score, rtol=1e-5, atol=1e-6)
    assert (pred == expect_score.argmax(1)).all()
    if num_clips == 1:
        assert (pred == five[:, 0].argmax(-1)).all()
    # Output j is NTU-60 class ARID5_NTU60[j]: the score check above tells
    # orders apart, as long as the five scores differ.
    assert (np.ptp(expect_score, axis=1) > 1e-3).all()


def test_subset_head_rejects_bad_subsets():
    from mmengine.registry import DefaultScope
    from lowlight_mm.action.heads import ClassSubsetGCNHead
    for bad in ([], [0, 0], [60], [-1]):
        with pytest.raises(ValueError, match='class_subset'):
            ClassSubsetGCNHead(bad, num_classes=60, in_channels=8)
    with DefaultScope.overwrite_default_scope('mmaction'):  # its loss is mmaction's
        head = ClassSubsetGCNHead([3, 1], num_classes=5, in_channels=8)
    assert head.num_classes == 2 and head.fc.out_features == 5
    assert 'class_subset' not in head.state_dict()  # the checkpoint's keys stay the same


def test_config_is_mmactions_test_pipeline_plus_the_filter():
    import mmaction
    from mmengine.config import Config
    cfg = Config.fromfile(CONFIG)
    base = Config.fromfile(osp.join(
        osp.dirname(mmaction.__file__), '.mim', 'configs', 'skeleton', 'stgcn',
        'stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py'))
    ours = [dict(t) for t in cfg.test_dataloader.dataset.pipeline]
    theirs = [dict(t) for t in base.test_pipeline]
    gen = [t['type'] for t in ours].index('GenSkeFeat')
    assert ours[gen - 1]['type'] == 'KeypointScoreFilter'
    del ours[gen - 1]
    assert ours[-1].pop('meta_keys')[0] == 'frame_dir'  # the clip id in every prediction
    assert ours == theirs
    assert cfg.load_from.endswith('stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d_'
                                  '20221129-484a394a.pth')
    assert tuple(cfg.model.cls_head.class_subset) == (0, 26, 5, 7, 8)
    assert tuple(cfg.test_dataloader.dataset.metainfo['classes']) == (
        'drink', 'jump', 'pickup', 'sit down', 'stand up')
