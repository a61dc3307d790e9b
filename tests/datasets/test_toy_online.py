"""ToyOnlineDataset: per-index determinism, disjoint from the on-disk splits, modes."""
import numpy as np
import pytest

from lowlight_mm.datasets.toy import person_annotation, render_image


@pytest.fixture(scope='module')
def build():
    import lowlight_mm  # noqa: F401
    from mmpose.registry import DATASETS
    from mmpose.utils import register_all_modules
    register_all_modules(init_default_scope=False)

    from mmengine.registry import DefaultScope

    def make(**kw):
        # the pipeline's types resolve in mmpose's registry
        with DefaultScope.overwrite_default_scope('mmpose'):
            return DATASETS.build(dict(type='ToyOnlineDataset', **kw))
    return make


def test_each_index_renders_the_same_sample_in_any_order(build):
    a = build(num_samples=30, seed=5)
    b = build(num_samples=30, seed=5)
    order = [17, 3, 29, 3, 0, 17]
    for i in order:
        x, y = a.get_data_info(i), b.get_data_info(i)
        np.testing.assert_array_equal(x['img'], y['img'])
        np.testing.assert_array_equal(x['keypoints'], y['keypoints'])
        assert x['id'] == y['id'] and x['img_id'] == y['img_id']
    # a different seed is a different world
    c = build(num_samples=30, seed=6)
    assert not np.array_equal(a.get_data_info(0)['img'], c.get_data_info(0)['img'])


def test_sample_is_the_toy_annotation_of_its_image(build):
    ds = build(num_samples=12, seed=0, first_index=10**6, slots=3)
    info = ds.get_data_info(4)  # image 10**6 + 1, slot 1
    toy = render_image(0, 10**6 + 1)
    anns = [person_annotation(p, 0, 0) for p in toy.people]
    anns = [a for a in anns if a is not None]
    ann = anns[1 % len(anns)]
    np.testing.assert_array_equal(info['img'], toy.image)
    kps = np.array(ann['keypoints'], np.float32).reshape(17, 3)
    np.testing.assert_allclose(info['keypoints'][0], kps[:, :2])
    np.testing.assert_array_equal(info['keypoints_visible'][0], np.minimum(1, kps[:, 2]))
    x, y, w, h = ann['bbox']
    H, W = toy.image.shape[:2]
    np.testing.assert_allclose(info['bbox'][0], [x, y, min(x + w, W - 1), min(y + h, H - 1)],
                               atol=1e-4)


def test_training_images_are_not_the_val_images(build):
    # make_toy_coco.py gives train and val indices 0..num_train+num_val; the
    # online set starts at 10**6 of the same world.
    ds = build(num_samples=60, seed=0)
    train_ids = {ds.image_index(i)[0] for i in range(len(ds))}
    val_ids = set(range(0, 100_000))
    assert not train_ids & val_ids
    val_imgs = [render_image(0, i).image for i in range(400, 403)]
    for i in range(0, 60, 3):
        img = ds.get_data_info(i)['img']
        assert all(img.shape != v.shape or not np.array_equal(img, v) for v in val_imgs)


def test_modes_tag_day_and_night(build):
    both = build(num_samples=6, mode='both')
    assert len(both) == 12
    d, n = both.get_data_info(2), both.get_data_info(8)
    assert d['domain'] == 'day' and d['lowlight'] is False
    assert n['domain'] == 'night' and n['lowlight'] is True
    np.testing.assert_array_equal(d['img'], n['img'])  # the twin of the same sample
    mixed = build(num_samples=300, mode='mixed', night_prob=0.5, seed=1)
    frac = np.mean([mixed.get_data_info(i)['domain'] == 'night' for i in range(0, 300, 3)])
    assert 0.3 < frac < 0.7
    day = build(num_samples=3, mode='day')
    assert 'lowlight' not in day.get_data_info(0)
    with pytest.raises(IndexError):
        day.get_data_info(3)


def test_pipeline_output_has_the_codec_targets(build):
    codec = dict(type='RegressionLabel', input_size=(48, 64))
    pipeline = [dict(type='LoadImage'), dict(type='GetBBoxCenterScale'),
                dict(type='TopdownAffine', input_size=(48, 64)),
                dict(type='GenerateTarget', encoder=codec), dict(type='PackPoseInputs')]
    ds = build(num_samples=4, pipeline=pipeline)
    out = ds[1]
    assert tuple(out['inputs'].shape) == (3, 64, 48)
    lab = out['data_samples'].gt_instance_labels.keypoint_labels
    assert lab.shape[-1] == 2
