"""Calibration of the ISP to a target's statistics, and the arid presets.

Expected values never come from the code under test: targets are frames
made with a known ISP setting (or ARID's published constants), and the
twins' per-channel mean and std are computed here with plain numpy.
"""
import json
import os.path as osp

import cv2
import numpy as np
import pytest

from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import calibrate as cal
from lowlight_mm.lowlight import isp
from lowlight_mm.lowlight import stats as st

# A camera unlike the 'arid' preset's start: brighter, warmer, noisier.
KNOWN = dict(darkness='loguniform', darkness_range=(0.03, 0.12), black=0.003,
             tint=(1.15, 1.0, 0.88), chroma_nr=9, shot_range=(1.5e-3, 1.5e-2))


def _day(seed, n, h=96, w=128):
    """COCO-like day images: blurred colour blobs over a textured ground."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        img = np.empty((h, w, 3), np.uint8)
        img[:] = rng.integers(60, 200, 3)
        for _ in range(8):
            c = tuple(int(v) for v in rng.integers(0, 256, 3))
            cv2.circle(img, (int(rng.integers(0, w)), int(rng.integers(0, h))),
                       int(rng.integers(6, 40)), c, -1)
        img = cv2.GaussianBlur(img, (0, 0), 1.5)
        img = np.clip(img + rng.normal(0, 4, img.shape), 0, 255).astype(np.uint8)
        out.append(img)
    return out


def _numpy_mean_std(frames):
    px = np.concatenate([f.reshape(-1, 3) for f in frames]).astype(np.float64) / 255
    return px.mean(axis=0), px.std(axis=0)


def _twins(images, preset, ranges, seed=0):
    """What the converter makes: image i keyed by (seed, i)."""
    return [isp.synthesize(im, seed, i, preset=preset, **ranges)[0]
            for i, im in enumerate(images)]


def _fit_twins(images, ranges, seed, keys):
    """The fit's twins, made here: image i under ``ranges`` of 'arid', drawn
    from ``(seed, keys[i])`` and its noise from ``(seed, keys[i], 'noise')``,
    at most 256 px a side (INTER_AREA) as the fit sees them."""
    full = isp.resolve_ranges('arid', **ranges)
    out = []
    for key, im in zip(keys, images):
        s = 256 / max(im.shape[:2])
        if s < 1:
            im = cv2.resize(im, (round(im.shape[1] * s), round(im.shape[0] * s)),
                            interpolation=cv2.INTER_AREA)
        p = isp.sample_params(isp.derive_rng(seed, *key), **full)
        out.append(isp.apply(im, p, isp.derive_rng(seed, *key, 'noise')))
    return out


@pytest.fixture(scope='module')
def round_trip():
    """20 target frames of 20 day images through KNOWN; the fit on those and
    12 more day images of the same kind, with other seeds (other draws of
    darkness, gamma and noise)."""
    day = _day(1, 32)
    target_frames = _twins(day[:20], 'default', KNOWN, seed=7)
    target = st.image_stats(target_frames, noise_bins=8)
    res = cal.calibrate(target, day, preset='arid', seed=0, spread=2.0, max_iter=5)
    return dict(target_frames=target_frames, target=target, sources=day, res=res)


def _covered_sigma(frames):
    """Noise curve (8 bins), NaN where a bin holds under 3 % of the flat
    pixels."""
    nc = st.noise_level_curve(frames, bins=8)
    sigma = nc['sigma'].copy()
    sigma[nc["count"] < 0.03 * nc["count"].sum()] = np.nan
    return sigma


def test_round_trip_meets_the_tolerances(round_trip):
    """Twins made as the converter makes them (seed 3) meet the goals
    against the target frames: mean 10 %, std 15 % per channel (plain
    numpy), noise curve 25 % on the bins both cover (the estimator is
    tested on known noise in test_stats.py)."""
    res = round_trip['res']
    t_mean, t_std = _numpy_mean_std(round_trip['target_frames'])
    twins = _twins(round_trip['sources'], 'arid', res['ranges'], seed=3)
    m, s = _numpy_mean_std(twins)
    assert np.all(np.abs(m / t_mean - 1) <= 0.10), (m, t_mean)
    assert np.all(np.abs(s / t_std - 1) <= 0.15), (s, t_std)
    a, b = _covered_sigma(twins), _covered_sigma(round_trip['target_frames'])
    shared = np.isfinite(a) & np.isfinite(b)
    assert shared.sum() >= 3
    np.testing.assert_allclose(a[shared], b[shared], rtol=0.25)
    assert res['within'] == dict(mean=True, std=True, noise=True)
    # The noise was fitted (the 'arid' start is 5x quieter than KNOWN).
    assert res['ranges']['shot_range'][0] > 2 * isp.PRESETS['arid']['shot_range'][0]


def test_fit_is_deterministic(round_trip):
    def fit():
        return cal.calibrate(round_trip['target'], round_trip['sources'][:8],
                             preset='arid', seed=0, spread=2.0, max_iter=2)
    a, b = fit(), fit()
    assert a['ranges'] == b['ranges'] and a['errors'] == b['errors']
    json.dumps(a)  # JSON-ready for the manifest


def test_pooled_seeds_fit_the_pooled_twins(round_trip):
    """seeds=[0, 1, 2] fits the twins of all three seeds together: the
    reported twin statistics are the plain-numpy mean and std of every
    seed's twins under the fitted ranges; seeds=[s] is seed=s."""
    sources, target = round_trip['sources'][:6], round_trip['target']
    res = cal.calibrate(target, sources, preset='arid', seeds=[0, 1, 2], spread=2.0,
                        max_iter=2, fit_noise=False)
    keys = [('calibrate', i) for i in range(len(sources))]
    m, s = _numpy_mean_std([t for seed in range(3)
                            for t in _fit_twins(sources, res['ranges'], seed, keys)])
    np.testing.assert_allclose(res['twin']['mean'], m, rtol=1e-6)
    np.testing.assert_allclose(res['twin']['std'], s, rtol=1e-6)
    assert res['seeds'] == [0, 1, 2]
    one = cal.calibrate(target, sources, preset='arid', seed=1, spread=2.0, max_iter=2,
                        fit_noise=False)
    same = cal.calibrate(target, sources, preset='arid', seeds=[1], spread=2.0, max_iter=2,
                         fit_noise=False)
    assert one['ranges'] == same['ranges'] and one['twin'] == same['twin']
    with pytest.raises(ValueError, match='at least one seed'):
        cal.calibrate(target, sources, seeds=[])


