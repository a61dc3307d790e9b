"""The ARID-5 config through tools/test.py and threshold_sweep.py, random ST-GCN weights."""
import json
import os.path as osp
import pickle

import numpy as np
import pytest
import torch

from helpers import ROOT, load_tool
from lowlight_mm.datasets.toy_actions import make_annotations

CONFIG = osp.join(ROOT, 'configs/action/stgcn_ntu60-xsub-keypoint-2d_arid5.py')
FAST = ['test_dataloader.num_workers=0', 'test_dataloader.persistent_workers=False',
        'test_dataloader.dataset.pipeline.3.num_clips=1']


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    """Toy clips in ARID-5 order (val1, test1) and a random 60-way NTU ST-GCN checkpoint."""
    from mmengine.config import Config
    from mmengine.registry import DefaultScope
    from mmaction.registry import MODELS
    root = tmp_path_factory.mktemp('arid5')
    anns = make_annotations(1, 2, seed=3, num_frames=20)
    anns['split'] = dict(val1=anns['split']['toy_train'], test1=anns['split']['toy_val'])
    ann = root / 'toy.pkl'
    with open(ann, 'wb') as f:
        pickle.dump(anns, f)
    cfg = Config.fromfile(CONFIG)
    full = cfg.model.copy()
    full['cls_head'] = dict(type='GCNHead', num_classes=60, in_channels=256)
    with DefaultScope.overwrite_default_scope('mmaction'):
        torch.manual_seed(0)
        model = MODELS.build(full)
        model.init_weights()
    ckpt = root / 'stgcn_random.pth'
    torch.save(dict(state_dict=model.state_dict()), ckpt)
    return root, str(ann), str(ckpt)


def _test(world, name, *opts):
    root, ann, ckpt = world
    work, out, dump = root / name, root / f'{name}.json', root / f'{name}.pkl'
    assert load_tool('test.py').main(
        [CONFIG, ckpt, '--work-dir', str(work), '--out', str(out), '--dump', str(dump),
         '--cfg-options', f'test_dataloader.dataset.ann_file={ann}', *FAST, *opts]) == 0
    with open(dump, 'rb') as f:
        return json.load(open(out)), pickle.load(f), work


@pytest.mark.slow
def test_one_test_run_reports_everything(world, tmp_path):
    metrics, preds, work = _test(world, 'fixed', 'test_dataloader.dataset.pipeline.1.threshold=0.5')
    assert len(preds) == 10 and preds[0]['pred_score'].shape == (5,)
    labels = np.array([int(p['gt_label']) for p in preds])
    pred = np.array([int(p['pred_score'].argmax()) for p in preds])
    assert [p['frame_dir'] for p in preds][:2] == ['toy_drink_00005', 'toy_jump_00006']
    assert all(p['keypoint_threshold'] == 0.5 for p in preds)
    assert metrics['acc/top1'] == pytest.approx(np.mean(pred == labels))
    cm = np.zeros((5, 5), int)
    np.add.at(cm, (labels, pred), 1)
    assert metrics['acc/confusion'] == cm.tolist()
    assert metrics['acc/class/sit_down'] == pytest.approx(cm[3, 3] / cm[3].sum())
    assert metrics['acc/classes'] == ['drink', 'jump', 'pickup', 'sit down', 'stand up']
    assert (work / 'confusion_test.png').is_file()

    # The threshold from a fit_threshold.py JSON, through --cfg-options.
    from lowlight_mm.thresholds import ThresholdResult, save_thresholds
    thr = tmp_path / 'thr.json'
    save_thresholds(str(thr), dict(otsu=ThresholdResult(0.61, 'otsu', {}, None, True, 1,
                                                         True)))
    key = 'test_dataloader.dataset.pipeline.1.threshold'
    _, preds2, _ = _test(world, 'file', f'{key}._delete_=True', f'{key}.file={thr}',
                         f'{key}.method=otsu')
    assert all(p['keypoint_threshold'] == 0.61 for p in preds2)


@pytest.mark.slow
def test_sweep_row_is_the_test_py_run(world):
    """The sweep's chosen test row gives the very scores tools/test.py gives."""
    root, ann, ckpt = world
    _, ref, _ = _test(world, 'ref', 'test_dataloader.dataset.pipeline.1.threshold=0.7')
    _, other, _ = _test(world, 'other', 'test_dataloader.dataset.pipeline.1.threshold=0.0')
    out = root / 'sweep'
    tool = load_tool('analysis/threshold_sweep.py')
    assert tool.main(['--model', 'M_x', f'{ann}:val1', f'{ann}:test1', '--config', CONFIG,
                      '--checkpoint', ckpt, '--methods', '0.7', '--out-dir', str(out),
                      '--no-progress', '--cfg-options', *FAST]) == 0
    with open(out / 'M_x_test_preds.pkl', 'rb') as f:
        got = pickle.load(f)
    assert [p['frame_dir'] for p in got] == [p['frame_dir'] for p in ref]
    for g, r in zip(got, ref):
        assert torch.equal(g['pred_score'], r['pred_score'])
    # ... and the threshold matters: 0 (no filter) gives other scores.
    assert any(not torch.equal(g['pred_score'], o['pred_score']) for g, o in zip(got, other))
    table = json.load(open(out / 'table1.json'))
    assert table['models']['M_x']['chosen'] == '0.7'
    # each row's run logged into its own work dir, not into the first Runner's of this
    # process (compat.own_run_names)
    import glob
    assert table['models']['M_x']['test_work_dir'] == str(out / 'work' / 'M_x' / 'test_0.7')
    for row in ('val_0.7', 'test_0.7'):
        logged = glob.glob(str(out / 'work' / 'M_x' / row / '*' / 'vis_data' / 'config.py'))
        assert len(logged) == 1, (row, logged)
