"""CocoNightDataset: the four modes, online synthesis, CombinedDataset,
test mode with bbox_file + CocoMetric, and the M_a / toy-night configs."""
import json
import os
import os.path as osp

import cv2
import numpy as np
import pytest
from mmengine import Config
from mmengine.registry import DefaultScope
from mmpose.registry import DATASETS, METRICS

import lowlight_mm  # noqa: F401
from lowlight_mm.datasets import CocoNightDataset, toy
from lowlight_mm.lowlight import isp

REPO = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
N_IMG = 5


@pytest.fixture(scope='module', autouse=True)
def _mmpose_scope():
    # String pipelines resolve in mmpose's registry.
    with DefaultScope.overwrite_default_scope('mmpose'):
        yield


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    """A toy split, its night twin (ISP, same names) and exact-box detections."""
    root = str(tmp_path_factory.mktemp('night_world'))
    coco = toy.make_split(root, 'train', N_IMG, seed=5)
    day_dir = osp.join(root, 'images', 'train')
    night_dir = osp.join(root, 'images', 'train_night')
    os.makedirs(night_dir)
    for im in coco['images']:
        img = cv2.imread(osp.join(day_dir, im['file_name']))
        out, _ = isp.synthesize(img, 0, im['id'], channel_order='bgr')
        cv2.imwrite(osp.join(night_dir, im['file_name']), out)
    dets = [dict(image_id=a['image_id'], category_id=1, bbox=a['bbox'], score=1.0)
            for a in coco['annotations']]
    with open(osp.join(root, 'annotations', 'exact_dets.json'), 'w') as f:
        json.dump(dets, f)
    return dict(root=root, coco=coco)


def _ds(world, **kw):
    args = dict(data_root=world['root'], ann_file='annotations/toy_train.json',
                data_prefix=dict(img='images/train/'), pipeline=[])
    args.update(kw)
    return CocoNightDataset(**args)


def test_modes_lengths_paths_and_domains(world):
    day = _ds(world, mode='day')
    n = len(day)
    assert n >= N_IMG
    night = _ds(world, mode='night', night_data_prefix=dict(img='images/train_night/'))
    both = _ds(world, mode='both', night_data_prefix=dict(img='images/train_night/'))
    assert len(night) == n and len(both) == 2 * n
    for i in range(n):
        d, ni = day[i], night[i]
        assert d['domain'] == 'day' and ni['domain'] == 'night'
        assert ni['img_path'] == osp.join(world['root'], 'images/train_night',
                                          osp.basename(d['img_path']))
        assert osp.isfile(ni['img_path'])
        for key in ('id', 'img_id'):
            assert d[key] == ni[key]
        np.testing.assert_array_equal(d['keypoints'], ni['keypoints'])
        np.testing.assert_array_equal(d['bbox'], ni['bbox'])
        assert both[i]['img_path'] == d['img_path']
        assert both[n + i]['img_path'] == ni['img_path']
        assert 'lowlight' not in d and 'lowlight' not in ni  # twin on disk


def test_online_synthesis_flags(world):
    both = _ds(world, mode='both')
    n = len(both) // 2
    assert both.online
    assert [both[i]['lowlight'] for i in range(2 * n)] == [False] * n + [True] * n
    assert all(both[n + i]['img_path'] == both[i]['img_path'] for i in range(n))
    assert not _ds(world, mode='day').online


def test_mixed_mode_draw(world):
    mixed = _ds(world, mode='mixed', night_prob=0.5, seed=1)
    for i in range(len(mixed)):
        info = mixed[i]
        assert info['domain'] == ('night' if mixed.is_night(info['img_id']) else 'day')
        assert info['lowlight'] == (info['domain'] == 'night')
        assert mixed[i]['domain'] == info['domain']  # fixed, not re-drawn
    frac = np.mean([mixed.is_night(i) for i in range(2000)])
    assert 0.46 < frac < 0.54
    assert all(_ds(world, mode='mixed', night_prob=1.0)[i]['domain'] == 'night'
               for i in range(3))
    assert all(_ds(world, mode='mixed', night_prob=0.0)[i]['domain'] == 'day'
               for i in range(3))
    twin = _ds(world, mode='mixed', night_prob=1.0,
               night_data_prefix=dict(img='images/train_night/'))
    assert 'train_night' in twin[0]['img_path'] and 'lowlight' not in twin[0]


def test_bad_arguments(world):
    with pytest.raises(ValueError, match="mode must be one of"):
        _ds(world, mode='dusk')
    with pytest.raises(ValueError, match='night_prob must be in'):
        _ds(world, mode='mixed', night_prob=2)
    with pytest.raises(ValueError, match='night_data_prefix must be'):
        _ds(world, night_data_prefix='images/train_night/')
    with pytest.raises(FileNotFoundError, match='images/nowhere/ not found'):
        _ds(world, mode='night', night_data_prefix=dict(img='images/nowhere/'))


# No PackPoseInputs, so transformed_keypoints can be compared.
TRAIN_PIPE = [dict(type='LoadImage'), dict(type='GetBBoxCenterScale'),
              dict(type='TopdownAffine', input_size=(96, 128)),
              dict(type='RandomLowLight', prob=0.0, seed=0)]


def test_pipeline_online_night_keeps_keypoints(world):
    ds = DATASETS.build(dict(type='CocoNightDataset', mode='both',
                             data_root=world['root'],
                             ann_file='annotations/toy_train.json',
                             data_prefix=dict(img='images/train/'),
                             pipeline=TRAIN_PIPE))
    n = len(ds) // 2
    for i in range(n):
        d, ni = ds[i], ds[n + i]
        np.testing.assert_array_equal(d['transformed_keypoints'],
                                      ni['transformed_keypoints'])
        assert d['img'].shape == ni['img'].shape
        # prob=0, yet night samples are degraded: the dataset's flag decides.
        assert ni['img'].mean() < 0.8 * d['img'].mean()