def test_target_without_noise_curve_keeps_the_noise():
    res = cal.calibrate(dict(mean=[0.06, 0.05, 0.05], std=[0.07, 0.06, 0.06]),
                        _day(4, 8), preset='arid', max_iter=2)
    assert 'shot_range' not in res['ranges'] and res['errors']['noise'] is None
    with pytest.raises(ValueError, match='at least one source'):
        cal.calibrate('arid', [])


def test_fit_vector_ranges_by_hand():
    """A preset with darkness (0.01, 0.04), black 0.002: the centre is 0.02
    and the black point 0.1 of it; spread 3 gives (0.0066667, 0.06); a
    noise factor 4 scales the shot range by 4; the black point is capped at
    0.05 and the darkness range at 1; a target preset's exposure goes off."""
    base = dict(darkness_range=(0.01, 0.04), black=0.002, tint=(1.2, 1.0, 0.8), chroma_nr=9,
                shot_range=(1e-3, 1e-2), exposure=(0.06, 0.05, 0.05, 1.2))
    v = cal.FitVector.start(base)
    assert v.log_c == pytest.approx(np.log(0.02)) and v.beta == pytest.approx(0.1)
    assert v.ranges(base, 3.0, with_noise=False) == dict(
        darkness='loguniform', darkness_range=(0.0066667, 0.06), black=0.002,
        tint=(1.2, 1.0, 0.8), chroma_nr=9, exposure=())
    r = v.with_(log_a=np.log(4.0), beta=2.0, log_c=np.log(0.5)).ranges(base, 3.0, True)
    assert r['shot_range'] == (0.004, 0.04) and r['black'] == 0.05
    assert r['darkness_range'] == (0.16667, 1.0)
    assert 'exposure' not in v.ranges(dict(base, exposure=()), 3.0, False)


