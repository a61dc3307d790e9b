"""RandomLowLight inside real mmpose pipelines."""
import copy

import numpy as np
import pytest
from mmcv.transforms import Compose
from mmpose.registry import TRANSFORMS

import lowlight_mm  # noqa: F401  (registers the transform)
from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import isp
from lowlight_mm.datasets.transforms import RandomLowLight


@pytest.fixture(scope='module')
def samples(tmp_path_factory):
    """Top-down data infos of a small toy split, as CocoDataset makes them."""
    from mmpose.datasets import CocoDataset
    root = tmp_path_factory.mktemp('toy')
    toy.make_split(str(root), 'train', 4, seed=11)
    ds = CocoDataset(data_root=str(root), ann_file='annotations/toy_train.json',
                     data_prefix=dict(img='images/train/'), pipeline=[])
    return [ds.get_data_info(i) for i in range(len(ds))]


def _pipeline(lowlight=None, to_float32=False):
    # No PackPoseInputs: it drops transformed_keypoints, which is what the
    # model's targets are made from.
    t = [dict(type='LoadImage', to_float32=to_float32),
         dict(type='GetBBoxCenterScale'),
         dict(type='RandomBBoxTransform', rotate_factor=30),
         dict(type='RandomFlip', prob=0.5),
         dict(type='TopdownAffine', input_size=(96, 128))]
    if lowlight is not None:
        t.append(lowlight)
    return Compose([TRANSFORMS.build(x) for x in t])


def _run(pipe, info, seed=0):
    np.random.seed(seed)  # the random transforms draw from numpy's global RNG
    return pipe(copy.deepcopy(info))


GEOMETRY_KEYS = ('keypoints', 'transformed_keypoints', 'keypoints_visible',
                 'bbox', 'bbox_center', 'bbox_scale', 'input_center',
                 'input_scale', 'input_size', 'flip', 'img_shape')


def test_keypoints_untouched_image_degraded(samples):
    plain = _pipeline()
    night = _pipeline(dict(type='RandomLowLight', prob=1.0, seed=3))
    flips = set()
    for info in samples:
        for seed in range(3):
            a, b = _run(plain, info, seed), _run(night, info, seed)
            for key in GEOMETRY_KEYS:
                assert key in a, key
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)
            flips.add(bool(a['flip']))
            assert a['img'].shape == b['img'].shape == (128, 96, 3)
            assert b['img'].dtype == np.uint8
            assert b['img'].mean() < a['img'].mean()
    assert flips == {True, False}  # both branches of RandomFlip were seen


def test_per_sample_reproducible_and_seeded(samples):
    pipe = _pipeline(dict(type='RandomLowLight', seed=3, record_params=True))
    info = samples[0]
    r1, r2 = _run(pipe, info), _run(pipe, info)
    assert np.array_equal(r1['img'], r2['img'])
    # Parameters come from (seed, img_id) alone, as the offline converter's.
    t = RandomLowLight(seed=3, record_params=True)
    res = t(dict(img=np.full((32, 24, 3), 128, np.uint8), img_id=info['img_id'],
                 id=info['id']))
    assert res['lowlight_params'] == isp.sample_params(
        isp.derive_rng(3, info['img_id']))
    other = _run(_pipeline(dict(type='RandomLowLight', seed=4)), info)
    assert not np.array_equal(r1['img'], other['img'])


def test_prob_and_dataset_flag():
    img = np.full((40, 30, 3), 150, np.uint8)
    never = RandomLowLight(prob=0.0)
    out = never(dict(img=img.copy(), img_id=1, id=1))
    assert np.array_equal(out['img'], img)
    half = RandomLowLight(prob=0.5, seed=1)
    fired = [not np.array_equal(half(dict(img=img.copy(), img_id=i, id=i))['img'],
                                img) for i in range(300)]
    assert 0.4 < np.mean(fired) < 0.6
    # CocoNightDataset's flag decides over prob.
    always = RandomLowLight(prob=1.0)
    kept = always(dict(img=img.copy(), img_id=1, id=1, lowlight=False))
    assert np.array_equal(kept['img'], img)
    forced = never(dict(img=img.copy(), img_id=1, id=1, lowlight=True))
    assert forced['img'].mean() < img.mean()


def test_float32_images_stay_in_0_255(samples):
    pipe = _pipeline(dict(type='RandomLowLight', seed=0), to_float32=True)
    u8 = _pipeline(dict(type='RandomLowLight', seed=0))
    a, b = _run(pipe, samples[1]), _run(u8, samples[1])
    x = a['img']
    assert x.dtype == np.float32 and x.min() >= 0 and x.max() <= 255
    # Same degradation up to the 8-bit rounding of the uint8 path.
    assert np.abs(x - b['img'].astype(np.float32)).mean() < 1.0


