"""The ISP low-light chain: ranges, determinism, physics, fast == reference."""
import json
import math
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from lowlight_mm.lowlight import isp


def _img(seed=0, h=64, w=48):
    rng = np.random.default_rng(seed)
    img = np.clip(rng.normal(120, 60, (h, w, 3)), 0, 255).astype(np.uint8)
    img[:8] = 255  # saturated rows exercise the highlight protection
    img[8:12] = (250, 30, 30)
    return img


def _quiet(params):
    return dict(params, shot=0.0, read=0.0)


def test_sampled_params_stay_in_ranges():
    ps = [isp.sample_params(isp.derive_rng(0, i)) for i in range(600)]
    arr = {k: np.array([p[k] for p in ps]) for k in
           ('gamma', 'rgb_gain', 'red_gain', 'blue_gain', 'k', 'shot', 'read',
            'bits')}
    assert arr['gamma'].min() >= 2.0 and arr['gamma'].max() <= 3.5
    assert arr['red_gain'].min() >= 1.9 and arr['red_gain'].max() <= 2.4
    assert arr['blue_gain'].min() >= 1.5 and arr['blue_gain'].max() <= 1.9
    inv = 1 / arr['rgb_gain']
    assert inv.min() >= 0.5 - 1e-12 and inv.max() <= 1.1 + 1e-12
    assert abs(inv.mean() - 0.8) < 0.02 and abs(inv.std() - 0.1) < 0.02
    assert arr['k'].min() >= 0.01 and arr['k'].max() <= 0.4
    assert arr['shot'].min() >= 1e-4 and arr['shot'].max() <= 0.012
    # log read = 2.18 log shot + 1.20 + N(0, 0.26)
    resid = np.log(arr['read']) - (2.18 * np.log(arr['shot']) + 1.20)
    assert abs(resid.mean()) < 0.04 and abs(resid.std() - 0.26) < 0.03
    # log-uniform shot: log shot is uniform over its interval
    ls = np.log(arr['shot'])
    mid = (math.log(1e-4) + math.log(0.012)) / 2
    assert abs(ls.mean() - mid) < 0.15
    assert set(arr['bits'].tolist()) == {12, 14, 16}
    for p in ps[:50]:
        m = np.array(p['rgb2cam'])
        np.testing.assert_allclose(m.sum(axis=1), 1.0, atol=1e-12)
    json.dumps(ps[0])  # JSON-serialisable, for the manifest


def test_truncnorm_darkness_and_presets():
    ks = np.array([isp.sample_params(isp.derive_rng(1, i), darkness='truncnorm',
                                     darkness_mean_std=(0.1, 0.05))['k']
                   for i in range(400)])
    assert ks.min() >= 0.01 and ks.max() <= 0.4
    assert abs(ks.mean() - 0.1) < 0.01
    mild = [isp.sample_params(isp.derive_rng(2, i), preset='mild')['k']
            for i in range(100)]
    lo, hi = isp.PRESETS['mild']['darkness_range']
    assert min(mild) >= lo and max(mild) <= hi
    ext = isp.resolve_ranges('extreme')
    assert ext['darkness_range'][1] < isp.DEFAULT_RANGES['darkness_range'][0] * 10
    with pytest.raises(ValueError, match='unknown low-light preset'):
        isp.resolve_ranges('night')
    with pytest.raises(ValueError, match=r"unknown low-light range key.*'k_range'"):
        isp.resolve_ranges(k_range=(0.1, 0.2))
    with pytest.raises(ValueError, match='darkness_range must satisfy'):
        isp.resolve_ranges(darkness_range=(0.5, 0.1))


