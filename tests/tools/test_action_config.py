"""The action side runs through the same tools/train.py and tools/test.py."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest

from helpers import ROOT, load_tool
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


@pytest.mark.slow
def test_stgcn_toy_config_trains_and_tests(tmp_path):
    tool = load_tool('dataset_converters/make_toy_actions.py')
    ann = tmp_path / 'toy_actions.pkl'
    assert tool.main(['--out', str(ann), '--num-train', '2', '--num-val', '1',
                      '--num-frames', '24']) == 0
    assert len(pickle.load(open(ann, 'rb'))['annotations']) == 15
    opts = ['--cfg-options', f'train_dataloader.dataset.dataset.ann_file={ann}',
            f'val_dataloader.dataset.ann_file={ann}', f'test_dataloader.dataset.ann_file={ann}',
            'train_cfg.max_epochs=1', 'train_cfg.val_begin=1', 'train_cfg.val_interval=1',
            'train_dataloader.batch_size=5', 'train_dataloader.dataset.times=1']
    train, test = load_tool('train.py'), load_tool('test.py')
    work = tmp_path / 'work'
    assert train.main([CONFIG, '--work-dir', str(work)] + opts) == 0
    out = tmp_path / 'metrics.json'
    assert test.main([CONFIG, str(work / 'epoch_1.pth'), '--work-dir', str(work),
                      '--out', str(out), '--dump', str(tmp_path / 'preds.pkl')] + opts) == 0
    metrics = json.load(open(out))
    assert 0 <= metrics['acc/top1'] <= 1 and 'acc/mean1' in metrics
    preds = pickle.load(open(tmp_path / 'preds.pkl', 'rb'))
    assert len(preds) == 5 and preds[0]['pred_score'].shape == (5,)
