"""The day+night pose test configs: one run, `coco/` and `coco-night/` metrics."""
import os.path as osp
import shutil

import pytest
from mmengine.config import Config

from helpers import ROOT

TOY = osp.join(ROOT, 'configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py')
COCO = osp.join(ROOT, 'configs/pose/sikr_fastpose-r50_coco-day-night-test-256x192.py')


@pytest.mark.parametrize('path', [TOY, COCO])
def test_config_scores_both_domains_with_their_prefixes(path):
    cfg = Config.fromfile(path)
    ds = cfg.test_dataloader.dataset
    assert ds.type == 'CocoNightDataset' and ds.mode == 'both'
    assert ds.night_data_prefix['img'].rstrip('/').endswith('_night')
    pack = [t for t in ds.pipeline if t['type'] == 'PackPoseInputs'][0]
    assert 'domain' in pack['meta_keys'] and 'raw_ann_info' in pack['meta_keys']
    ev = cfg.test_evaluator
    assert [e['domain'] for e in ev] == ['day', 'night']
    assert all(e['type'] == 'DomainCocoMetric' for e in ev)
    assert ev[0]['outfile_prefix'].endswith('day') and ev[1]['outfile_prefix'].endswith('night')
    # the model is M_b's (inherited, not copied)
    assert cfg.model.head.type == 'SIKRHead'


def test_toy_config_builds_day_then_night_of_the_same_instances(tmp_path):
    import lowlight_mm  # noqa: F401
    from mmengine.registry import DefaultScope
    from mmpose.registry import DATASETS
    from mmpose.utils import register_all_modules
    from lowlight_mm.datasets.toy import make_split
    register_all_modules(init_default_scope=False)
    make_split(str(tmp_path), 'val', 4, seed=0, first_index=400)
    shutil.copytree(tmp_path / 'images' / 'val', tmp_path / 'images' / 'val_night')
    cfg = Config.fromfile(TOY)
    ds_cfg = cfg.test_dataloader.dataset
    ds_cfg.data_root = str(tmp_path) + '/'
    ds_cfg.bbox_file = str(tmp_path / 'annotations' / 'toy_val_dets.json')
    with DefaultScope.overwrite_default_scope('mmpose'):
        ds = DATASETS.build(ds_cfg)
        n = len(ds) // 2
        assert len(ds) == 2 * n and n > 0
        day, night = ds.get_data_info(0), ds.get_data_info(n)
        assert (day['domain'], night['domain']) == ('day', 'night')
        assert day['id'] == night['id'] and day['img_id'] == night['img_id']
        assert '/val_night/' in night['img_path'] and '/val/' in day['img_path']
        sample = ds[n]
    assert sample['data_samples'].metainfo['domain'] == 'night'