def test_derive_rng_is_keyed_and_stable_across_processes():
    a = isp.sample_params(isp.derive_rng(3, 'img_001.jpg', 7))
    b = isp.sample_params(isp.derive_rng(3, 'img_001.jpg', 7))
    c = isp.sample_params(isp.derive_rng(3, 'img_001.jpg', 8))
    d = isp.sample_params(isp.derive_rng(4, 'img_001.jpg', 7))
    assert a == b and a != c and a != d
    # String keys must not go through Python's salted hash(): another
    # process with another PYTHONHASHSEED draws the same numbers.
    code = ('import lowlight_mm.lowlight.isp as m;'
            'print(repr(m.derive_rng(3,"img_001.jpg",7).random()))')
    env = dict(os.environ, PYTHONHASHSEED='12345')
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert float(out) == isp.derive_rng(3, 'img_001.jpg', 7).random()


def test_derive_rng_is_numpys_generator_of_the_key_ints():
    """derive_rng seeds PCG64 with words made in Python from the
    SeedSequence's pool: the generator is numpy's own default_rng of the
    keys' ints (its SeedSequence's conversion and generate_state), for
    small, 64-bit, string, bool and zero keys."""
    rng = np.random.default_rng(0)
    for i in range(300):
        keys = [int(rng.integers(0, 2**31)), int(rng.integers(0, 2**63)), 'noise',
                f'img_{i}.jpg', True, 0][:1 + i % 6]
        seed = int(rng.integers(0, 2**40)) if i % 3 else 0
        ours = isp.derive_rng(seed, *keys)
        ref = np.random.default_rng([isp._key_int(k) for k in [seed] + keys])
        assert ours.bit_generator.state == ref.bit_generator.state
        assert ours.integers(0, 2**62, 4).tolist() == ref.integers(0, 2**62, 4).tolist()


@pytest.mark.parametrize('order', ['rgb', 'bgr'])
def test_fast_path_matches_reference_without_noise(order):
    img = _img(1)
    for i in range(6):
        p = _quiet(isp.sample_params(isp.derive_rng(5, i)))
        fast = isp.apply(img, p, isp.derive_rng(0), channel_order=order)
        ref = isp.apply_reference(img, p, isp.derive_rng(0), channel_order=order)
        assert fast.shape == img.shape and fast.dtype == np.uint8
        d = np.abs(fast.astype(int) - ref.astype(int))
        # float32 vs float64 can flip a raw quantisation level; the gamma
        # curve amplifies that in the darkest tones only.
        assert d.mean() < 0.1, (i, d.mean())
        assert (d <= 1).mean() > 0.98, (i, (d <= 1).mean())


@pytest.mark.parametrize('bits', [8, 12, 16, 20, 24])
def test_every_bit_depth_matches_reference(bits):
    """uint8 input takes the fused 16-bit path up to 16 bits, the float one above."""
    img = _img(5)
    p = dict(_quiet(isp.sample_params(isp.derive_rng(11, bits))), bits=bits)
    fast = isp.apply(img, p, isp.derive_rng(0))
    ref = isp.apply_reference(img, p, isp.derive_rng(0))
    d = np.abs(fast.astype(int) - ref.astype(int))
    assert d.mean() < 0.1 and (d <= 1).mean() > 0.98, (bits, d.mean())


def test_uint8_noise_matches_reference_statistics():
    """With noise on, the fast uint8 path and the reference differ only in the
    noise draw: on a flat patch their means and spreads agree."""
    img = np.full((128, 128, 3), 140, np.uint8)
    p = isp.sample_params(isp.derive_rng(12, 0))
    p.update(k=0.2, shot=0.01, read=1e-3, bits=12)
    fast = isp.apply(img, p, isp.derive_rng(1)).astype(np.float64)
    ref = isp.apply_reference(img, p, isp.derive_rng(2)).astype(np.float64)
    for c in range(3):
        assert fast[..., c].mean() == pytest.approx(ref[..., c].mean(), rel=0.02)
        assert fast[..., c].std() == pytest.approx(ref[..., c].std(), rel=0.05)
    assert fast.std() > 1.0  # the noise is really there


def test_bgr_is_the_channel_flip_of_rgb():
    img = _img(2)
    p = _quiet(isp.sample_params(isp.derive_rng(6, 0)))
    rgb = isp.apply(img, p, isp.derive_rng(0), 'rgb')
    bgr = isp.apply(np.ascontiguousarray(img[..., ::-1]), p, isp.derive_rng(0),
                    'bgr')
    assert np.abs(rgb.astype(int) - bgr[..., ::-1].astype(int)).max() <= 1


