"""The target presets (arid, arid15) on real photographs.

The photographs are the colour photos that ship inside scikit-image
(skimage.data: no download), none of which the presets were fitted on (they
were fitted on the toy world's images). The expected statistics are ARID's
published constants, written out here, not read from the code under test;
the twins' statistics are plain numpy over their pixels.
"""
import hashlib

import numpy as np
import pytest

from lowlight_mm.lowlight import isp

skdata = pytest.importorskip('skimage.data')

# ARID v1.0: the normalisation constants of its authors' code
# (xuyu0010/ARID_v1, network/config.py); ARID v1.5: its published mean, and
# (no std published) v1.0's std/mean ratio times that mean.
ARID10_MEAN, ARID10_STD = (0.0796, 0.0739, 0.0725), (0.100, 0.097, 0.090)
ARID15_MEAN = (0.051, 0.045, 0.044)
PUBLISHED = {
    'arid': (np.array(ARID10_MEAN), np.array(ARID10_STD)),
    'arid15': (np.array(ARID15_MEAN),
               np.array(ARID15_MEAN) * np.array(ARID10_STD) / np.array(ARID10_MEAN)),
}
SEEDS = range(4)


def _photos():
    """(name, (H, W, 3) uint8 RGB) of scikit-image's bundled colour photos."""
    out = [(n, getattr(skdata, n)()) for n in
           ('astronaut', 'chelsea', 'coffee', 'rocket', 'immunohistochemistry',
            'hubble_deep_field', 'retina')]
    left, right, _ = skdata.stereo_motorcycle()
    out += [('motorcycle_left', left), ('motorcycle_right', right)]
    return [(n, np.ascontiguousarray(im[..., :3])) for n, im in out]


@pytest.fixture(scope='module')
def photos():
    return _photos()


def _cast(mean):
    """Largest channel deviation from the channels' average."""
    return float(np.abs(mean / mean.mean() - 1).max())


@pytest.mark.parametrize('preset', ['arid', 'arid15'])
def test_twins_of_real_photographs_meet_the_published_statistics(photos, preset):
    """Goal of the target presets: on real photographs of any brightness and
    colour balance (here 0.07 to 0.70 mean, red to blue casts), the twins'
    pooled per-channel mean within 10 % of the published mean, the std
    within 15 %, the cast at most 5 %; seeds 0-3 pooled, every photo
    weighing the same (as frames of one size do: retina.jpg alone has more
    pixels than the other eight). Each photo's twins keep their mean within
    25 % of the target (the per-image spread)."""
    t_mean, t_std = PUBLISHED[preset]
    means, variances, per_image = [], [], []
    for name, img in photos:
        twins = [isp.synthesize(img, seed, name, preset=preset)[0] for seed in SEEDS]
        x = np.concatenate([t.reshape(-1, 3) for t in twins]).astype(np.float64) / 255
        means.append(x.mean(axis=0))
        variances.append(x.var(axis=0))
        per_image.append((name, x.mean(axis=0)))
    means, variances = np.array(means), np.array(variances)
    mean = means.mean(axis=0)
    std = np.sqrt((variances + np.square(means - mean)).mean(axis=0))
    assert np.all(np.abs(mean / t_mean - 1) <= 0.10), (mean, mean / t_mean - 1)
    assert np.all(np.abs(std / t_std - 1) <= 0.15), (std, std / t_std - 1)
    assert _cast(mean) <= 0.05, mean
    for name, m in per_image:
        assert abs(m.mean() / t_mean.mean() - 1) <= 0.25, (name, m)


def test_the_sources_span_bright_dim_and_coloured_sets(photos):
    """The check means something only if the day photos differ: dim and
    bright sets, red and blue casts (sRGB means)."""
    means = np.array([img.reshape(-1, 3).mean(axis=0) / 255 for _, img in photos])
    assert means.mean(axis=1).min() < 0.15 and means.mean(axis=1).max() > 0.55
    assert (means[:, 0] / means[:, 2]).max() > 2.5  # red (coffee, retina)
    assert (means[:, 2] / means[:, 0]).max() > 1.4  # blue (rocket)


def test_gray_stays_gray(photos):
    """The auto white balance of a gray ramp is neutral but for the share
    of ARID's cast the preset keeps (its R/G/B targets differ by 3.6 %):
    over 12 draws the ramp's channel means are within 5 % of each other,
    and so is the white patch's; the lit darker patches within 10 % (the
    black point steepens the tint's effect near black)."""
    levels = (64, 128, 192, 255)
    img = np.concatenate([np.full((48, 48, 3), v, np.uint8) for v in levels], axis=1)
    acc = np.zeros((len(levels), 3))
    for i in range(12):
        out, p = isp.synthesize(img, 0, i, preset='arid')
        np.testing.assert_allclose(p['tint'], 1.0, rtol=0.05)
        acc += [out[:, 48 * j:48 * (j + 1)].reshape(-1, 3).mean(0) for j in range(len(levels))]
    assert _cast(acc.sum(axis=0)) <= 0.05, acc
    assert _cast(acc[-1]) <= 0.05, acc[-1]
    lit = acc[:, 1] / 12 >= 4  # (the black point crushes the darker half)
    assert lit.sum() >= 2
    for row in acc[lit]:
        assert _cast(row) <= 0.10, acc