def test_build_errors_and_seed_keys():
    with pytest.raises(ValueError, match='unknown low-light preset'):
        TRANSFORMS.build(dict(type='RandomLowLight', preset='darkest'))
    with pytest.raises(ValueError, match='prob must be in'):
        RandomLowLight(prob=1.5)
    with pytest.raises(ValueError, match='unknown low-light range key'):
        RandomLowLight(ranges=dict(k=0.1))
    with pytest.raises(KeyError, match='img_id'):
        RandomLowLight()(dict(img=np.zeros((4, 4, 3), np.uint8)))
    t = TRANSFORMS.build(dict(type='RandomLowLight', preset='mild',
                              ranges=dict(darkness_range=(0.3, 0.31)),
                              record_params=True))
    r = t(dict(img=np.full((8, 8, 3), 99, np.uint8), img_path='a/b.jpg',
               id=np.array([3, 4])))
    assert 0.3 <= r['lowlight_params']['k'] <= 0.31
    assert 'RandomLowLight(prob=1.0' in repr(t)


def test_target_preset_records_the_exposed_parameters(samples):
    """With 'arid' the crop's own histogram sets k, black and tint; the
    recorded parameters replay the same image through isp.apply."""
    t = RandomLowLight(preset='arid', seed=2, record_params=True)
    info = samples[0]
    img = np.ascontiguousarray(_run(_pipeline(), info)['img'])
    res = t(dict(img=img.copy(), img_id=info['img_id'], id=info['id']))
    p = res['lowlight_params']
    assert 'exposure' not in p and len(p['exposure_target']) == 4
    again = isp.apply(img, p, isp.derive_rng(2, info['img_id'], info['id'], 'noise'), 'bgr')
    assert np.array_equal(res['img'], again)
    m = res['img'].reshape(-1, 3).mean(0) / 255  # BGR
    assert 0.03 < m.mean() < 0.15, m


def test_instances_of_one_image_do_not_depend_on_the_lut_cache():
    """Two instances of one image share the gamma (and the cached LUT, built
    for the first one's darkest need): the second's output is the one it
    gets with an empty cache."""
    img = np.random.default_rng(9).integers(0, 256, (128, 96, 3), dtype=np.uint8)
    t = RandomLowLight(seed=0)
    isp._LUT_CACHE.clear()
    first = [t.transform(dict(img=img, img_id=7, id=i))['img'] for i in range(3)]
    for i in (2, 1, 0):
        isp._LUT_CACHE.clear()
        np.testing.assert_array_equal(
            t.transform(dict(img=img, img_id=7, id=i))['img'], first[i])


def _photo_crops():
    """12 256x192 BGR crops of scikit-image's photos, resized as
    TopdownAffine would feed RandomLowLight."""
    import cv2
    from skimage import data as skdata
    out = []
    for name in ('astronaut', 'coffee', 'rocket', 'chelsea'):
        img = getattr(skdata, name)()[..., ::-1]
        h, w = img.shape[:2]
        for y, x, s in ((0, 0, 1.0), (h // 4, w // 5, 0.6), (h // 2, w // 3, 0.4)):
            ch, cw = int(h * s), int(h * s * 0.75)
            win = img[y:y + ch, x:x + cw]
            out.append(np.ascontiguousarray(
                cv2.resize(win, (192, 256), interpolation=cv2.INTER_AREA)))
    return out


def test_default_crops_unchanged_byte_for_byte():
    """RandomLowLight at 'default' on 256x192 photo crops, two seeds, two
    instances an image: sha256 of the outputs as the transform and isp.py
    made them at e7ea42b (before the per-sample speed work)."""
    import hashlib
    h = hashlib.sha256()
    crops = _photo_crops()
    for seed in (0, 1):
        t = RandomLowLight(seed=seed)
        for i, c in enumerate(crops):
            for inst in (0, 1):
                h.update(t.transform(dict(img=c, img_id=i, id=inst))['img'].tobytes())
    assert h.hexdigest() == \
        '337c918c3936bfec4483f679590769328fc0e490e8331d6079c40a81b66fe39a'


def test_building_the_transform_builds_the_noise_pool(monkeypatch):
    # in the process that builds the pipeline, so that forked dataloader
    # workers share one copy; the outputs are those of a pool built later
    monkeypatch.setattr(isp, '_POOL', [])
    t = RandomLowLight(seed=3)
    assert len(isp._POOL) == 2 and isp._POOL[0].size == isp._POOL_SIZE
    early = isp._POOL[0]
    img = np.random.default_rng(0).integers(0, 256, (32, 24, 3)).astype(np.uint8)
    out = t.transform(dict(img=img, img_id=7, id=1))['img']
    assert isp._POOL[0] is early
    monkeypatch.setattr(isp, '_POOL', [])
    p = isp.sample_params(isp.derive_rng(3, 7))
    assert np.array_equal(out, isp.apply(img, p, isp.derive_rng(3, 7, 1, 'noise'), 'bgr'))