def test_tint_and_noise_steps_by_hand():
    """Target means (0.2, 0.1, 0.1) on twins at (0.1, 0.1, 0.1), gamma 2:
    the channels' log ratios to the overall one are (log 2, 0, 0) - log 4/3;
    the full power-law step (gamma x that) halved and centred is
    (2/3, -1/3, -1/3) log 2. Twin noise half the target's on every shared
    bin: the shot noise goes up 4x (std ~ sqrt)."""
    v = cal.FitVector(log_c=-3.0, beta=0.1, log_tint=np.zeros(3))
    err = dict(noise=[-0.5, None, -0.5])
    out = cal._tint_and_noise_step(v, dict(mean=[0.1, 0.1, 0.1]), err,
                                   np.array([0.2, 0.1, 0.1]), 2.0, with_noise=True)
    np.testing.assert_allclose(out.log_tint, np.log(2) * np.array([2, -1, -1]) / 3)
    assert out.log_a == pytest.approx(np.log(4.0)) and (out.log_c, out.beta) == (-3.0, 0.1)
    same = cal._tint_and_noise_step(v, dict(mean=[0.1, 0.1, 0.1]), err,
                                    np.array([0.2, 0.1, 0.1]), 2.0, with_noise=False)
    assert same.log_a == 0.0


@pytest.fixture(scope='module')
def toy_val():
    """The toy val split of make_toy_coco.py's defaults (ids 401-500), at
    half size (pooled statistics barely change; the ISP runs 4x faster)."""
    return [(i + 1, cv2.resize(toy.render_image(0, i).image, None, fx=0.5, fy=0.5,
                               interpolation=cv2.INTER_AREA)) for i in range(400, 500)]


@pytest.mark.parametrize('preset', ['arid', 'arid15'])
def test_arid_presets_match_the_published_statistics(toy_val, preset):
    """Goal: on the toy val split (the presets were fitted on the train
    split), twins' per-channel mean within 10 % of the published one, std
    within 15 % (ARID v1.5's std is v1.0's std/mean ratio times v1.5's
    mean, see isp.ARID_STATS). Pooled over seeds 0-2: the preset is under
    test, not one draw (one seed's 100 twins move the pooled channel means
    by up to 10 %, docs/benchmarks.md)."""
    twins = [isp.synthesize(img, seed, i, preset=preset, channel_order='bgr')[0][..., ::-1]
             for seed in range(3) for i, img in toy_val]
    m, s = _numpy_mean_std(twins)
    pub = isp.ARID_STATS[preset]
    assert np.all(np.abs(m / np.asarray(pub['mean']) - 1) <= 0.10), m
    assert np.all(np.abs(s / np.asarray(pub['std']) - 1) <= 0.15), s


def _gray_ramp():
    levels = (64, 96, 128, 160, 192, 224, 255)
    return levels, np.concatenate([np.full((48, 48, 3), v, np.uint8) for v in levels], axis=1)


def test_chroma_nr_removes_the_magenta_cast_of_the_dark():
    """The cast's cause: raw noise equal in every channel, amplified ~2x in R
    and B by the white balance, then clipped at 0. The 'extreme' preset
    shows it on gray (G 10 %+ below R and B); with chroma_nr the same
    camera stays gray within 3 %."""
    levels, img = _gray_ramp()

    def g_ratio(**over):
        acc = np.zeros((len(levels), 3))
        for i in range(24):
            out, _ = isp.synthesize(img, 0, i, preset='extreme', **over)
            acc += [out[:, 48 * j:48 * (j + 1)].reshape(-1, 3).mean(0)
                    for j in range(len(levels))]
        return acc[:, 1] / ((acc[:, 0] + acc[:, 2]) / 2)

    assert g_ratio()[:4].max() < 0.90
    np.testing.assert_allclose(g_ratio(chroma_nr=9), 1.0, atol=0.03)


def test_arid_keeps_gray_gray_and_shows_noise_in_the_shadows():
    """The fixed-range camera of the old 'arid' ('arid-fixed') with the
    tint off: gray in is gray out (within 4 %, over 24 draws) at every level
    that is not black (mean output G >= 4 of 255), and a flat dark patch is
    visibly noisy (the target preset's gray: test_target_presets.py)."""
    levels, img = _gray_ramp()
    acc = np.zeros((len(levels), 3))
    for i in range(24):
        out, p = isp.synthesize(img, 0, i, preset='arid-fixed', tint=(1.0, 1.0, 1.0))
        acc += [out[:, 48 * j:48 * (j + 1)].reshape(-1, 3).mean(0)
                for j in range(len(levels))]
    acc /= 24
    lit = acc[:, 1] >= 4
    assert lit.sum() >= 4
    np.testing.assert_allclose(acc[lit, 0], acc[lit, 1], rtol=0.04)
    np.testing.assert_allclose(acc[lit, 2], acc[lit, 1], rtol=0.04)
    flat = np.full((96, 96, 3), 100, np.uint8)
    stds = [isp.synthesize(flat, 0, i, preset='arid')[0][8:-8, 8:-8].std()
            for i in range(8)]
    assert np.median(stds) > 1.0  # more than one 8-bit level


