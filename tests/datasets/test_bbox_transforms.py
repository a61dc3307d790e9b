"""AlphaPoseBBoxTransform draws AlphaPose's clipped normals, inside mmpose pipelines."""
import numpy as np
import pytest
from scipy.stats import norm

import lowlight_mm  # noqa: F401
from lowlight_mm.datasets import AlphaPoseBBoxTransform


def _clipped_normal_std(sigma, bound):
    """std of clip(N(0, sigma), -bound, bound), from the normal's moments."""
    a = bound / sigma
    inside = (norm.cdf(a) - norm.cdf(-a)) - 2 * a * norm.pdf(a)  # E[z^2; |z| < a]
    return sigma * np.sqrt(inside + 2 * (1 - norm.cdf(a)) * a ** 2)


def test_draws_follow_alphapose_laws():
    np.random.seed(0)
    t = AlphaPoseBBoxTransform(scale_factor=0.35, rotate_factor=45.0, rotate_prob=0.6)
    n = 200_000
    offset, scale, rot = t._get_transform_params(n)
    assert offset.shape == (n, 2) and not offset.any()  # no shift
    scale = scale[:, 0]
    assert scale.min() >= 0.65 - 1e-6 and scale.max() <= 1.35 + 1e-6
    # Clipped, not truncated: P(|z| > 1) = 31.7% of the draws sit on the bounds.
    on_bounds = np.isclose(scale, 0.65) | np.isclose(scale, 1.35)
    assert on_bounds.mean() == pytest.approx(2 * norm.sf(1), abs=0.005)
    rotated = rot[rot != 0]
    assert len(rotated) / n == pytest.approx(0.6, abs=0.005)
    assert np.abs(rotated).max() <= 90.0
    assert np.isclose(np.abs(rotated), 90.0).mean() == pytest.approx(2 * norm.sf(2), abs=0.003)
    assert rotated.std() == pytest.approx(_clipped_normal_std(45.0, 90.0), rel=0.01)
    # ... which is not what mmpose's truncnorm x 90 gives (48.6 degrees).
    assert abs(rotated.std() - 48.6) > 3


def test_transform_in_a_pipeline_step():
    from mmengine.registry import DefaultScope
    from mmpose.registry import TRANSFORMS
    with DefaultScope.overwrite_default_scope('mmpose'):
        t = TRANSFORMS.build(dict(type='AlphaPoseBBoxTransform'))
    assert isinstance(t, AlphaPoseBBoxTransform)
    results = dict(bbox_center=np.array([[50., 60.]], np.float32),
                   bbox_scale=np.array([[40., 80.]], np.float32))
    np.random.seed(3)
    out = t(dict(results))
    np.random.seed(3)
    again = t(dict(results))
    assert np.array_equal(out['bbox_center'], results['bbox_center'])
    ratio = out['bbox_scale'] / results['bbox_scale']
    assert ratio[0, 0] == pytest.approx(ratio[0, 1]) and 0.65 <= ratio[0, 0] <= 1.35
    assert out['bbox_rotation'].shape == (1,)
    assert np.array_equal(out['bbox_scale'], again['bbox_scale'])
    assert 'rotate_factor=45.0' in repr(t)


def test_m_b_config_uses_it():
    import os.path as osp
    from mmengine.config import Config
    from helpers import ROOT
    for name in ('sikr_fastpose-r50_1xb76-120e_coco-256x192.py',
                 'sikr_fastpose-r50_1xb76-240e_coco-night-256x192.py'):
        cfg = Config.fromfile(osp.join(ROOT, 'configs/pose', name))
        types = [t['type'] for t in cfg.train_dataloader.dataset.pipeline] \
            if 'pipeline' in cfg.train_dataloader.dataset else [
                t['type'] for d in cfg.train_dataloader.dataset.datasets for t in d.pipeline]
        assert 'AlphaPoseBBoxTransform' in types and 'RandomBBoxTransform' not in types, name


@pytest.mark.parametrize('kw', [dict(scale_factor=1.0), dict(scale_factor=-0.1),
                                dict(rotate_factor=-1), dict(rotate_prob=1.5)])
def test_bad_arguments(kw):
    with pytest.raises(ValueError):
        AlphaPoseBBoxTransform(**kw)
