"""isp.expose and isp._finish_signed, bit for bit, against plain numpy.

The fast auto-exposure does its per-channel scalars in Python floats, and the
chroma filter's ending blurs out of place; both must give the very values of
the straightforward array code kept here (the same IEEE operations and
reduction orders): ``k``, ``black`` and ``tint`` equal as floats, the twins
equal byte for byte. The reference below is written array by array, with
no buffers, memoisation or scalar shortcuts.
"""
import math

import cv2
import numpy as np
import pytest

from lowlight_mm.lowlight import isp


def _ref_histograms(img, channel_order):
    step = max(1, math.ceil(math.sqrt(img.shape[0] * img.shape[1] / isp._AE_PIXELS)))
    sub = np.ascontiguousarray(img[::step, ::step])
    if sub.dtype != np.uint8:
        sub = cv2.convertScaleAbs(sub, alpha=255.0)
    level_bin = np.repeat(np.arange(isp._AE_BINS), isp._AE_COUNTS)
    h = np.stack([np.bincount(level_bin[sub[..., c].reshape(-1)], minlength=isp._AE_BINS)
                  for c in range(3)]).astype(np.float64)
    h /= max(h[0].sum(), 1.0)
    return h[::-1] if channel_order == 'bgr' else h


def _ref_powf(x, e):
    y = cv2.log(x)
    y *= np.float32(e)
    return cv2.exp(y, y)


def _ref_black_threshold(lin, hist, gamma, cv, mean):
    cdf = np.cumsum(hist)
    top = int(np.searchsorted(cdf, isp._AE_CRUSH))
    bins = np.linspace(0, top, isp._AE_GRID - 1).astype(int)
    grid = np.concatenate([[0.0], lin[bins]])
    d = lin.astype(np.float32)[None] - grid.astype(np.float32)[:, None]
    d = _ref_powf(np.maximum(d, 0.0), 1.0 / gamma)
    h = hist.astype(np.float32)
    m1, m2 = (d @ h).astype(np.float64), (np.square(d) @ h).astype(np.float64)
    lit = m1 > 0
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        ratio = np.where(lit, np.sqrt(np.maximum(m2 / np.square(m1) - 1.0, 0.0)), np.inf)
        a = np.where(lit, (mean / m1) ** gamma, np.inf)
        scale = a / (1.0 + grid * a)
    ratio = np.maximum.accumulate(ratio)
    scale = np.maximum.accumulate(np.where(np.isfinite(scale), scale, np.inf))
    if not (lit[0] and scale[0] <= 1.0):
        return 0.0, 1.0
    j = min(int(np.searchsorted(ratio, cv)), int(np.searchsorted(scale, 1.0, 'right')))
    if j == 0:
        return 0.0, float(scale[0])
    if j >= len(grid):
        return float(grid[-1]), float(scale[-1])
    f = 1.0 if lit[j] else 0.0
    if np.isfinite(ratio[j]) and ratio[j] > ratio[j - 1]:
        f = min(f, (cv - ratio[j - 1]) / (ratio[j] - ratio[j - 1]))
    if np.isfinite(scale[j]) and scale[j] > scale[j - 1]:
        f = min(f, (1.0 - scale[j - 1]) / (scale[j] - scale[j - 1]))
    f = float(np.clip(f, 0.0, 1.0))
    u = float(grid[j - 1] + f * (grid[j] - grid[j - 1]))
    m1u = float(_ref_powf(np.maximum(lin - u, 0.0).astype(np.float32), 1.0 / gamma).reshape(-1)
                @ hist)
    au = (mean / m1u) ** gamma
    return u, float(min(au / (1.0 + u * au), 1.0))


def _ref_noisy_mean(lin, hist, gamma, black, scales, a=None, b=None):
    y = scales[:, None] * lin[None]
    inv_w = 1.0 / (1.0 - black)
    if a is None:
        u = np.maximum((y - black) * inv_w, 0.0)
        return np.einsum('cv,cv->c', hist, u ** (1.0 / gamma))
    sig = np.sqrt(np.maximum(a[:, None] * y + b[:, None], 0.0))
    u = np.maximum((y[..., None] + sig[..., None] * isp._AE_Z - black) * inv_w, 0.0)
    return np.einsum('cv,cvz,z->c', hist, u ** (1.0 / gamma), isp._AE_ZW)


def _ref_noisy_scales(lin, hist, gamma, black, means, s0, params, shot, read, steps=2):
    rgb2cam = np.asarray(params['rgb2cam'], dtype=np.float64)
    gains = isp._gains(params)
    inv = 1.0 / gains
    cam2rgb_g = np.linalg.inv(rgb2cam) * gains[None, :]
    nr = int(params.get('chroma_nr', 0))
    q = 1.0 / (12.0 * (2.0 ** int(params['bits']) - 1) ** 2)
    mu = hist @ lin
    ratio = (rgb2cam @ mu)[None, :] / np.maximum(mu, 1e-12)[:, None]
    goal = np.log(means)
    lo, hi = math.log(s0 * isp._AE_TINT[0]), math.log(s0 * isp._AE_TINT[1])

    def log_mean(x, noisy):
        sc = np.exp(x)
        if not noisy:
            return np.log(np.maximum(_ref_noisy_mean(lin, hist, gamma, black, sc), 1e-12))
        tint = sc / sc.mean()
        p = tint[:, None] * cam2rgb_g
        if nr:
            w2 = np.square(isp.LUMA709 @ p)
            a = shot * (ratio * (w2 * inv)).sum(axis=1) / tint
            b = np.full(3, (read + q) * w2.sum())
        else:
            w2 = np.square(p)
            a = shot * np.einsum('cj,j,cj->c', w2, inv, ratio) / tint
            b = (read + q) * w2.sum(axis=1)
        return np.log(np.maximum(_ref_noisy_mean(lin, hist, gamma, black, sc, a, b), 1e-12))

    def secant(x0, m0, x1, m1):
        dm = m1 - m0
        ok = np.abs(dm) > 1e-9
        slope = np.clip(np.where(ok, (x1 - x0) / np.where(ok, dm, 1.0), gamma), 0.0, 4.0 * gamma)
        return np.clip(x1 + slope * (goal - m1), lo, hi)

    x0 = np.full(3, math.log(s0))
    m0 = log_mean(x0, False)
    x1 = np.clip(x0 + gamma * (goal - m0), lo, hi)
    m1 = log_mean(x1, False)
    x = secant(x0, m0, x1, m1)
    m = log_mean(x, True)
    x_prev, m_prev = x, m
    x = np.clip(x + (x1 - x0) / np.where(np.abs(m1 - m0) > 1e-9, m1 - m0, 1.0 / gamma)
                * (goal - m), lo, hi)
    for _ in range(steps - 1):
        m = log_mean(x, True)
        x, x_prev, m_prev = secant(x_prev, m_prev, x, m), x, m
    return np.exp(x)


