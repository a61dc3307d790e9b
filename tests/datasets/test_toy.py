"""The procedural toy world: determinism, annotation validity, COCO loading."""
import filecmp
import json
import os.path as osp

import numpy as np
import pytest

from lowlight_mm.datasets import toy


@pytest.fixture(scope='module')
def toy_root(tmp_path_factory):
    root = tmp_path_factory.mktemp('toy')
    toy.make_split(str(root), 'train', 24, seed=3, first_index=0)
    toy.make_split(str(root), 'val', 8, seed=3, first_index=24)
    return root


def test_render_is_deterministic_and_order_free():
    a = toy.render_image(11, 5)
    for i in range(5):  # rendering other images first changes nothing
        toy.render_image(11, i)
    b = toy.render_image(11, 5)
    assert np.array_equal(a.image, b.image)
    assert len(a.people) == len(b.people)
    for p, q in zip(a.people, b.people):
        assert np.array_equal(p.keypoints, q.keypoints)
        assert np.array_equal(p.visible, q.visible)
    c = toy.render_image(12, 5)
    assert not np.array_equal(a.image, c.image)


def test_splits_are_byte_identical_for_a_seed(tmp_path):
    for d in ('a', 'b'):
        toy.make_split(str(tmp_path / d), 'val', 5, seed=7, first_index=100)
    cmp = filecmp.dircmp(tmp_path / 'a' / 'images' / 'val', tmp_path / 'b' / 'images' / 'val')
    assert len(cmp.common_files) == 5 and not cmp.diff_files
    for name in ('toy_val.json', 'toy_val_dets.json'):
        assert filecmp.cmp(tmp_path / 'a' / 'annotations' / name,
                           tmp_path / 'b' / 'annotations' / name, shallow=False)


def test_world_has_variety():
    imgs = [toy.render_image(0, i) for i in range(40)]
    counts = {len(t.people) for t in imgs}
    assert counts == {1, 2, 3}
    sizes = {t.image.shape[:2] for t in imgs}
    assert len(sizes) >= 3
    vis = np.concatenate([p.visible for t in imgs for p in t.people])
    # All three COCO flags occur: occlusion and truncation are really drawn.
    assert {0, 1, 2} <= set(vis.tolist())
    assert (vis == 2).mean() > 0.6


def test_visibility_matches_what_is_drawn():
    for i in range(30):
        t = toy.render_image(1, i)
        h, w = t.image.shape[:2]
        for p in t.people:
            for j, ((x, y), v) in enumerate(zip(p.keypoints, p.visible)):
                if v == 0:
                    assert x == 0 and y == 0
                    continue
                xi, yi = int(x), int(y)
                assert 0 <= xi < w and 0 <= yi < h
                if v == 2:  # drawn, and nothing drawn later hides it
                    assert p.mask[max(0, yi - 1):yi + 2, max(0, xi - 1):xi + 2].any()
                elif not (p.facing < 0 and j < 3):  # a back-facing face is self-hidden
                    assert not p.mask[yi, xi]


def test_annotations_are_valid_coco(toy_root):
    coco = json.load(open(toy_root / 'annotations' / 'toy_train.json'))
    images = {im['id']: im for im in coco['images']}
    assert len(images) == 24
    assert coco['categories'][0]['keypoints'][0] == 'nose'
    ids = [a['id'] for a in coco['annotations']]
    assert len(ids) == len(set(ids))
    for ann in coco['annotations']:
        im = images[ann['image_id']]
        kps = np.array(ann['keypoints']).reshape(17, 3)
        lab = kps[:, 2] > 0
        assert ann['num_keypoints'] == lab.sum() > 0
        x, y, bw, bh = ann['bbox']
        assert bw > 0 and bh > 0 and 0 < ann['area'] <= bw * bh + 1e-6
        assert np.all((kps[lab, 0] >= x - 0.01) & (kps[lab, 0] <= x + bw + 0.01))
        assert np.all((kps[lab, 1] >= y - 0.01) & (kps[lab, 1] <= y + bh + 0.01))
        assert np.all((kps[lab, 0] >= 0) & (kps[lab, 0] < im['width']))
        assert np.all((kps[lab, 1] >= 0) & (kps[lab, 1] < im['height']))
        assert osp.isfile(toy_root / 'images' / 'train' / im['file_name'])


def test_ground_truth_scores_perfect_ap_in_xtcocotools(toy_root):
    from xtcocotools.coco import COCO
    from xtcocotools.cocoeval import COCOeval
    gt = COCO(str(toy_root / 'annotations' / 'toy_val.json'))
    res = [dict(image_id=a['image_id'], category_id=1, keypoints=a['keypoints'], score=1.0)
           for a in gt.dataset['annotations']]
    ev = COCOeval(gt, gt.loadRes(res), 'keypoints', sigmas=np.full(17, 0.05), use_area=True)
    ev.evaluate()
    ev.accumulate()
    ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0)


def test_mmpose_coco_dataset_loads_it(toy_root):
    from mmpose.datasets import CocoDataset
    coco = json.load(open(toy_root / 'annotations' / 'toy_train.json'))
    ds = CocoDataset(data_root=str(toy_root), ann_file='annotations/toy_train.json',
                     data_prefix=dict(img='images/train/'), pipeline=[])
    assert len(ds) == len(coco['annotations'])
    item = ds[0]
    assert item['keypoints'].shape == (1, 17, 2)
    assert osp.isfile(item['img_path'])
    dets = json.load(open(toy_root / 'annotations' / 'toy_val_dets.json'))
    val = CocoDataset(data_root=str(toy_root), ann_file='annotations/toy_val.json',
                      bbox_file=str(toy_root / 'annotations' / 'toy_val_dets.json'),
                      data_prefix=dict(img='images/val/'), test_mode=True, pipeline=[])
    assert len(val) == len(dets)