def test_float_path_matches_reference():
    img = _img(3).astype(np.float32) / 255
    p = _quiet(isp.sample_params(isp.derive_rng(7, 0)))
    fast = isp.apply(img, p, isp.derive_rng(0))
    ref = isp.apply_reference(img, p, isp.derive_rng(0))
    assert fast.dtype == np.float32 and fast.shape == img.shape
    assert np.abs(fast - ref).mean() < 1e-3
    assert fast.min() >= 0 and fast.max() <= 1


def test_apply_keeps_input_and_rejects_bad_images():
    img = _img(4)
    before = img.copy()
    out, params = isp.synthesize(img, 0, 42)
    assert np.array_equal(img, before)
    assert out.shape == img.shape
    out2, params2 = isp.synthesize(img, 0, 42)
    assert params == params2 and np.array_equal(out, out2)
    out3, _ = isp.synthesize(img, 0, 43)
    assert not np.array_equal(out, out3)
    with pytest.raises(ValueError, match=r'expected an \(H, W, 3\) image'):
        isp.apply(img[..., 0], params, isp.derive_rng(0))
    with pytest.raises(ValueError, match='uint8 or float32'):
        isp.apply(img.astype(np.int32), params, isp.derive_rng(0))
    with pytest.raises(ValueError, match='channel_order'):
        isp.apply(img, params, isp.derive_rng(0), channel_order='rbg')


def test_mean_intensity_falls_with_k():
    """Without noise the chain is linear between the two gamma steps, so the
    output scales as k ** (1 / gamma)."""
    img = np.random.default_rng(0).uniform(0.2, 0.7, (32, 32, 3)).astype(np.float32)
    base = _quiet(isp.sample_params(isp.derive_rng(8, 0)))
    base['bits'] = 16
    means = {}
    for k in (0.4, 0.2, 0.1, 0.05, 0.01):
        out = isp.apply(img, dict(base, k=k), isp.derive_rng(0))
        means[k] = out.mean()
    ks = sorted(means)
    assert all(means[a] < means[b] for a, b in zip(ks, ks[1:]))
    for k in ks[:-1]:
        expected = (k / 0.4) ** (1 / base['gamma'])
        assert means[k] / means[0.4] == pytest.approx(expected, rel=0.03)


def test_noise_variance_follows_shot_and_read():
    """On flat patches, with the colour steps made linear and identity, the
    output variance is x * shot + read."""
    shot, read = 0.01, 2e-4
    p = dict(gamma=1.0, rgb_gain=1.0, red_gain=1.0, blue_gain=1.0,
             rgb2cam=np.eye(3).tolist(), k=1.0, shot=shot, read=read, bits=24)
    xs, vs = [], []
    for level in (0.1, 0.25, 0.4, 0.55):
        flat = np.full((200, 200, 3), level, np.float32)
        x = float(isp.inverse_tonemap(np.float64(level)))  # linear value
        out = isp.apply(flat, p, isp.derive_rng(9, level))
        xs.append(x)
        vs.append(out.var())
        assert out.mean() == pytest.approx(x, abs=2e-3)
        assert out.var() == pytest.approx(x * shot + read, rel=0.05)
    slope, intercept = np.polyfit(xs, vs, 1)
    assert slope == pytest.approx(shot, rel=0.06)
    assert intercept == pytest.approx(read, rel=0.5, abs=1e-4)


def test_pooled_noise_is_standard_normal_and_long_draws_work():
    n = isp.normal_noise(isp.derive_rng(0), 200_000)
    assert n.dtype == np.float32 and n.shape == (200_000, )
    assert abs(n.mean()) < 0.01 and abs(n.std() - 1) < 0.01
    m = isp.normal_noise(isp.derive_rng(1), 200_000)
    assert not np.array_equal(n, m)
    assert abs(np.corrcoef(n, m)[0, 1]) < 0.02
    big = isp.normal_noise(isp.derive_rng(2), 5_000_000)  # > half the pool
    assert big.shape == (5_000_000, ) and abs(big.std() - 1) < 0.01
    img = np.full((1200, 1500, 3), 128, np.uint8)  # 5.4M values
    out, _ = isp.synthesize(img, 0, 1)
    assert out.shape == img.shape