def _ref_expose(img, params, channel_order):
    target = params['exposure']
    gamma = float(params['gamma'])
    means = np.asarray(target[:3], np.float64)
    lut = isp._input_lut(gamma).astype(np.float64)
    lin = np.array([lut[a:b].sum() for a, b in
                    zip(isp._AE_EDGES, list(isp._AE_EDGES[1:]) + [256])]) / isp._AE_COUNTS
    hist = _ref_histograms(img, channel_order)
    u, s = _ref_black_threshold(lin, hist.mean(0), gamma, float(target[3]), means.mean())
    black = u * s
    r = float(means.mean() ** (gamma - isp._GAMMA_REF))
    shot, read = float(params['shot']) * r, float(params['read']) * r * r
    scales = _ref_noisy_scales(lin, hist, gamma, black, means, s, params, shot, read)
    tint = np.clip(scales / scales.mean(), *isp._AE_TINT)
    return dict(k=float(min(scales.mean(), 1.0)), black=float(black),
                tint=[float(t) for t in tint], shot=shot, read=read)


def _images():
    rng = np.random.default_rng(0)
    base = cv2.GaussianBlur(rng.integers(0, 256, (96, 80, 3), dtype=np.uint8), (0, 0), 2.0)
    out = [base, base // 8, np.minimum(base.astype(int) * 3, 255).astype(np.uint8),
           np.full((7, 5, 3), 0, np.uint8), np.full((4, 4, 3), 255, np.uint8),
           np.full((1, 1, 3), 40, np.uint8), rng.integers(0, 256, (33, 17, 3), dtype=np.uint8)]
    try:
        from skimage import data
        out += [np.ascontiguousarray(data.coffee()[::3, ::3]),
                np.ascontiguousarray(data.hubble_deep_field()[100:356, 200:392])]
    except ImportError:
        pass
    return out


@pytest.mark.parametrize('preset', ['arid', 'arid15'])
def test_expose_matches_plain_numpy(preset):
    n = 0
    for i, img in enumerate(_images()):
        for j in range(6):
            order = 'bgr' if (i + j) % 2 else 'rgb'
            overrides = [{}, dict(chroma_nr=0), dict(bits=(12, )), dict(gamma_range=(2.0, 2.0)),
                         {}, dict(exposure=(0.2, 0.1, 0.05, 0.6))][j]
            params = isp.sample_params(isp.derive_rng(j, i), preset=preset, **overrides)
            x = img if j != 4 else img.astype(np.float32) / np.float32(255.0)
            if j == 5:  # a strided view of whole pixels
                x = np.concatenate([img, img], 1)[:, ::2]
            got = isp.expose(x, params, order)
            want = _ref_expose(x, params, order)
            for key, v in want.items():
                assert got[key] == v, (preset, i, j, key, got[key], v)
            n += 1
    assert n >= 40


def _ref_finish_signed(t, gamma_out, from_ycc, nr, black):
    """The chroma filter's ending written plainly: luma kept, the two chroma
    planes box-filtered, one transform back to the channels, the output LUT
    read at the rounded, saturated 16-bit index."""
    t = t.copy()
    y = t[..., 0].copy()
    t = cv2.blur(t, (nr, nr))
    t[..., 0] = y
    scale, offset = isp._index_map(black)
    m = np.concatenate([from_ycc * scale, np.full((3, 1), offset)], 1).astype(np.float32)
    f = cv2.transform(t, m)
    idx = np.clip(np.rint(f), 0, 65535).astype(np.uint16)
    return isp._output_lut(gamma_out)[idx]


@pytest.mark.parametrize('shape', [(256, 192), (37, 5), (1, 1), (9, 12)])
def test_finish_signed_matches_plain_chain(shape):
    rng = np.random.default_rng(shape[0])
    for order in ('rgb', 'bgr'):
        from_ycc = isp._from_ycc(order)
        for black in (0.0, 0.01):
            t = (rng.standard_normal(shape + (3, )) * 0.05 + [0.08, 0.0, 0.0]).astype(np.float32)
            want = _ref_finish_signed(t, 2.5, from_ycc, 9, black)
            got = isp._finish_signed(t.copy(), np.uint8, 2.5, from_ycc, 9, black)
            np.testing.assert_array_equal(got, want)
            f32 = isp._finish_signed(t.copy(), np.float32, 2.5, from_ycc, 9, black)
            tb = cv2.blur(t, (9, 9))
            tb[..., 0] = t[..., 0]
            np.testing.assert_array_equal(
                f32, isp._output_curve(cv2.transform(tb, from_ycc), np.float32, 2.5, black))
