"""DomainCocoMetric (day and night in one run) and the AP bootstrap over images."""
import json
import os.path as osp

import numpy as np
import pytest

from lowlight_mm.datasets.toy import make_split


@pytest.fixture(scope='module')
def toy_val(tmp_path_factory):
    root = tmp_path_factory.mktemp('toy_val')
    coco = make_split(str(root), 'val', 8, seed=3, first_index=400)
    return str(root), coco


def _samples(coco, sigma, rng, domain=None):
    """Predictions = ground truth + N(0, sigma) px, as CocoMetric's inputs."""
    out = []
    for ann in coco['annotations']:
        kp = np.array(ann['keypoints'], np.float32).reshape(17, 3)
        pred = kp[None, :, :2] + rng.normal(0, sigma, (1, 17, 2)).astype(np.float32)
        s = dict(id=ann['id'], img_id=ann['image_id'], category_id=1,
                 pred_instances=dict(keypoints=pred,
                                     keypoint_scores=rng.uniform(0.2, 1, (1, 17)).astype(
                                         np.float32)),
                 gt_instances=dict(bbox_scores=np.ones(1, np.float32)))
        if domain is not None:
            s['domain'] = domain
        out.append(s)
    return out


def _evaluate(metrics, samples):
    from mmengine.evaluator import Evaluator
    ev = Evaluator(metrics)
    ev.dataset_meta = _meta()
    ev.process(samples, dict(inputs=[None] * len(samples), data_samples=samples))
    return ev.evaluate(len(samples))


def _meta():
    from mmpose.datasets.datasets.utils import parse_pose_metainfo
    return parse_pose_metainfo(dict(from_file='configs/_base_/datasets/coco.py'))


def test_two_domains_in_one_run_equal_two_single_runs(toy_val, tmp_path):
    import lowlight_mm  # noqa: F401
    from mmpose.evaluation.metrics import CocoMetric
    from mmpose.registry import METRICS
    root, coco = toy_val
    ann = osp.join(root, 'annotations', 'toy_val.json')
    day = _samples(coco, 1.0, np.random.default_rng(0), 'day')
    night = _samples(coco, 6.0, np.random.default_rng(1), 'night')
    both = _evaluate([METRICS.build(dict(type='DomainCocoMetric', domain='day', ann_file=ann,
                                         outfile_prefix=str(tmp_path / 'day'))),
                      METRICS.build(dict(type='DomainCocoMetric', domain='night', ann_file=ann,
                                         outfile_prefix=str(tmp_path / 'night')))],
                     day + night)
    ref_day = _evaluate([CocoMetric(ann_file=ann)], _samples(coco, 1.0,
                                                            np.random.default_rng(0)))
    ref_night = _evaluate([CocoMetric(ann_file=ann)], _samples(coco, 6.0,
                                                              np.random.default_rng(1)))
    assert both['coco/AP'] == pytest.approx(ref_day['coco/AP'])
    assert both['coco-night/AP'] == pytest.approx(ref_night['coco/AP'])
    assert both['coco/AP'] > both['coco-night/AP']  # the noisier half scores lower
    for key in ('AP .5', 'AR'):
        assert both[f'coco-night/{key}'] == pytest.approx(ref_night[f'coco/{key}'])
    # each domain's results file, with per-keypoint scores, for score_histogram.py
    res = json.load(open(tmp_path / 'night.keypoints.json'))
    assert len(res) == len(coco['annotations']) and len(res[0]['keypoints']) == 51


def test_a_sample_without_domain_is_an_error(toy_val):
    import lowlight_mm  # noqa: F401
    from mmpose.registry import METRICS
    root, coco = toy_val
    m = METRICS.build(dict(type='DomainCocoMetric', domain='night',
                           ann_file=osp.join(root, 'annotations', 'toy_val.json')))
    with pytest.raises(KeyError, match='domain'):
        m.process({}, _samples(coco, 1.0, np.random.default_rng(0)))
    with pytest.raises(ValueError, match='domain'):
        METRICS.build(dict(type='DomainCocoMetric', domain='dusk'))


def _results(coco, sigma, seed, path):
    rng = np.random.default_rng(seed)
    res = []
    for ann in coco['annotations']:
        kp = np.array(ann['keypoints'], np.float64).reshape(17, 3)
        kp[:, :2] += rng.normal(0, sigma, (17, 2))
        kp[:, 2] = rng.uniform(0.2, 1, 17)
        res.append(dict(image_id=ann['image_id'], category_id=1,
                        keypoints=kp.reshape(-1).tolist(), score=float(rng.uniform(0.5, 1))))
    with open(path, 'w') as f:
        json.dump(res, f)
    return str(path)


def test_pooled_ap_equals_cocoeval_and_resampling_counts_duplicates(toy_val, tmp_path):
    from lowlight_mm.evaluation.pose_bootstrap import image_matches, pooled_ap
    root, coco = toy_val
    ann = osp.join(root, 'annotations', 'toy_val.json')
    m = image_matches(ann, _results(coco, 3.0, 0, tmp_path / 'a.json'))
    ids = [k for k in m if k != '_stats']
    assert pooled_ap(m, ids) == pytest.approx(m['_stats'], abs=1e-9)
    # AP of a resample with duplicates = COCOeval on a ground truth where
    # the duplicated images really are other images (written out here).
    draw = [ids[0], ids[0], ids[1], ids[2], ids[2], ids[2]]
    gt = json.load(open(ann))
    res = json.load(open(tmp_path / 'a.json'))
    images, anns, dets = [], [], []
    for n, i in enumerate(draw):
        new = 1000 + n
        images.append(dict(next(im for im in gt['images'] if im['id'] == i), id=new))
        anns += [dict(a, id=new * 100 + k, image_id=new)
                 for k, a in enumerate(a for a in gt['annotations'] if a['image_id'] == i)]
        dets += [dict(r, image_id=new) for r in res if r['image_id'] == i]
    json.dump(dict(gt, images=images, annotations=anns), open(tmp_path / 'gt2.json', 'w'))
    json.dump(dets, open(tmp_path / 'r2.json', 'w'))
    ref = image_matches(str(tmp_path / 'gt2.json'), str(tmp_path / 'r2.json'))['_stats']
    assert pooled_ap(m, draw) == pytest.approx(ref, abs=1e-9)


def test_bootstrap_interval_brackets_a_clear_gain_and_is_seeded(toy_val, tmp_path):
    from lowlight_mm.evaluation.pose_bootstrap import bootstrap_ap_diff, image_matches
    root, coco = toy_val
    ann = osp.join(root, 'annotations', 'toy_val.json')
    worse = image_matches(ann, _results(coco, 8.0, 0, tmp_path / 'w.json'))
    better = image_matches(ann, _results(coco, 1.0, 1, tmp_path / 'b.json'))
    r = bootstrap_ap_diff(worse, better, n_boot=200, seed=0)
    assert r['diff'] == pytest.approx(better['_stats'] - worse['_stats'])
    assert 0 < r['ci95'][0] <= r['diff'] <= r['ci95'][1]
    assert bootstrap_ap_diff(worse, better, n_boot=200, seed=0)['ci95'] == r['ci95']
    same = bootstrap_ap_diff(worse, worse, n_boot=50, seed=0)
    assert same['diff'] == 0 and same['ci95'] == [0.0, 0.0]