def test_darkening_is_visible_and_geometry_kept():
    img = _img(5, 96, 80)
    outs = [isp.synthesize(img, 0, i)[0] for i in range(20)]
    assert all(o.shape == img.shape for o in outs)
    # Every sample is darker than the input (k <= 0.4).
    assert max(o.mean() for o in outs) < img.mean()


@pytest.mark.parametrize('gamma', [2.0, 2.61, 3.5])
def test_output_lut_is_the_rounded_gamma_curve(gamma):
    lut = isp._output_lut(gamma)
    x = np.arange(1 << 16) / 65535.0
    exact = np.floor(255.0 * x ** (1.0 / gamma) + 0.5)
    d = np.abs(lut.astype(float) - exact)
    assert lut.shape == (65536,) and lut.dtype == np.uint8
    assert lut[0] == 0 and lut[-1] == 255
    assert d.max() <= 1 and (d == 0).mean() > 0.999


@pytest.mark.parametrize('gamma', [2.0, 2.61, 3.5])
def test_output_lut_built_in_parts_equals_one_build(gamma):
    """The LUT is built up to the index an image needs, and extended by a
    later call: each part equals the whole table built in one pass."""
    t = np.multiply(isp._log_index(), np.float32(1.0 / gamma))
    cv2.exp(t, t)
    whole = cv2.convertScaleAbs(t, alpha=255.0).reshape(-1)
    isp._LUT_CACHE.clear()
    for top in (0, 255, 300, 4095, 20000, 65535):
        lut = isp._output_lut(gamma, top)
        np.testing.assert_array_equal(lut[:top + 1], whole[:top + 1], err_msg=str(top))


def _gray_ramp(levels=(200, 230, 250, 255), size=48):
    """(size, size * len(levels), 3) uint8: one flat gray patch per level."""
    return np.concatenate([np.full((size, size, 3), v, np.uint8)
                           for v in levels], axis=1)


@pytest.mark.parametrize('seed', range(6))
def test_clipped_white_stays_neutral(seed):
    """A saturated gray (255) must come out gray, as 250 does: the protected
    inverse gains of unprocessing must be undone, not the plain gains
    applied (which turned 255 magenta, e.g. (234, 122, 195)). Darker grays
    are not asserted: with noise, the per-channel gains and the concave
    gamma give darker grays (250 included, by a few percent at some seeds) a
    physical colour cast."""
    img = _gray_ramp((250, 255))
    out, _ = isp.synthesize(img, seed, 0, channel_order='rgb')
    for i, v in enumerate((255, )):
        r, g, b = out[:, 48:].reshape(-1, 3).mean(axis=0)
        assert abs(r - g) <= 0.03 * g and abs(b - g) <= 0.03 * g, (v, r, g, b)


@pytest.mark.parametrize('order', ['rgb', 'bgr'])
def test_clipped_white_stays_neutral_without_noise_in_both_paths(order):
    img = _gray_ramp((240, 250, 253, 255), size=8)
    for i in range(6):
        p = _quiet(isp.sample_params(isp.derive_rng(i, 0)))
        for f in (isp.apply, isp.apply_reference):
            out = f(img, p, isp.derive_rng(0), channel_order=order)
            white = out[:, -8:].reshape(-1, 3).astype(int)
            # ... and the ramp stays monotone into the clipped white (the
            # protected gains are undone exactly, so no jump at 255).
            g_means = [out[:, 8 * j:8 * (j + 1), 1].mean() for j in range(4)]
            assert all(a <= b for a, b in zip(g_means, g_means[1:])), (f, i, g_means)
            g = white[:, 1]
            assert (np.abs(white[:, 0] - g) <= 0.03 * g + 1).all(), (f, i, white[0])
            assert (np.abs(white[:, 2] - g) <= 0.03 * g + 1).all(), (f, i, white[0])
        fimg = img.astype(np.float32) / 255
        for f in (isp.apply, isp.apply_reference):
            white = f(fimg, p, isp.derive_rng(0), channel_order=order)[:, -8:]
            np.testing.assert_allclose(white[..., 0], white[..., 1], rtol=0.03)
            np.testing.assert_allclose(white[..., 2], white[..., 1], rtol=0.03)


