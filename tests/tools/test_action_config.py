"""The action side runs through the same tools/train.py and tools/test.py."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest

from helpers import ROOT, cfg_options, load_tool
from lowlight_mm.datasets.toy_actions import ACTIONS, make_annotations, make_clip

CONFIG = osp.join(ROOT, 'configs/action/stgcn_toy5-keypoint-2d.py')


def test_toy_clips_are_valid_mmaction_annotations():
    anns = make_annotations(2, 1, seed=0, num_frames=20)
    assert len(anns['split']['toy_train']) == 2 * len(ACTIONS)
    assert not set(anns['split']['toy_train']) & set(anns['split']['toy_val'])
    for a in anns['annotations']:
        assert a['keypoint'].shape == (1, 20, 17, 2) and a['keypoint'].dtype == np.float32
        assert a['keypoint_score'].shape == (1, 20, 17)
        assert ((a['keypoint_score'] > 0) & (a['keypoint_score'] <= 1)).all()
        h, w = a['img_shape']
        assert (a['keypoint'][..., 0] > -0.2 * w).all() and (a['keypoint'][..., 0] < 1.2 * w).all()
    # Deterministic per (seed, index); the classes really move differently.
    assert np.array_equal(make_clip(0, 3, 1)['keypoint'], make_clip(0, 3, 1)['keypoint'])
    sit, stand = make_clip(0, 0, 3)['keypoint'][0], make_clip(0, 0, 4)['keypoint'][0]
    assert sit[-1, 11, 1] > sit[0, 11, 1] + 10   # the hip drops when sitting down
    assert stand[-1, 11, 1] < stand[0, 11, 1] - 10


def _top1(preds):
    """Top-1 accuracy of dumped predictions, from their scores and labels."""
    hits = [int(np.argmax(p['pred_score'])) == int(p['gt_label']) for p in preds]
    return float(np.mean(hits))


@pytest.mark.slow
def test_stgcn_toy_config_trains_and_tests(tmp_path):
    """A briefly trained ST-GCN beats both chance and its own untrained self on held-out clips."""
    import torch
    from mmaction.registry import MODELS
    from mmengine.config import Config

    tool = load_tool('dataset_converters/make_toy_actions.py')
    ann = tmp_path / 'toy_actions.pkl'
    num_train, num_val = 12, 6  # per class; the val clips are other draws, never trained on
    assert tool.main(['--out', str(ann), '--num-train', str(num_train),
                      '--num-val', str(num_val), '--num-frames', '24']) == 0
    data = pickle.load(open(ann, 'rb'))
    assert len(data['annotations']) == 5 * (num_train + num_val)
    assert not set(data['split']['toy_train']) & set(data['split']['toy_val'])
    epochs = 16
    # 24-frame, one-person clips and a learning rate for batches of 8 (the config's
    # 0.1 is for 8x16 clips and diverges here); the model and pipeline are the config's.
    opts = ['--cfg-options', f'train_dataloader.dataset.dataset.ann_file={ann}',
            f'val_dataloader.dataset.ann_file={ann}', f'test_dataloader.dataset.ann_file={ann}',
            'train_dataloader.dataset.dataset.pipeline.2.clip_len=24',
            'train_dataloader.dataset.dataset.pipeline.4.num_person=1',
            'val_dataloader.dataset.pipeline.2.clip_len=24',
            'val_dataloader.dataset.pipeline.4.num_person=1',
            'test_dataloader.dataset.pipeline.2.clip_len=24',
            'test_dataloader.dataset.pipeline.4.num_person=1',
            'optim_wrapper.optimizer.lr=0.05',
            f'train_cfg.max_epochs={epochs}', f'train_cfg.val_begin={epochs}',
            f'train_cfg.val_interval={epochs}', f'param_scheduler.0.T_max={epochs}',
            f'default_hooks.checkpoint.interval={epochs}',
            'train_dataloader.batch_size=8', 'train_dataloader.dataset.times=1']
    # The demo's quarter-width ST-GCN (stgcn_toy5-lit-keypoint-2d.py): the subject
    # is the config's data, pipeline and head through the tools, not the width.
    small = {'model.backbone.base_channels': 16, 'model.backbone.num_stages': 6,
             'model.backbone.inflate_stages': [3, 5], 'model.backbone.down_stages': [3, 5],
             'model.cls_head.in_channels': 64}
    opts += cfg_options(small)
    train, test = load_tool('train.py'), load_tool('test.py')
    work = tmp_path / 'work'
    assert train.main([CONFIG, '--work-dir', str(work)] + opts) == 0

    # The untrained reference: the same model with its initial weights (seeded as training).
    torch.manual_seed(0)
    cfg = Config.fromfile(CONFIG)
    cfg.merge_from_dict(small)
    model = MODELS.build(cfg.model)
    model.init_weights()
    untrained_ckpt = tmp_path / 'untrained.pth'
    torch.save({'state_dict': model.state_dict(), 'meta': {}}, untrained_ckpt)

    top1 = {}
    for name, ckpt in (('trained', work / f'epoch_{epochs}.pth'), ('untrained', untrained_ckpt)):
        out, dump = tmp_path / f'{name}.json', tmp_path / f'{name}.pkl'
        assert test.main([CONFIG, str(ckpt), '--work-dir', str(tmp_path / f'test_{name}'),
                          '--out', str(out), '--dump', str(dump)] + opts) == 0
        preds = pickle.load(open(dump, 'rb'))
        assert len(preds) == 5 * num_val and preds[0]['pred_score'].shape == (5,)
        top1[name] = _top1(preds)
        # The tool's metric is the same top-1 as the one computed here from the dump.
        assert json.load(open(out))['acc/top1'] == pytest.approx(top1[name])
    chance = 1 / len(ACTIONS)
    # Seen on CPU: 0.97 trained (0.73 at full width), 0.20 untrained (one class
    # for every clip).
    assert top1['trained'] >= chance + 0.3, top1
    assert top1['trained'] >= top1['untrained'] + 0.25, top1