@pytest.mark.parametrize('order', ['rgb', 'bgr'])
def test_new_keys_fast_path_matches_reference(order):
    """tint, black and chroma_nr in the fast path and the plain reference,
    noise off: within one level almost everywhere."""
    img = _day(5, 1, 120, 160)[0]
    for i in range(4):
        p = isp.sample_params(isp.derive_rng(5, i), preset='arid')
        p.update(shot=1e-12, read=1e-14, k=0.3)
        fast = isp.apply(img, p, isp.derive_rng(0), channel_order=order)
        ref = isp.apply_reference(img, p, isp.derive_rng(0), channel_order=order)
        d = np.abs(fast.astype(int) - ref.astype(int))
        assert d.mean() < 0.1 and (d <= 1).mean() > 0.98, (i, d.mean())
        f32 = isp.apply(img.astype(np.float32) / 255, p, isp.derive_rng(0), order)
        # float32 vs float64 can flip a raw level in the darkest tones
        assert (np.abs(f32 * 255 - ref) <= 1.5).mean() > 0.999


def test_presets_without_the_new_keys_do_not_get_them():
    for name in ('default', 'mild', 'dark', 'extreme'):
        r = isp.resolve_ranges(name)
        assert not set(r) & set(isp.OPTIONAL_RANGES), name
        assert not set(isp.sample_params(isp.derive_rng(0), preset=name)) & \
            set(isp.OPTIONAL_RANGES)
    with pytest.raises(ValueError, match='black must be in'):
        isp.resolve_ranges('arid', black=1.0)
    with pytest.raises(ValueError, match='tint must be 3 positive'):
        isp.resolve_ranges('arid', tint=(1.0, 0.0, 1.0))


def _assert_fits(m, s, target):
    """Plain-numpy twin statistics within the goals of the target constants."""
    assert np.all(np.abs(m / np.asarray(target['mean']) - 1) <= 0.10), (m, target)
    assert np.all(np.abs(s / np.asarray(target['std']) - 1) <= 0.15), (s, target)


def test_random_low_light_calibrates_at_build_time(tmp_path):
    """The transform's fitted ranges give twins (made here with plain isp
    calls on the fit's keys, measured with numpy) on the target constants,
    which the preset alone misses by far; its record reports those twins."""
    from lowlight_mm.datasets.transforms import RandomLowLight
    d = tmp_path / 'day'
    d.mkdir()
    day = _day(6, 4, 48, 64)
    for i, im in enumerate(day):
        cv2.imwrite(str(d / f'{i}.png'), im[..., ::-1])
    target = dict(mean=[0.07, 0.06, 0.06], std=[0.08, 0.075, 0.07])
    t = RandomLowLight(preset='arid', calibrate_to=target, calibrate_images=str(d),
                       calibrate_frames=4, seed=1)
    keys = [('calibrate', i) for i in range(4)]
    m, s = _numpy_mean_std(_fit_twins(day, t.ranges, 1, keys))
    _assert_fits(m, s, target)
    np.testing.assert_allclose(t.calibration['twin']['mean'], m, rtol=1e-6)
    np.testing.assert_allclose(t.calibration['twin']['std'], s, rtol=1e-6)
    assert t.calibration['within']['mean']
    m0, _ = _numpy_mean_std(_fit_twins(day, {}, 1, keys))
    assert np.abs(m0 / np.asarray(target['mean']) - 1).max() > 0.2, m0
    with pytest.raises(ValueError, match='calibrate_images'):
        RandomLowLight(preset='arid', calibrate_to=target)