def test_inverse_tonemap_inverts_the_smoothstep():
    """Closed form: the tone curve is smoothstep s(x) = 3x^2 - 2x^3; its
    inverse on [0, 1] is 0.5 - sin(asin(1 - 2y) / 3)."""
    x = np.linspace(0.0, 1.0, 1001)
    y = 3 * x ** 2 - 2 * x ** 3
    np.testing.assert_allclose(isp.inverse_tonemap(y), x, atol=1e-7)
    # and hand-worked points: s(0.5) = 0.5, s(0.25) = 0.15625
    assert isp.inverse_tonemap(np.float64(0.15625)) == pytest.approx(0.25)
    assert isp.inverse_tonemap(np.float64(0.5)) == pytest.approx(0.5)


def test_gains_and_highlight_mask_follow_brooks():
    """Brooks et al. (unprocess.py): inverse gains (1/red, 1, 1/blue) / rgb_gain;
    mask ((gray - 0.9) / 0.1)^2 above 0.9, 0 below; protected gains
    max(mask + (1 - mask) * inv, inv)."""
    p = dict(rgb_gain=1.25, red_gain=2.0, blue_gain=1.6)
    inv = np.array([1 / 2.0, 1.0, 1 / 1.6]) / 1.25
    np.testing.assert_allclose(1.0 / isp._gains(p), inv, rtol=1e-12)
    gray = np.array([0.0, 0.5, 0.9, 0.95, 0.99, 1.0])
    np.testing.assert_allclose(isp._highlight_mask(gray),
                               [0, 0, 0, 0.25, 0.81, 1.0], atol=1e-12)
    safe = isp._safe_inverse_gains(gray[:, None], p)
    np.testing.assert_allclose(safe[0], inv, rtol=1e-12)
    np.testing.assert_allclose(safe[3], 0.25 + 0.75 * inv, rtol=1e-12)
    np.testing.assert_allclose(safe[-1], 1.0, rtol=1e-12)


def _fast_bound(params, ref):
    """Per-pixel bound on |fast - reference| (8-bit levels), noise off.

    The fast uint8 path differs from the reference in two roundings of the
    linear output value before the gamma: the output LUT's 16-bit index
    (``+- 0.5 / 65535``) and a raw quantisation level that float32 may round
    the other way (``+- 1 / levels`` in each camera channel, which the
    white balance and inverse CCM carry into at most ``max_i sum_j |M_ij|``
    times that, M = inv(rgb2cam) diag(gains)). A reference output ``r``
    stands for a linear value within ``((r -+ 0.5) / 255) ** gamma``; the
    bound is the spread of ``255 * lin ** (1 / gamma)`` over that interval
    widened by both roundings, plus one level for the final rounding.
    """
    g = params['gamma']
    m = np.linalg.inv(np.asarray(params['rgb2cam'])) * isp._gains(params)[None]
    delta = 0.5 / 65535 + np.abs(m).sum(axis=1).max() / (2.0 ** params['bits'] - 1)
    r = ref.astype(np.float64)
    hi = np.minimum(((r + 0.5) / 255) ** g + delta, 1.0)
    lo = np.maximum(((np.maximum(r - 0.5, 0)) / 255) ** g - delta, 0.0)
    return 255 * (hi ** (1 / g) - lo ** (1 / g)) + 1