def test_inside_combined_dataset(world):
    from mmpose.datasets import CombinedDataset
    sub = dict(type='CocoNightDataset', mode='both', data_root=world['root'],
               ann_file='annotations/toy_train.json',
               data_prefix=dict(img='images/train/'), pipeline=[])
    day_only = dict(sub, type='CocoDataset')
    day_only.pop('mode')
    combined = CombinedDataset(
        metainfo=dict(from_file='configs/_base_/datasets/coco.py'),
        datasets=[sub, day_only], pipeline=TRAIN_PIPE)
    n = len(combined.datasets[1])
    assert len(combined) == 3 * n
    d, ni, plain = combined[0], combined[n], combined[2 * n]
    assert np.array_equal(d['img'], plain['img'])
    assert ni['img'].mean() < 0.8 * d['img'].mean()
    np.testing.assert_array_equal(d['transformed_keypoints'],
                                  ni['transformed_keypoints'])


def _evaluate(world, mode, jitter=0.0):
    val_pipe = [dict(type='LoadImage'), dict(type='GetBBoxCenterScale'),
                dict(type='TopdownAffine', input_size=(96, 128)),
                dict(type='RandomLowLight', seed=0),
                dict(type='PackPoseInputs')]
    ann_file = osp.join(world['root'], 'annotations', 'toy_train.json')
    ds = CocoNightDataset(mode=mode, data_root=world['root'],
                          ann_file='annotations/toy_train.json',
                          bbox_file=osp.join(world['root'], 'annotations',
                                             'exact_dets.json'),
                          data_prefix=dict(img='images/train/'),
                          night_data_prefix=(dict(img='images/train_night/')
                                             if mode == 'night' else None),
                          test_mode=True, pipeline=val_pipe)
    metric = METRICS.build(dict(type='CocoMetric', ann_file=ann_file))
    metric.dataset_meta = ds.metainfo
    anns = world['coco']['annotations']
    rng = np.random.default_rng(0)
    samples = []
    for i in range(len(ds)):
        packed = ds[i]
        s = packed['data_samples'].to_dict()
        # Detections were written in annotation order: det i is GT i.
        kp = np.array(anns[i]['keypoints'], np.float32).reshape(1, -1, 3)
        xy = kp[..., :2] + rng.normal(0, jitter, kp[..., :2].shape) * (jitter > 0)
        s['pred_instances'] = dict(keypoints=xy.astype(np.float32),
                                   keypoint_scores=np.ones(kp.shape[:2], np.float32))
        s['gt_instances'] = dict(s['gt_instances'])
        samples.append(s)
        if mode == 'night':
            assert 'train_night' in packed['data_samples'].metainfo['img_path']
    metric.process([], samples)
    return metric.evaluate(len(samples)), len(ds)


def test_test_mode_bbox_file_with_coco_metric(world):
    res_night, n = _evaluate(world, 'night')
    assert n == len(world['coco']['annotations'])
    assert res_night['coco/AP'] == pytest.approx(1.0)
    res_day, _ = _evaluate(world, 'day')
    assert res_day['coco/AP'] == pytest.approx(1.0)
    noisy, _ = _evaluate(world, 'night', jitter=6.0)
    assert noisy['coco/AP'] < 0.9


def _toy_cfg_dataset(path, world, **over):
    cfg = Config.fromfile(path)
    ds_cfg = cfg.train_dataloader.dataset
    ds_cfg.update(data_root=world['root'], ann_file='annotations/toy_train.json',
                  data_prefix=dict(img='images/train/'), **over)
    return cfg, DATASETS.build(ds_cfg)


def test_m_a_config(world):
    path = osp.join(REPO, 'configs/pose/sikr_fastpose-r50_1xb76-240e_coco-night-256x192.py')
    m_b = Config.fromfile(osp.join(
        REPO, 'configs/pose/sikr_fastpose-r50_1xb76-120e_coco-256x192.py'))
    cfg = Config.fromfile(path)
    assert cfg.train_cfg.max_epochs == 240
    assert cfg.param_scheduler[0].milestones == m_b.param_scheduler[0].milestones
    assert cfg.param_scheduler[0].end == 240
    assert cfg.model == m_b.model and cfg.optim_wrapper == m_b.optim_wrapper
    assert cfg.train_dataloader.batch_size == m_b.train_dataloader.batch_size
    ds_cfg = cfg.train_dataloader.dataset
    assert ds_cfg.type == 'CocoNightDataset' and ds_cfg.mode == 'both'
    assert ds_cfg.pipeline == m_b.train_pipeline
    _, ds = _toy_cfg_dataset(path, world, pipeline=[],
                             night_data_prefix=dict(img='images/train_night/'))
    assert len(ds) == 2 * len(_ds(world, mode='day'))


def test_toy_night_config(world):
    path = osp.join(REPO, 'configs/pose/sikr_fastpose-r18_toy-night-128x96.py')
    cfg, ds = _toy_cfg_dataset(path, world)
    types = [t['type'] for t in cfg.train_pipeline]
    assert types[types.index('TopdownAffine') + 1] == 'RandomLowLight'
    assert cfg.train_dataloader.dataset.mode == 'both'
    n = len(ds) // 2
    assert n == len(_ds(world, mode='day'))
    np.random.seed(0)
    d = ds[0]
    np.random.seed(0)
    ni = ds[n]
    assert ni['inputs'].float().mean() < d['inputs'].float().mean()