def test_converter_records_the_fit(tmp_path):
    """The recorded fit is measured here again (its twins made with plain
    isp calls on the image ids, numpy statistics against the target
    constants), and the twins written are isp's under the recorded ranges,
    not the preset's alone."""
    from lowlight_mm.lowlight.convert import convert_coco_to_night
    root = str(tmp_path)
    toy.make_split(root, 'val', 4, seed=3)
    ann = osp.join(root, 'annotations', 'toy_val.json')
    target = dict(mean=[0.07, 0.06, 0.06], std=[0.08, 0.075, 0.07])
    def run(**kw):
        return convert_coco_to_night(ann, osp.join(root, 'images', 'val'),
                                     osp.join(root, 'night.json'), osp.join(root, 'night'),
                                     backend_cfg=dict(preset='arid'), calibrate_to=target,
                                     calibrate_frames=4, progress=False, log=None, **kw)
    assert run().n_ok == 4
    # --resume refits to the same ranges, so the run's signature matches.
    again = run(resume=True)
    assert again.skipped == 4 and again.processed == 0
    with open(osp.join(root, 'night.json')) as f:
        info = json.load(f)['info']['night_synthesis']
    with open(osp.join(root, 'night', 'calibration.json')) as f:
        record = json.load(f)
    assert info['calibration'] == record
    fitted = record['ranges']
    for k, v in fitted.items():  # the ranges used are the fitted ones
        assert info['ranges'][k] == v, k
    with open(ann) as f:
        images = json.load(f)['images']
    day = [cv2.imread(osp.join(root, 'images', 'val', im['file_name'])) for im in images]
    m, s = _numpy_mean_std(_fit_twins([d[..., ::-1] for d in day], fitted, 0,
                                      [(im['id'], ) for im in images]))
    _assert_fits(m, s, target)
    np.testing.assert_allclose(record['twin']['mean'], m, rtol=1e-6)
    np.testing.assert_allclose(record['twin']['std'], s, rtol=1e-6)
    np.testing.assert_allclose(record['errors']['mean'], m / target['mean'] - 1, atol=1e-6)
    for im, d in zip(images, day):
        got = cv2.imread(osp.join(root, 'night', im['file_name'])).astype(int)
        fit_twin, preset_twin = (isp.synthesize(d, 0, im['id'], preset='arid',
                                                channel_order='bgr', **r)[0]
                                 for r in (fitted, {}))
        # a JPEG of the fitted twin, far from the preset's own
        d_fit, d_preset = (np.abs(got - t.astype(int)).mean() for t in (fit_twin, preset_twin))
        assert d_fit < 0.5 * d_preset, (im['file_name'], d_fit, d_preset)


def test_converter_fits_pooled_seeds_and_writes_the_run_seed(tmp_path):
    """calibrate_seeds=2 at seed 5 fits seeds 5 and 6 pooled (recorded), and
    the twins written are still seed 5's under the fitted ranges."""
    from lowlight_mm.lowlight.convert import NightConversionError, convert_coco_to_night
    root = str(tmp_path)
    toy.make_split(root, 'val', 3, seed=4)
    ann = osp.join(root, 'annotations', 'toy_val.json')
    target = dict(mean=[0.07, 0.06, 0.06], std=[0.08, 0.075, 0.07])

    def run(n):
        return convert_coco_to_night(ann, osp.join(root, 'images', 'val'),
                                     osp.join(root, f'night{n}.json'), osp.join(root, f'night{n}'),
                                     backend_cfg=dict(preset='arid'), calibrate_to=target,
                                     calibrate_frames=3, calibrate_seeds=n, seed=5,
                                     progress=False, log=None)
    assert run(2).n_ok == 3
    with open(osp.join(root, 'night2', 'calibration.json')) as f:
        record = json.load(f)
    assert record['seeds'] == [5, 6]
    with open(ann) as f:
        im = json.load(f)['images'][0]
    day = cv2.imread(osp.join(root, 'images', 'val', im['file_name']))
    want = isp.synthesize(day, 5, im['id'], preset='arid', channel_order='bgr',
                          **record['ranges'])[0]
    other = isp.synthesize(day, 6, im['id'], preset='arid', channel_order='bgr',
                           **record['ranges'])[0]
    got = cv2.imread(osp.join(root, 'night2', im['file_name'])).astype(int)
    # the written twin is a JPEG of seed 5's twin (its noise and darkness),
    # not seed 6's
    d5, d6 = (np.abs(got - t.astype(int)).mean() for t in (want, other))
    assert d5 < 0.5 * d6, (d5, d6)
    with pytest.raises(NightConversionError, match='calibrate_seeds must be >= 1'):
        run(0)