@pytest.mark.parametrize('order', ['rgb', 'bgr'])
def test_fast_path_max_difference_is_bounded(order):
    """Noise off, every pixel of the fast path lies within the bound derived
    from its two documented roundings (:func:`_fast_bound`); in mid-tones
    (reference 64..250) that bound is one or two levels. The float path
    (no LUT) agrees to float32 precision."""
    img = _img(1)
    for i in range(6):
        p = _quiet(isp.sample_params(isp.derive_rng(5, i)))
        for bits in (24, 16, 12):
            q = dict(p, bits=bits)
            fast = isp.apply(img, q, isp.derive_rng(0), channel_order=order)
            ref = isp.apply_reference(img, q, isp.derive_rng(0),
                                      channel_order=order)
            d = np.abs(fast.astype(int) - ref.astype(int))
            bound = _fast_bound(q, ref)
            assert (d <= bound).all(), (i, bits, d.max(), bound[d > bound])
            mid = (ref >= 64) & (ref <= 250)
            assert d[mid].max() <= 2, (i, bits, d[mid].max())
        fimg = img.astype(np.float32) / 255
        q = dict(p, bits=24)
        fast = isp.apply(fimg, q, isp.derive_rng(0), channel_order=order)
        ref = isp.apply_reference(fimg, q, isp.derive_rng(0), channel_order=order)
        # float32 roundoff before the gamma, whose slope is unbounded at 0:
        # 16 ulps (2**-19) of the largest term of the inverse CCM sums, whose
        # terms are at most k * sum_j |M_ij| (camera values <= k).
        g = q['gamma']
        m = np.linalg.inv(np.asarray(q['rgb2cam'])) * isp._gains(q)[None]
        delta = 2.0 ** -19 * np.abs(m).sum(axis=1).max() * q['k']
        r = ref.astype(np.float64)
        bound = (np.minimum(r ** g + delta, 1) ** (1 / g)
                 - np.maximum(r ** g - delta, 0) ** (1 / g)) + 1e-5
        d = np.abs(fast - ref)
        assert (d <= bound).all(), (i, d.max(), bound[d > bound])
        assert d[r > 0.25].max() < 1e-4, (i, d[r > 0.25].max())


def _saturated_images():
    """Pure primaries, secondaries, white and black (24x64 each colour
    band), flat and with texture: the raw values of a camera matrix with
    negative entries go below zero, and bright ones reach the top level."""
    rng = np.random.default_rng(7)
    cols = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0], [0, 255, 255],
                     [255, 0, 255], [255, 255, 255], [0, 0, 0]], np.uint8)
    flat = np.repeat(np.repeat(cols[None], 24, 0), 8, 1)
    tex = np.clip(flat.astype(int) + rng.integers(-40, 41, flat.shape), 0, 255).astype(np.uint8)
    return [flat, tex, np.concatenate([flat, tex], 0)]


def test_fused_uint8_path_unchanged_where_clips_act():
    """The uint8 path leaves out the noise variance's max(., 0) and the clip
    at the top quantisation level where they cannot change a value: with
    each of Brooks et al.'s four cameras (three have negative matrix
    entries), saturated colours, strong shot noise, read noise near 0
    (negative variances) and k up to 0.9 (values past the top level), at
    12, 14 and 16 bits, the outputs are those of isp.py at e7ea42b (sha256
    made there, before these cuts)."""
    import hashlib
    h = hashlib.sha256()
    for preset, bits in (('default', None), ('extreme', None), ('mild', (12, )),
                         ('default', (16, ))):
        kw = {} if bits is None else dict(bits=bits)
        for seed in range(4):
            for cam in range(4):
                for j, img in enumerate(_saturated_images()):
                    p = isp.sample_params(isp.derive_rng(seed, j), preset=preset, **kw)
                    p.update(rgb2cam=isp.rgb2cam_matrix(np.eye(4)[cam]).tolist(),
                             k=0.3 + 0.2 * seed, shot=0.02, read=1e-7)
                    rng = isp.derive_rng(seed, j, 'noise')
                    for order in ('rgb', 'bgr'):
                        h.update(isp.apply(img, p, rng, order).tobytes())
    assert h.hexdigest() == \
        'a4db0b221a5641b578b603746fe9082de22cce84d6ebdfe73494ad1490b8a9b6'