def test_exposure_follows_the_image_not_the_fixed_range(photos):
    """A bright and a dim photo land on the same mean (the fixed 'arid-fixed'
    keeps their brightness ratio), and a replay of the exposed parameters
    gives the same twin."""
    imgs = dict(photos)
    bright, dim = imgs['immunohistochemistry'], imgs['rocket']  # 0.63 and 0.26
    target, fixed = [], []
    for seed in SEEDS:
        a = [isp.synthesize(im, seed, 'x', preset='arid')[0].mean() for im in (bright, dim)]
        b = [isp.synthesize(im, seed, 'x', preset='arid-fixed')[0].mean() for im in (bright, dim)]
        target.append(a[0] / a[1])
        fixed.append(b[0] / b[1])
    assert abs(np.mean(target) - 1) < 0.15, target
    assert np.mean(fixed) > 1.8, fixed
    out, p = isp.synthesize(dim, 5, 'y', preset='arid')
    assert 'exposure' not in p and len(p['exposure_target']) == 4
    again = isp.apply(dim, p, isp.derive_rng(5, 'y', 'noise'))
    assert np.array_equal(out, again)


@pytest.mark.parametrize('order', ['rgb', 'bgr'])
def test_fast_path_matches_reference_on_exposed_photos(photos, order):
    """Noise off, the exposed parameters through the fast path and the plain
    numpy reference (isp.apply_reference): within one level almost
    everywhere; the float32 path likewise."""
    for name, img in photos[:4]:
        img = np.ascontiguousarray(img[::2, ::2] if order == 'rgb' else img[::2, ::2, ::-1])
        p = isp.expose(img, isp.sample_params(isp.derive_rng(3, name), preset='arid'), order)
        p = dict(p, shot=0.0, read=0.0)
        fast = isp.apply(img, p, isp.derive_rng(0), channel_order=order)
        ref = isp.apply_reference(img, p, isp.derive_rng(0), channel_order=order)
        d = np.abs(fast.astype(int) - ref.astype(int))
        assert d.mean() < 0.1 and (d <= 1).mean() > 0.98, (name, d.mean())
        f32 = isp.apply(img.astype(np.float32) / 255, p, isp.derive_rng(0), order)
        assert (np.abs(f32 * 255 - ref) <= 1.5).mean() > 0.999, name


def test_noise_free_mean_model_is_the_float_chain(photos):
    """The exposure's model of the noise-free mean (the image's histogram
    through the closed-form chain)
    against the chain itself in float64 on every pixel (apply_reference,
    noise off, 16 bits, no chroma filter: the model leaves out its mixing
    of saturated neighbours): within 2 % per channel (the 16-bit raw
    quantisation and float32 LUTs: 1.3 % at most here, in a star field)."""
    for name, img in photos:
        p = isp.expose(img, isp.sample_params(isp.derive_rng(1, name), preset='arid'))
        p = dict(p, shot=0.0, read=0.0, bits=16, chroma_nr=0)
        ref = isp.apply_reference(img, p, isp.derive_rng(0)).reshape(-1, 3) / 255
        # every level its own bin, every pixel counted (the exposure bins
        # the levels and reads ~4096 pixels: not the model under test)
        lin = isp._input_lut(p['gamma']).astype(np.float64)
        hist = np.stack([np.bincount(img[..., c].reshape(-1), minlength=256)
                         for c in range(3)]) / (img.shape[0] * img.shape[1])
        model = isp._noisy_mean(lin, hist, p['gamma'], p['black'],
                                p['k'] * np.asarray(p['tint']))
        np.testing.assert_allclose(model, ref.mean(axis=0), rtol=0.02, err_msg=name)


# sha256 over the 'default' twins of seeds 0 and 1, RGB then BGR input, as
# isp.py made them at e7ea42b (before the target presets and the scratch
# arrays): the fixed-range presets keep their outputs byte for byte.
DEFAULT_DIGESTS = {
    'astronaut': 'f106253311bf78d30f3e2bdbfb4e44201c629b2efcdbcf54c8b92500757e9172',
    'coffee': 'ec9537c6f6e3eaecbb5b4a7710177ac48373ff75915a6b22b2dd5eb5c4f3d9d2',
    'rocket': '46df0e56815c76a7372f661d0176ad186b81c867533465adf1d0566c5168ddb7',
}


@pytest.mark.parametrize('name', sorted(DEFAULT_DIGESTS))
def test_default_preset_unchanged_byte_for_byte(name):
    img = getattr(skdata, name)()
    h = hashlib.sha256()
    for seed in (0, 1):
        h.update(isp.synthesize(img, seed, name, preset='default')[0].tobytes())
        h.update(isp.synthesize(np.ascontiguousarray(img[..., ::-1]), seed, name,
                                preset='default', channel_order='bgr')[0].tobytes())
    assert h.hexdigest() == DEFAULT_DIGESTS[name]
