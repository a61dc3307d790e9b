"""PerClassAccMetric against hand-worked values, as the Evaluator calls it."""
import pytest
import torch

import lowlight_mm  # noqa: F401


def _sample(label, score):
    return dict(gt_label=torch.tensor([label]), pred_score=torch.tensor(score))


def test_metric_by_hand():
    from mmaction.registry import METRICS
    from mmengine.evaluator import Evaluator
    from mmengine.registry import DefaultScope
    with DefaultScope.overwrite_default_scope('mmaction'):
        ev = Evaluator([METRICS.build(dict(type='PerClassAccMetric'))])
    ev.dataset_meta = dict(classes=('drink', 'jump', 'sit down'))
    # labels 0,0,1,2 ; argmax 0,2,1,1
    ev.process([_sample(0, [.6, .3, .1]), _sample(0, [.2, .3, .5]),
                _sample(1, [.1, .8, .1]), _sample(2, [.3, .4, .3])])
    m = ev.evaluate(4)
    assert m['acc/top1'] == pytest.approx(2 / 4)
    assert m['acc/mean1'] == pytest.approx((0.5 + 1 + 0) / 3)
    assert m['acc/class/drink'] == pytest.approx(0.5)
    assert m['acc/class/sit_down'] == 0.0
    assert m['acc/confusion'] == [[1, 0, 1], [0, 1, 0], [0, 1, 0]]
    assert m['acc/classes'] == ['drink', 'jump', 'sit down'] and m['acc/num_clips'] == 4


def test_metric_names_must_match_the_scores():
    from lowlight_mm.action.metrics import PerClassAccMetric
    metric = PerClassAccMetric(classes=['a', 'b'])
    metric.process(None, [_sample(0, [.6, .3, .1])])
    with pytest.raises(ValueError, match='2 class names for scores of 3 classes'):
        metric.compute_metrics(metric.results)


def test_top1_and_mean1_agree_with_mmactions_accmetric():
    import numpy as np
    from mmaction.evaluation import AccMetric
    from lowlight_mm.action.metrics import PerClassAccMetric
    rng = np.random.default_rng(0)
    labels = np.r_[np.arange(5), rng.integers(0, 5, 35)]  # every class has clips
    scores = rng.random((40, 5))
    samples = [_sample(int(lab), s.tolist()) for lab, s in zip(labels, scores)]
    ours, peer = PerClassAccMetric(), AccMetric()
    for m in (ours, peer):
        m.process(None, [dict(s) for s in samples])
    a, b = ours.compute_metrics(ours.results), peer.compute_metrics(peer.results)
    assert a['top1'] == pytest.approx(b['top1']) and a['mean1'] == pytest.approx(b['mean1'])


def test_confusion_hook_draws_each_confusion_metric(tmp_path):
    import logging
    from types import SimpleNamespace

    import cv2
    from lowlight_mm.action.metrics import ConfusionFigureHook
    runner = SimpleNamespace(work_dir=str(tmp_path), rank=0, logger=logging.getLogger('t'),
                             cfg=SimpleNamespace(filename='/x/cfg.py'))
    metrics = {'day/confusion': [[2, 0], [1, 1]], 'day/classes': ['a', 'b'],
               'night/confusion': [[0, 2], [0, 2]], 'night/classes': ['a', 'b'],
               'day/top1': 0.75}
    hook = ConfusionFigureHook()
    hook.after_test_epoch(runner, metrics)
    hook.after_val_epoch(runner, metrics)  # val=False: nothing
    assert sorted(p.name for p in tmp_path.iterdir()) == ['confusion_day_test.png',
                                                          'confusion_night_test.png']
    assert cv2.imread(str(tmp_path / 'confusion_day_test.png')) is not None


def test_collect_dir_is_a_config_key():
    """Where ranks gather results (mmengine's default: ./.dist_test, left in the cwd)."""
    from mmaction.registry import METRICS
    m = METRICS.build(dict(type='PerClassAccMetric', collect_dir='/somewhere/else'))
    assert m.collect_dir == '/somewhere/else'
    with pytest.raises(ValueError, match='collec'):  # mmengine: CPU collection only
        METRICS.build(dict(type='PerClassAccMetric', collect_dir='x', collect_device='gpu'))
