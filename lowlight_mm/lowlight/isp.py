"""Physics-based low-light synthesis: unprocess an sRGB image, darken it, add
sensor noise, quantise it and process it back to sRGB.

The chain follows

* T. Brooks, B. Mildenhall, T. Xue, J. Chen, D. Sharlet and J. T. Barron,
  "Unprocessing Images for Learned Raw Denoising", CVPR 2019 (the inverse
  tone map, the four XYZ->camera matrices, the gain ranges, the highlight
  protected inverse gains and the shot/read noise model), and
* Z. Cui, G.-J. Qi, L. Gu, S. You, Z. Zhang and T. Harada, "Multitask
  AET with Orthogonal Tangent Regularity for Dark Object Detection" (MAET),
  ICCV 2021 (the random gamma, the darkening factor and the quantisation to
  12/14/16 bits of the low-light degradation).

Steps, on linear values in [0, 1]:

1. unprocess: inverse tone map ``0.5 - sin(asin(1 - 2x) / 3)``, inverse
   gamma ``x ** gamma``, sRGB->camera colour matrix, inverse white balance and
   brightness gains (highlights protected);
2. darken: ``x * k``;
3. sensor noise: ``x + N(0, x * shot + read)``;
4. quantise to ``bits`` bits;
5. process: white balance (the per-pixel inverse of step 1's protected gains),
   camera->sRGB (the inverse CCM), gamma ``1/gamma``,
   clip.

Sampling and applying are separate (:func:`sample_params`, :func:`apply`), so
a run can log the parameters and replay them. Randomness comes only from the
generators passed in; :func:`derive_rng` makes them from (global seed, image
id, ...) so results never depend on worker order.

:func:`apply` is the fast path (lookup tables for the point-wise steps,
``cv2.transform`` for the 3x3 matrices, a pooled normal noise source, in-place
float32). :func:`apply_reference` is the same chain written step by step in
plain numpy: the readable specification, checked against :func:`apply` in
the tests and used as the peer in ``benchmarks/bench_lowlight.py``.

Where the papers leave a choice open, these are ours: the brightness gain is
truncated to ``mean +- 3 std`` (so ``1 / N(0.8, 0.1)`` cannot blow up), the
white balance re-applies the brightness gain as well as the red/blue gains
(so that the darkening factor ``k`` alone sets how dark the result is), and
quantisation rounds to ``2**bits - 1`` levels after clipping to [0, 1].

Four optional keys, absent from :data:`DEFAULT_RANGES` and set by the
``arid*`` presets and by calibration (:mod:`.calibrate`), make a camera that
films at night rather than one that photographs dusk; without them the chain
is exactly the one above (and so are the outputs of the other presets):

* ``exposure`` ``(m_r, m_g, m_b, cv)``: a target preset's auto-exposure
  (:func:`expose`): ``k``, ``black`` and ``tint`` are set for each image
  from its histograms, so that the twin's channel means (noise included)
  and std/mean ratio land on these, whatever the source's brightness and
  colour balance;

* ``tint`` ``(r, g, b)``: a white-balance error of the camera, linear gains
  applied after the camera->sRGB matrix (ARID is a few percent warm);
* ``black`` ``b``: the camera's black point, linear: the output curve maps
  ``(x - b) / (1 - b)``, crushing the darkest tones to black as video
  cameras do at night. Real dark footage has a std above its mean (ARID:
  1.25x); a global darkening ``k`` keeps about the day image's std/mean
  ratio (0.4-0.5 on COCO-like images, 0.7-0.8 with the noise), a black
  point raises it;
* ``chroma_nr`` ``n``: the raw keeps the noise below black (a black-level
  pedestal: quantisation clips at -1, not 0), white balance and the colour
  matrix work on signed values, and the chroma ``rgb - luma`` is box-filtered
  over ``n x n`` pixels before the final clip, as camera ISPs and video
  codecs suppress colour noise. Without it, noise that is equal in every raw
  channel is amplified about twice as much in red and blue by the white
  balance, and the clip at 0 plus the concave gamma turn that into a
  magenta cast in the dark (the ``extreme`` preset's G sits 20 % below R
  and B; the same preset without noise is neutral).
"""
import bisect
import functools
import hashlib
import itertools
import math
import numbers
import threading

import cv2
import numpy as np

from ..compat import numpy_inv_gufunc

__all__ = [
    'DEFAULT_RANGES', 'OPTIONAL_RANGES', 'ARID_STATS', 'LUMA709', 'PRESETS',
    'resolve_ranges', 'derive_rng',
    'sample_params', 'expose', 'apply', 'apply_reference', 'synthesize',
    'inverse_tonemap', 'rgb2cam_matrix', 'normal_noise', 'build_noise_pool', 'XYZ2CAMS',
    'RGB2XYZ'
]

# Brooks et al. 2019, unprocess.py: XYZ->camera matrices of four cameras.
XYZ2CAMS = np.array([
    [[1.0234, -0.2969, -0.2266], [-0.5625, 1.6328, -0.0469],
     [-0.0703, 0.2188, 0.6406]],
    [[0.4913, -0.0541, -0.0202], [-0.613, 1.3513, 0.2906],
     [-0.1564, 0.2151, 0.7183]],
    [[0.838, -0.263, -0.0639], [-0.2887, 1.0725, 0.2496],
     [-0.0627, 0.1427, 0.5438]],
    [[0.6596, -0.2079, -0.0562], [-0.4782, 1.3016, 0.1933],
     [-0.097, 0.1581, 0.5181]],
], dtype=np.float64)
_XYZ2CAMS_FLAT = XYZ2CAMS.reshape(4, 9)
# sRGB (D65) -> XYZ.
RGB2XYZ = np.array([[0.4124564, 0.3575761, 0.1804375],
                    [0.2126729, 0.7151522, 0.0721750],
                    [0.0193339, 0.1191920, 0.9503041]], dtype=np.float64)

# Published defaults. gamma, gains and quantisation: MAET's degradation
# config; noise: Brooks et al.; darkness: this project's default (MAET draws
# k from (0.01, 1.0), which includes nearly well-lit images).
DEFAULT_RANGES = dict(
    gamma_range=(2.0, 3.5),
    rgb_gain_mean_std=(0.8, 0.1),  # inverse brightness gain ~ N(0.8, 0.1)
    red_range=(1.9, 2.4),
    blue_range=(1.5, 1.9),
    darkness='uniform',  # or 'loguniform', 'truncnorm'
    darkness_range=(0.01, 0.4),
    darkness_mean_std=(0.1, 0.08),  # used by 'truncnorm', cut to darkness_range
    shot_range=(1e-4, 0.012),  # log-uniform
    read_line=(2.18, 1.20, 0.26),  # log read = a * log shot + b + N(0, c)
    bits=(12, 14, 16),
)

# Keys a preset or override may set but DEFAULT_RANGES leaves out, so that
# the resolved ranges, parameters and outputs of the presets without them do
# not change (see the module doc). Values: what "off" means. ``exposure``:
# the auto-exposure targets of a target preset (see :func:`expose`), empty
# for a fixed-range camera.
OPTIONAL_RANGES = dict(tint=(1.0, 1.0, 1.0), chroma_nr=0, black=0.0, exposure=())

# Published dataset statistics, per RGB channel over full scale: the
# normalisation constants of ARID v1.0 in its authors' code
# (xuyu0010/ARID_v1, network/config.py) and ARID v1.5's published mean.
# ARID v1.5 publishes no std: its ``std`` is v1.0's std/mean ratio times its
# mean, an assumption (the 'arid15' preset's docs say so).
ARID_STATS = {
    'arid': dict(mean=(0.0796, 0.0739, 0.0725), std=(0.100, 0.097, 0.090)),
    'arid15': dict(mean=(0.051, 0.045, 0.044),
                   std=tuple(round(m * s / m1, 4) for m, s, m1 in zip(
                       (0.051, 0.045, 0.044), (0.100, 0.097, 0.090),
                       (0.0796, 0.0739, 0.0725)))),
}

# Two kinds of preset, each overriding some DEFAULT_RANGES keys:
#
# * fixed-range presets (default, mild, dark, extreme, and the *-fixed ones):
#   the darkness k is drawn from a fixed range, so a twin's brightness
#   follows its source's;
# * target presets (arid, arid15): ``exposure`` sets k, the black point and
#   a white balance per image from the image's own histogram (:func:`expose`),
#   so the twins land on a target's statistics whatever the source's
#   brightness and colour balance, as a camera at the end of its exposure
#   range films frames of about the same low mean whatever the scene.
PRESETS = {
    'default': {},
    'mild': dict(darkness_range=(0.15, 0.6), shot_range=(1e-4, 0.004)),
    'dark': dict(darkness_range=(0.01, 0.1), shot_range=(1e-3, 0.012)),
    'extreme': dict(darkness_range=(0.003, 0.03), shot_range=(4e-3, 0.02),
                    bits=(12, )),
    # Target presets: ``exposure`` is ARID_STATS's mean (40 % of its colour
    # cast kept: ARID v1.5's own is 9 %, the goal allows 5 %) and std/mean
    # ratio, with the twins' noise (:func:`expose` models its lift of the
    # mean; these targets correct what the models leave, a few percent),
    # fitted by lowlight_mm.lowlight.calibrate.fit_exposure on the 400
    # images of the toy train split, seeds 0-1 pooled (the command is in
    # docs/data_preparation.md); checked on real photographs in
    # tests/lowlight/test_target_presets.py. No noise curve is published:
    # the shot noise is drawn in (3e-4, 3e-3), the middle of Brooks et al.'s
    # log range (visible in the shadows, not dominating them), read noise on
    # their line, both scaled with the gamma drawn (:func:`expose`).
    'arid': dict(exposure=(0.078133, 0.076333, 0.075479, 1.2767), chroma_nr=9,
                 shot_range=(3e-4, 3e-3)),
    'arid15': dict(exposure=(0.044122, 0.044229, 0.041149, 1.2238), chroma_nr=9,
                   shot_range=(3e-4, 3e-3)),
    # What 'arid' and 'arid15' were until they became targets: fixed ranges
    # fitted by lowlight_mm.lowlight.calibrate (spread 3) on the 400 images
    # of the toy train split ('arid' on seeds 0-3 pooled, 'arid15' on seed
    # 0's). They meet ARID's statistics on the toy world only (a bright set
    # gets brighter twins, a reddish one red ones). The zoo's M_a checkpoint
    # was trained on 'arid15' as it was: its config names 'arid15-fixed' to
    # train the same twins again.
    'arid-fixed': dict(darkness='loguniform', darkness_range=(0.014741, 0.13267),
                       black=0.0071956, tint=(1.0182, 1.0301, 0.95347), chroma_nr=9,
                       shot_range=(3e-4, 3e-3)),
    'arid15-fixed': dict(darkness='loguniform', darkness_range=(0.0024113, 0.021701),
                         black=0.0014116, tint=(1.1106, 1.0049, 0.89599), chroma_nr=9,
                         shot_range=(3e-4, 3e-3)),
}

_PAIR_KEYS = ('gamma_range', 'red_range', 'blue_range', 'darkness_range',
              'shot_range')


def resolve_ranges(preset='default', **overrides):
    """Merge a preset and explicit overrides into a complete, checked range set.

    Args:
        preset (str): one of :data:`PRESETS`.
        **overrides: keys of :data:`DEFAULT_RANGES`.

    Returns:
        dict: every key of :data:`DEFAULT_RANGES`, and the keys of
        :data:`OPTIONAL_RANGES` that the preset or overrides set; tuples as
        tuples.

    Raises:
        ValueError: unknown preset or key, or an invalid range.
    """
    if preset not in PRESETS:
        raise ValueError(f'unknown low-light preset {preset!r}; expected one '
                         f'of {sorted(PRESETS)}')
    unknown = set(overrides) - set(DEFAULT_RANGES) - set(OPTIONAL_RANGES)
    if unknown:
        raise ValueError(f'unknown low-light range key(s) {sorted(unknown)}; '
                         'expected keys of '
                         f'{sorted(DEFAULT_RANGES) + sorted(OPTIONAL_RANGES)}')
    r = dict(DEFAULT_RANGES)
    r.update(PRESETS[preset])
    r.update({k: v for k, v in overrides.items() if v is not None})
    if not 0.0 <= r.get('black', 0.0) < 1.0:
        raise ValueError(f'black must be in [0, 1), got {r["black"]}')
    if 'tint' in r and (len(r['tint']) != 3 or min(r['tint']) <= 0):
        raise ValueError(f'tint must be 3 positive gains, got {r["tint"]}')
    if 'chroma_nr' in r and (int(r['chroma_nr']) != r['chroma_nr']
                             or r['chroma_nr'] < 0):
        raise ValueError(f'chroma_nr must be an int >= 0, got {r["chroma_nr"]}')
    if r.get('exposure') and (len(r['exposure']) != 4 or min(r['exposure']) <= 0
                              or max(r['exposure'][:3]) >= 1):
        raise ValueError('exposure must be 4 positive numbers (mean R, G, B in '
                         f'(0, 1), std/mean), or empty; got {r["exposure"]}')
    for k, v in r.items():
        if isinstance(v, list):
            r[k] = tuple(v)
    for k in _PAIR_KEYS:
        lo, hi = r[k]
        if not (0 < lo <= hi):
            raise ValueError(f'{k} must satisfy 0 < low <= high, got {r[k]}')
    if r['darkness_range'][1] > 1:
        raise ValueError('darkness_range must lie in (0, 1], got '
                         f'{r["darkness_range"]}')
    if r['darkness'] not in ('uniform', 'loguniform', 'truncnorm'):
        raise ValueError("darkness must be 'uniform', 'loguniform' or 'truncnorm', got "
                         f'{r["darkness"]!r}')
    if not r['bits'] or any(int(b) < 8 or int(b) > 24 for b in r['bits']):
        raise ValueError(f'bits must be values in [8, 24], got {r["bits"]}')
    if r['rgb_gain_mean_std'][0] - 3 * r['rgb_gain_mean_std'][1] <= 0:
        raise ValueError('rgb_gain_mean_std must keep mean - 3 std > 0, got '
                         f'{r["rgb_gain_mean_std"]}')
    return r


def _frozen(v):
    """A hashable stand-in of a range value (lists as tuples)."""
    return tuple(_frozen(t) for t in v) if isinstance(v, (list, tuple)) else v


@functools.lru_cache(maxsize=64)
def _resolved_frozen(preset, items):
    return resolve_ranges(preset, **dict(items))


def _resolved(preset, ranges):
    """:func:`resolve_ranges` of ``(preset, **ranges)``, memoised for
    hashable values: every sample of a pipeline resolves the same ranges
    (read-only; callers do not modify it)."""
    try:
        return _resolved_frozen(preset, tuple(sorted(
            (k, _frozen(v)) for k, v in ranges.items())))
    except TypeError:  # an unhashable value (an array): resolve afresh
        return resolve_ranges(preset, **ranges)


def _key_int(key):
    if type(key) is int and key >= 0:  # the common case, before the abc checks
        return key
    if isinstance(key, (bool, np.bool_)):
        return int(key)
    if isinstance(key, numbers.Integral) and int(key) >= 0:
        return int(key)
    # Strings (and negative or other values) through a stable hash: Python's
    # hash() is salted per process, so it would break reproducibility.
    if isinstance(key, str):
        return _str_key(key)
    return int.from_bytes(hashlib.sha256(repr(key).encode()).digest()[:8], 'little')


@functools.lru_cache(maxsize=1 << 12)
def _str_key(key):
    """:func:`_key_int` of a string, memoised: the constant keys of every
    sample ('noise', 'prob') and file names would hash again on each call."""
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], 'little')


def derive_rng(seed, *keys):
    """A generator determined by ``(seed, *keys)`` alone.

    Args:
        seed (int): global seed.
        *keys: image id, file name, instance id, ... (ints or strings).

    Returns:
        np.random.Generator
    """
    words = []
    for k in (seed, ) + keys:
        v = _key_int(k)
        if v < 1 << 32:
            words.append(v)
            continue
        while v:
            words.append(v & 0xFFFFFFFF)
            v >>= 32
    # The entropy as the uint32 words SeedSequence itself makes of a list of
    # non-negative ints (each int's words, least significant first; 0 is one
    # word): the same generator, without SeedSequence's conversion of each
    # int in Python (a third of the call).
    # PCG64 seeds itself with the sequence's generate_state(4, np.uint64),
    # whose numpy.errstate wrapper is half of that: _SeedState gives it the
    # same words, made in Python from the sequence's pool.
    return np.random.Generator(np.random.PCG64(_SeedState(
        np.random.SeedSequence(np.array(words, np.uint32)).pool)))


class _SeedState(np.random.bit_generator.ISeedSequence):
    """What ``SeedSequence.generate_state(n, np.uint64)`` returns for the
    sequence whose pool is ``pool`` (numpy's algorithm: the pool's words
    cycled through a multiplicative hash, pairs of uint32 little-endian
    first), for PCG64's seeding."""
    __slots__ = ('pool', )

    def __init__(self, pool):
        self.pool = pool.tolist()

    def generate_state(self, n_words, dtype=np.uint32):
        if np.dtype(dtype) != np.uint64:
            raise ValueError('only uint64 words')
        h, words, pool = 0x8b51f9dd, [], self.pool
        for i in range(2 * n_words):
            v = pool[i % len(pool)] ^ h
            h = (h * 0x58f38ded) & 0xFFFFFFFF
            v = (v * h) & 0xFFFFFFFF
            words.append(v ^ (v >> 16))
        return np.array([words[i] | words[i + 1] << 32 for i in range(0, len(words), 2)],
                        np.uint64)


def rgb2cam_matrix(weights):
    """The sRGB->camera matrix for a convex mix of :data:`XYZ2CAMS`.

    Args:
        weights (array-like): (4,) non-negative mixing weights.

    Returns:
        np.ndarray: (3, 3) float64, rows summing to 1 (so white stays white).
    """
    return np.array(_rgb2cam_rows(np.asarray(weights, dtype=np.float64).tolist()))


def _rgb2cam_rows(w):
    """:func:`rgb2cam_matrix` of the 4 weights ``w`` (floats), as nested
    lists: the two matrix products numpy's (BLAS's order), the sums and
    quotients plain floats in numpy's order (its sums of under 8 values run
    left to right)."""
    t = ((w[0] + w[1]) + w[2]) + w[3]  # w.sum()
    # np.tensordot(w / w.sum(), XYZ2CAMS, axes=1), as the product it makes
    xyz2cam = np.dot(np.array([[w[0] / t, w[1] / t, w[2] / t, w[3] / t]]),
                     _XYZ2CAMS_FLAT).reshape(3, 3)
    rows = (xyz2cam @ RGB2XYZ).tolist()
    # each row over its sum
    return [[a / n, b / n, c / n] for a, b, c in rows for n in ((a + b) + c, )]


def sample_params(rng, preset='default', **ranges):
    """Draw one set of degradation parameters.

    Args:
        rng (np.random.Generator): the only source of randomness.
        preset (str): a key of :data:`PRESETS`.
        **ranges: overrides of :data:`DEFAULT_RANGES`.

    Returns:
        dict: JSON-serialisable ``gamma, rgb_gain, red_gain, blue_gain,
        rgb2cam`` (3x3 nested list), ``k, shot, read, bits``; and
        ``tint, chroma_nr, black`` where the ranges set them.
    """
    r = _resolved(preset, ranges)
    # rng.uniform(lo, hi) is lo + (hi - lo) * rng.random() and rng.normal(m,
    # s) is m + s * rng.standard_normal() (numpy's random_uniform and
    # random_normal, the same draws), without uniform's and normal's
    # argument handling (a third of the call)
    uniform = _uniform
    gamma = uniform(rng, *r['gamma_range'])
    # Brooks et al.'s random_ccm: rng.uniform(1e-8, 1e8, size=4)
    span = 1e8 - 1e-8
    rgb2cam = _rgb2cam_rows([1e-8 + span * v for v in rng.random(4).tolist()])
    m, s = r['rgb_gain_mean_std']
    inv_rgb_gain = min(max(m + s * rng.standard_normal(), m - 3 * s), m + 3 * s)
    red = uniform(rng, *r['red_range'])
    blue = uniform(rng, *r['blue_range'])
    lo, hi = r['darkness_range']
    if r['darkness'] == 'uniform':
        k = uniform(rng, lo, hi)
    elif r['darkness'] == 'loguniform':
        k = math.exp(uniform(rng, math.log(lo), math.log(hi)))
    else:
        km, ks = r['darkness_mean_std']
        k = _truncnorm(rng, km, ks, lo, hi)
    log_shot = uniform(rng, math.log(r['shot_range'][0]), math.log(r['shot_range'][1]))
    a, b, c = r['read_line']
    log_read = a * log_shot + b + (0.0 + c * rng.standard_normal())
    bits = int(r['bits'][rng.integers(len(r['bits']))])
    out = dict(gamma=float(gamma), rgb_gain=1.0 / inv_rgb_gain,
               red_gain=float(red), blue_gain=float(blue),
               rgb2cam=rgb2cam, k=float(k),
               shot=float(math.exp(log_shot)), read=float(math.exp(log_read)),
               bits=bits)
    # Fixed camera settings, no draw: the presets without them keep their
    # random streams and parameters.
    for key in OPTIONAL_RANGES:
        if key in r and (key != 'exposure' or r[key]):
            v = r[key]
            out[key] = [float(t) for t in v] if key in ('tint', 'exposure') else \
                (int(v) if key == 'chroma_nr' else float(v))
    return out


def _uniform(rng, lo, hi):
    """``rng.uniform(lo, hi)``, the same value (numpy's random_uniform:
    ``lo + (hi - lo) * next_double``)."""
    return lo + (hi - lo) * rng.random()


def _truncnorm(rng, mean, std, lo, hi):
    """Normal(mean, std) cut to [lo, hi], by inverse-CDF sampling."""
    from scipy.special import ndtr, ndtri
    a, b = ndtr((lo - mean) / std), ndtr((hi - mean) / std)
    return float(np.clip(mean + std * ndtri(rng.uniform(a, b)), lo, hi))


# ---------------------------------------------------------------------------
# Auto-exposure of the target presets.
# ---------------------------------------------------------------------------
_AE_PIXELS = 1 << 12  # the histograms read at most about this many pixels
# Histogram bins: every level below 32 (the dark tones, where x ** gamma
# is steep and the images of a dark scene sit), 7 levels a bin above: 64
# bins. Bins of 4 levels throughout moved a star field's twin mean by 8 %.
_AE_EDGES = np.concatenate([np.arange(32), np.arange(32, 256, 7)])
_AE_COUNTS = np.diff(np.append(_AE_EDGES, 256))
_AE_BINS = len(_AE_EDGES)
# (256, 1, 3) uint8: level v of channel c -> its bin + c * _AE_BINS
_AE_BIN_LUT = (np.repeat(np.arange(_AE_BINS), _AE_COUNTS)[:, None]
               + _AE_BINS * np.arange(3)).astype(np.uint8).reshape(256, 1, 3)
_AE_GRID = 33  # candidates of the black point's 1-D solve
_AE_CRUSH = 0.9  # the black point leaves at least 10 % of the pixels lit
# The white balance (gray world) stays within 2 stops a channel. One stop
# left a set of reddish photos 13 % red; the price of two: whites in a
# strongly coloured scene turn bluish (a red coffee table's white cup), and
# a red scene (a fundus photo) goes gray.
_AE_TINT = (0.25, 4.0)
_GAMMA_REF = 2.75  # the middle of DEFAULT_RANGES' gamma_range


def _histograms(img, channel_order):
    """(3, _AE_BINS) float64 fractions of each channel's 8-bit values (the
    bins of ``_AE_EDGES``), RGB order, read on every ``step``-th row and
    column (at most about ``_AE_PIXELS`` pixels)."""
    step = max(1, math.ceil(math.sqrt(img.shape[0] * img.shape[1] / _AE_PIXELS)))
    if img.flags.c_contiguous:
        # the pixels read, by one take of their values' flat indices
        sub = img.reshape(-1).take(_sub_index(img.shape[0], img.shape[1], step))
    elif img.strides[1:] == (3 * img.itemsize, img.itemsize):
        # strided through whole pixels: half the time of the (h, w, 3) copy
        sub = np.ascontiguousarray(img.view(f'V{3 * img.itemsize}').reshape(
            img.shape[:2])[::step, ::step]).view(img.dtype)
    else:
        sub = np.ascontiguousarray(img[::step, ::step])
    sub = sub.reshape(-1, 1, 3)  # (the pixels as one column: no row structure needed)
    if sub.dtype != np.uint8:
        sub = cv2.convertScaleAbs(sub, alpha=255.0)  # rounds, saturates
    # each value's bin, offset by its channel's (one LUT), then one count
    h = np.bincount(cv2.LUT(sub, _AE_BIN_LUT).reshape(-1), minlength=3 * _AE_BINS)
    # a channel's counts sum to the pixels read (exactly, in float64)
    h = np.divide(h.reshape(3, _AE_BINS), float(max(sub.shape[0], 1)))
    return h[::-1] if channel_order == 'bgr' else h


@functools.lru_cache(maxsize=8)
def _sub_index(h, w, step):
    """Flat indices into a C-contiguous (h, w, 3) image of the values of
    ``img[::step, ::step]``, in that order (memoised, read-only)."""
    i = (np.arange(0, h, step)[:, None, None] * (3 * w)
         + np.arange(0, w, step)[None, :, None] * 3 + np.arange(3)).reshape(-1)
    i.setflags(write=False)
    return i


def _black_threshold(lin, hist, gamma, cv, mean):
    """The black point, as a threshold ``u`` in the image's linear units,
    and the exposure scale ``s`` that go with the std/mean ratio ``cv`` and
    the mean ``mean`` of the output ``((s lin - u s)_+ / (1 - u s)) ** (1 / g)``.

    The ratio does not depend on ``s``, and it grows with ``u`` (more of the
    image crushed to black): it is read on a grid of candidate thresholds
    up to the ``_AE_CRUSH`` quantile and interpolated (``u = 0`` when the
    image's own ratio is at least ``cv``). Given ``u``, the mean is
    ``(s / (1 - u s)) ** (1 / g) * m1(u)`` with ``m1(u) = sum h (lin -
    u)_+ ** (1 / g)``: ``s = a / (1 + u a)``, ``a = (mean / m1) ** g``. A
    camera cannot expose beyond the day frame (``s <= 1``): where the ratio
    would need more, the threshold stops where ``s`` reaches 1 (a flat,
    low-contrast image keeps its mean and gets less contrast).

    The scalar steps are Python floats (the quantile by a running sum, the
    interpolation), the same IEEE operations as numpy's on these values.

    Returns:
        tuple[float, float]: ``(u, s)``.
    """
    # np.cumsum is a running sum: itertools.accumulate's order
    top = bisect.bisect_left(list(itertools.accumulate(hist.tolist())), _AE_CRUSH)
    grid = np.concatenate([[0.0], lin[_grid_bins(top)]])
    d = lin.astype(np.float32)[None] - grid.astype(np.float32)[:, None]
    np.maximum(d, 0.0, out=d)
    d = _powf(d, 1.0 / gamma)
    h = hist.astype(np.float32)
    m1 = (d @ h).astype(np.float64)
    m2 = (np.square(d, out=d) @ h).astype(np.float64)
    lit = m1 > 0
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        ratio = np.where(lit, np.sqrt(np.maximum(m2 / np.square(m1) - 1.0, 0.0)), np.inf)
        a = np.where(lit, (mean / m1) ** gamma, np.inf)
        scale = a / (1.0 + grid * a)
    ratio = np.maximum.accumulate(ratio).tolist()
    scale = np.maximum.accumulate(np.where(np.isfinite(scale), scale, np.inf)).tolist()
    if not (lit[0] and scale[0] <= 1.0):  # too dark for any black point
        return 0.0, 1.0
    # the largest grid index still allowed (ratio <= cv and s <= 1), then
    # interpolate towards the next point on whichever limit comes first
    # (np.searchsorted's sides: bisect_left and bisect_right).
    j = min(bisect.bisect_left(ratio, cv), bisect.bisect_right(scale, 1.0))
    if j == 0:
        return 0.0, scale[0]
    if j >= len(ratio):
        return float(grid[-1]), scale[-1]
    # past the last lit candidate (a flat image: every pixel crushed) the
    # threshold stays on the last lit one
    f = 1.0 if lit[j] else 0.0
    r0, r1, s0, s1 = ratio[j - 1], ratio[j], scale[j - 1], scale[j]
    if math.isfinite(r1) and r1 > r0:
        f = min(f, (cv - r0) / (r1 - r0))
    if math.isfinite(s1) and s1 > s0:
        f = min(f, (1.0 - s0) / (s1 - s0))
    f = min(max(f, 0.0), 1.0)
    g0, g1 = grid[j - 1:j + 1].tolist()
    u = g0 + f * (g1 - g0)
    m1u = float(_powf(np.maximum(lin - u, 0.0).astype(np.float32), 1.0 / gamma).reshape(-1)
                @ hist)
    au = (mean / m1u) ** gamma
    return u, float(min(au / (1.0 + u * au), 1.0))


@functools.lru_cache(maxsize=_AE_BINS + 1)
def _grid_bins(top):
    """The bins of the black point's candidates below bin ``top``
    (``linspace(0, top, _AE_GRID - 1)`` truncated; memoised, read-only)."""
    b = np.linspace(0, top, _AE_GRID - 1).astype(int)
    b.setflags(write=False)
    return b


def _powf(x, e):
    """``x ** e`` for non-negative float32 ``x``, as ``exp(e log x)`` (2.5x
    cv2.pow's speed, 7x numpy's, on these small arrays; cv2.log of 0 is a
    large negative number, whose exp is 0)."""
    y = cv2.log(x)
    y *= np.float32(e)
    return cv2.exp(y, y)


def expose(img, params, channel_order='rgb'):
    """Set a target preset's darkness, black point and white balance for one
    image, as a camera's auto-exposure and auto white balance would.

    Without noise the chain maps a pixel's channel value ``v`` to
    ``((tint_c k lin(v) - black)_+ / (1 - black)) ** (1 / gamma)``, with
    ``lin`` the unprocessing of step 1 (the colour matrices and gains cancel
    out), so the output's per-channel mean is a function of the image's
    channel histograms alone. From them, with ``(m_r, m_g, m_b, cv) =
    params['exposure']``:

    1. the black point, as a threshold in the image's linear units, for the
       std/mean ratio ``cv`` over all channels (:func:`_black_threshold`);
    2. the scale for the channels' average mean ``(m_r + m_g + m_b) / 3``,
       in closed form given the threshold;
    3. the noise at the target's level (shot and read noise scaled with
       the gamma drawn, below);
    4. each channel's scale for its mean ``m_c`` *with that noise*
       (:func:`_noisy_scales`: the noise lifts the mean of dark frames by
       5-100 %, by a share that depends on the image), whose average is
       ``k`` and ratios ``tint`` (clipped to ``_AE_TINT``).

    The std/mean ratio is met without the noise, which raises it: the
    preset's ``cv`` allows for that, and the means for what the models
    leave (fitted on the toy world's images,
    :func:`lowlight_mm.lowlight.calibrate.fit_exposure`).

    Args:
        img (np.ndarray): (H, W, 3) uint8, or float32 in [0, 1].
        params (dict): from :func:`sample_params`, with ``exposure``.
        channel_order (str): 'rgb' or 'bgr'.

    Returns:
        dict: a copy of ``params`` with ``k``, ``black`` and ``tint`` set for
        this image and ``exposure`` moved to ``exposure_target`` (so
        :func:`apply` replays it as it is); ``params`` itself when it has no
        ``exposure``.
    """
    target = params.get('exposure')
    if not target:
        return params
    _check_image(img)
    gamma = float(params['gamma'])
    means = np.asarray(target[:3], np.float64)
    t0, t1, t2 = means.tolist()
    mean = np.float64((t0 + t1 + t2) / 3.0)  # means.mean(): numpy's order for 3 values
    # each bin's linear value: the mean of its levels'
    lin = np.add.reduceat(_input_lut(gamma).astype(np.float64), _AE_EDGES) / _AE_COUNTS
    hist = _histograms(img, channel_order)
    # hist.mean(0): the rows' sum in order, over 3
    u, s = _black_threshold(lin, np.add(np.add(hist[0], hist[1]), hist[2]) / 3.0, gamma,
                            float(target[3]), mean)
    black = u * s
    # The noise at the target's level: the raw signal under a mean output m
    # is about m ** gamma, which the random gamma moves by 10x (2 to 3.5);
    # the noise moves with it (shot variance ~ r, read ~ r**2), so that the
    # twins' signal-to-noise ratio is the camera's at the target, whatever
    # the gamma drawn (the reference: the middle of the gamma range).
    r = float(mean ** (gamma - _GAMMA_REF))
    shot, read = float(params['shot']) * r, float(params['read']) * r * r
    scales = _noisy_scales(lin, hist, gamma, black, means, s, params, shot, read).tolist()
    sm = (scales[0] + scales[1] + scales[2]) / 3.0  # scales.mean()
    k = min(sm, 1.0)
    lo, hi = _AE_TINT
    tint = [min(max(v / sm, lo), hi) for v in scales]  # np.clip(scales / sm, lo, hi)
    out = {key: v for key, v in params.items() if key != 'exposure'}
    out.update(k=k, black=float(black), tint=tint,
               shot=shot, read=read, exposure_target=[float(t) for t in target])
    return out


# Standard normal quadrature of the noise model: 9 points on [-4, 4]
# (trapezoid weights of the density, normalised; the output curve has a
# kink at the black point, where Gauss-Hermite nodes would be inaccurate).
_AE_Z = np.linspace(-4.0, 4.0, 9)
_AE_ZW = np.exp(-0.5 * _AE_Z ** 2)
_AE_ZW /= _AE_ZW.sum()


def _noisy_mean(lin, hist, gamma, black, scales, a=None, b=None, buf=None):
    """Per-channel output means ``sum_v hist_c(v) E f((s_c lin(v) + sigma z
    - black) / (1 - black))``, ``f(u) = max(u, 0) ** (1 / gamma)``, with
    ``sigma**2 = a_c y + b_c`` at the signal ``y = s_c lin(v)`` and the
    expectation over ``z ~ N(0, 1)`` by quadrature; without ``a`` the
    noise-free means; ``a`` and ``b`` are (3,).

    ``buf``: the scratch arrays ``(y, sig, u)``, shaped (3, bins), (3, bins)
    and (3, bins, 9), for a caller that evaluates it many times
    (:func:`_noisy_scales`); made here when None."""
    if buf is None:
        nb = lin.shape[0]
        buf = np.empty((3, nb)), np.empty((3, nb)), np.empty((3, nb, len(_AE_Z)))
    y, sig, u = buf
    np.multiply(scales[:, None], lin, out=y)  # (3, bins)
    inv_w = 1.0 / (1.0 - black)
    e = 1.0 / gamma
    if a is None:
        t = sig  # (3, bins) scratch
        np.subtract(y, black, out=t)
        np.multiply(t, inv_w, out=t)
        np.maximum(t, 0.0, out=t)
        t **= e  # (``**``: numpy's fast exponents)
        return np.einsum('cv,cv->c', hist, t)
    np.multiply(a[:, None], y, out=sig)
    np.add(sig, b[:, None], out=sig)
    np.maximum(sig, 0.0, out=sig)
    np.sqrt(sig, out=sig)
    np.multiply(sig[..., None], _AE_Z, out=u)
    np.add(y[..., None], u, out=u)
    np.subtract(u, black, out=u)
    np.multiply(u, inv_w, out=u)
    np.maximum(u, 0.0, out=u)
    u **= e
    return np.einsum('cv,cvz,z->c', hist, u, _AE_ZW)


def _noisy_scales(lin, hist, gamma, black, means, s0, params, shot, read, steps=2):
    """Per-channel linear scales ``s_c`` whose output means *with the
    noise* are ``means`` (:func:`_noisy_mean`), from the common scale ``s0``.

    The noise is added to the raw signal and rectified by the black point
    and the concave output curve: it lifts the mean, by a share that grows
    as the signal falls (ARID v1.5's level: 30-100 %) and depends on the
    image (how much of it sits near the black point). The model: at a
    channel's processed signal ``y`` the pixel has the image's mean colour
    ``mu`` (raw: ``inv_j (rgb2cam mu)_j y / (mu_c tint_c)``), raw variance
    ``raw * shot + read`` plus the quantisation's ``1 / (12 levels**2)``,
    carried to the output channel by the processing matrix ``P = diag(tint)
    cam2rgb diag(gains)``, or by its luma row ``LUMA709 P`` where chroma_nr
    filters the chroma (the chroma noise left is under 2 % of its
    variance). ``steps`` secant steps on ``log s`` per channel (the first
    with the noise-free slope ``1 / gamma``), within ``_AE_TINT`` of
    ``s0``.

    The arrays are small (3 channels x 64 bins x 9 quadrature points), so
    the per-channel scalars (the secant steps, the noise variances' weights,
    the means and ratios of 3 values) are plain Python floats: the same
    IEEE operations in the same order as numpy's element-wise arithmetic
    and its reductions of 3 values (``((a + b) + c) / 3``); the array work
    (exp, log, the powers, matrix products and einsum sums) is numpy's, on
    :func:`_noisy_mean`'s, in buffers made once a call.
    """
    rgb2cam = np.asarray(params['rgb2cam'], dtype=np.float64)
    gains = _gains(params)
    inv_a = 1.0 / gains
    cam2rgb_g = _inv(rgb2cam) * gains[None, :]
    nr = int(params.get('chroma_nr', 0))
    q = 1.0 / (12.0 * (2.0 ** int(params['bits']) - 1) ** 2)
    # raw_j = k inv_j (rgb2cam lin)_j, the pixel's colour taken as the
    # image's mean colour mu scaled to the channel's value: lin = mu y /
    # (mu_c s_c), s_c = tint_c k.
    mu = hist @ lin
    ratio = (rgb2cam @ mu)[None, :] / np.maximum(mu, 1e-12)[:, None]  # (c, j)
    goal = np.log(means).tolist()
    lo, hi = math.log(s0 * _AE_TINT[0]), math.log(s0 * _AE_TINT[1])
    nb = lin.shape[0]
    buf = np.empty((3, nb)), np.empty((3, nb)), np.empty((3, nb, len(_AE_Z)))
    if nr:
        ratio_l, inv = ratio.tolist(), inv_a.tolist()
        p = np.empty((3, 3))

    def log_mean(x, noisy):
        sc = np.exp(x)
        if not noisy:
            m = _noisy_mean(lin, hist, gamma, black, sc, buf=buf)
            return np.log(np.maximum(m, 1e-12)).tolist()
        s = sc.tolist()
        sm = (s[0] + s[1] + s[2]) / 3.0  # sc.mean()
        tint = [s[0] / sm, s[1] / sm, s[2] / sm]
        if nr:
            # every channel's the luma row's: the same (3,) weights
            np.multiply(np.array(tint)[:, None], cam2rgb_g, out=p)  # tint[:, None] * cam2rgb_g
            w = (LUMA709 @ p).tolist()
            w2 = [w[0] * w[0], w[1] * w[1], w[2] * w[2]]
            wi = [w2[0] * inv[0], w2[1] * inv[1], w2[2] * inv[2]]
            a = np.array([shot * ((r[0] * wi[0] + r[1] * wi[1]) + r[2] * wi[2]) / tint[c]
                          for c, r in enumerate(ratio_l)])
            b = np.array([(read + q) * ((w2[0] + w2[1]) + w2[2])] * 3)
        else:
            tint_a = np.array(tint)
            w2 = np.square(tint_a[:, None] * cam2rgb_g)
            a = shot * np.einsum('cj,j,cj->c', w2, inv_a, ratio) / tint_a
            b = (read + q) * w2.sum(axis=1)
        m = _noisy_mean(lin, hist, gamma, black, sc, a, b, buf)
        return np.log(np.maximum(m, 1e-12)).tolist()

    g4 = 4.0 * gamma

    def secant(x0, m0, x1, m1):
        out = []
        for c in range(3):
            dm = m1[c] - m0[c]
            slope = (x1[c] - x0[c]) / dm if abs(dm) > 1e-9 else gamma
            slope = min(max(slope, 0.0), g4)
            out.append(min(max(x1[c] + slope * (goal[c] - m1[c]), lo), hi))
        return out

    # the noise-free solution first (a step with the slope 1 / gamma of the
    # curve without black point, one secant step), then ``steps`` secant
    # steps with the noise from there
    x0 = [math.log(s0)] * 3
    m0 = log_mean(x0, False)
    x1 = [min(max(x0[c] + gamma * (goal[c] - m0[c]), lo), hi) for c in range(3)]
    m1 = log_mean(x1, False)
    x = secant(x0, m0, x1, m1)
    m = log_mean(x, True)
    x_prev, m_prev = x, m
    g_inv = 1.0 / gamma
    x = [min(max(x[c] + (x1[c] - x0[c]) / (m1[c] - m0[c] if abs(m1[c] - m0[c]) > 1e-9 else g_inv)
                 * (goal[c] - m[c]), lo), hi) for c in range(3)]
    for _ in range(steps - 1):
        m = log_mean(x, True)
        x, x_prev, m_prev = secant(x_prev, m_prev, x, m), x, m
    return np.exp(x)


# ---------------------------------------------------------------------------
# Point-wise pieces shared by both implementations.
# ---------------------------------------------------------------------------
def inverse_tonemap(x):
    """Brooks et al.'s inverse of the smoothstep tone curve.

    Args:
        x (np.ndarray): any shape, values in [0, 1].

    Returns:
        np.ndarray: same shape, ``0.5 - sin(asin(1 - 2x) / 3)``.
    """
    x = np.clip(x, 0.0, 1.0)
    return 0.5 - np.sin(np.arcsin(1.0 - 2.0 * x) / 3.0)


def _gains(params):
    """Forward (white balance) gains, (3,) in RGB order."""
    g = params['rgb_gain']
    return np.array([params['red_gain'] * g, g, params['blue_gain'] * g])


_INFLECTION = 0.9  # Brooks et al.'s highlight protection threshold


def _highlight_mask(gray):
    """Brooks et al.'s ``(max(gray - 0.9, 0) / 0.1) ** 2``: 0 below the
    inflection point, 1 at white."""
    return np.square(np.maximum(gray - _INFLECTION, 0.0) / (1.0 - _INFLECTION))


def _safe_inverse_gains(gray, params):
    """Brooks et al.'s highlight-protected inverse gains (``safe_invert_gains``).

    ``max(m + (1 - m) / g, 1 / g)`` with ``m`` the highlight mask of the
    camera image's gray, so a clipped white pixel keeps its raw value instead
    of being dimmed by ``1 / g``.

    Processing divides by these same per-pixel gains rather than multiplying
    by the plain gains ``g``. Brooks et al.'s ``process`` multiplies by ``g``
    and then clips to 1, which returns a raw white ``(1, 1, 1)`` to white;
    here the darkening ``k`` comes between, the clip no longer acts, and
    ``g`` alone would turn a clipped white (raw ``k * (1, 1, 1)``) into
    ``k * g``: magenta. With the per-pixel inverse the colour round trip is
    exact for every pixel, so saturated pixels stay neutral.

    Args:
        gray (np.ndarray): (..., 1) mean of the camera image's channels.
        params (dict): from :func:`sample_params`.

    Returns:
        np.ndarray: (..., 3) float64 gains, in RGB order.
    """
    inv = 1.0 / _gains(params)
    mask = _highlight_mask(gray)
    return np.maximum(mask + (1.0 - mask) * inv, inv)


# Rec. 709 luma of linear RGB: what chroma_nr keeps.
LUMA709 = np.array([0.2126, 0.7152, 0.0722])


# ---------------------------------------------------------------------------
# Reference implementation: one readable numpy statement a step.
# ---------------------------------------------------------------------------
def apply_reference(img, params, rng, channel_order='rgb'):
    """The degradation chain, step by step in plain numpy (slow, exact).

    The chain's one home is the fast path (:func:`apply` and its step
    functions). This is an independent second writing of it, kept only as
    the peer that checks it: tests/lowlight/test_isp.py and
    tests/lowlight/test_target_presets.py compare :func:`apply` with it
    (within one 8-bit level without noise), and
    ``benchmarks/bench_lowlight.py`` times against it. It shares with the
    fast path only the point-wise pieces (:func:`inverse_tonemap`,
    :func:`_safe_inverse_gains`) and :func:`expose`; change both together.

    Args:
        img (np.ndarray): (H, W, 3) uint8 in [0, 255] or float32 in [0, 1].
        params (dict): from :func:`sample_params`.
        rng (np.random.Generator): the noise source.
        channel_order (str): 'rgb' or 'bgr' (what cv2/mmcv load).

    Returns:
        np.ndarray: (H, W, 3), the input's dtype.
    """
    _check_image(img)
    params = expose(img, params, channel_order)
    x = img.astype(np.float64) / 255.0 if img.dtype == np.uint8 else \
        img.astype(np.float64)
    if channel_order == 'bgr':
        x = x[..., ::-1]
    gamma = params['gamma']
    rgb2cam = np.asarray(params['rgb2cam'], dtype=np.float64)
    # 1. unprocess
    x = inverse_tonemap(x)
    x = np.maximum(x, 1e-8) ** gamma
    x = x @ rgb2cam.T
    safe = _safe_inverse_gains(x.mean(axis=-1, keepdims=True), params)
    x = x * safe
    # 2. darken
    x = x * params['k']
    # 3. shot and read noise
    var = np.maximum(x * params['shot'] + params['read'], 0.0)
    x = x + np.sqrt(var) * rng.standard_normal(x.shape)
    # 4. quantise (with chroma_nr: signed, below a black-level pedestal)
    nr = int(params.get('chroma_nr', 0))
    low = -1.0 if nr else 0.0
    levels = 2.0 ** params['bits'] - 1
    x = np.round(np.clip(x, low, 1.0) * levels) / levels
    # 5. process: undo the protected gains of step 1, pixel by pixel
    # (plain gains would turn clipped white magenta, see _safe_inverse_gains).
    x = x / safe
    x = np.clip(x, low, 1.0) @ np.linalg.inv(rgb2cam).T
    x = x * np.asarray(params.get('tint', (1.0, 1.0, 1.0)))
    if nr:
        # chroma noise reduction: box-filter rgb - luma (cv2.blur's border).
        from scipy.ndimage import uniform_filter
        y = x @ LUMA709[:, None]
        x = y + uniform_filter(x - y, size=(nr, nr, 1), mode='mirror')
    black = params.get('black', 0.0)
    x = np.clip((x - black) / (1.0 - black), 0.0, 1.0) ** (1.0 / gamma)
    if channel_order == 'bgr':
        x = x[..., ::-1]
    if img.dtype == np.uint8:
        return np.round(x * 255.0).astype(np.uint8)
    return x.astype(np.float32)


# ---------------------------------------------------------------------------
# Fast implementation.
# ---------------------------------------------------------------------------
_POOL_SIZE = 1 << 22
_POOL = []


def _pool():
    """The noise pool of :func:`normal_noise` (made once per process)."""
    if not _POOL:
        pool = np.random.default_rng(0x10A11).standard_normal(
            _POOL_SIZE, dtype=np.float32)
        pool.setflags(write=False)
        _POOL.extend([pool, float(pool.max())])
    return _POOL[0]


def build_noise_pool():
    """Build this process's noise pool now (:func:`normal_noise` builds it on
    first use otherwise): processes forked after it share its 16 MB of
    pages, so the memory and the cache hold one copy instead of one a
    worker (the 2-worker converter ran 15 % faster). The values are the
    same either way."""
    _pool()


def _pool_max():
    """The largest value of the noise pool."""
    _pool()
    return _POOL[1]


def normal_noise(rng, n):
    """``n`` standard normal float32 values, fast.

    A fixed pool of 4M i.i.d. normals (made once per process from a fixed
    seed) is read from a random offset, so the draw costs a slice instead of
    ~10 ns a value; values within one draw are i.i.d., draws for different
    images overlap only at random shifts.

    Args:
        rng (np.random.Generator): picks the offsets.
        n (int): how many values.

    Returns:
        np.ndarray: (n,) float32; a read-only view into the pool when
        ``n <= 2**21``.
    """
    pool = _pool()
    half = _POOL_SIZE // 2
    if n <= half:
        off = int(rng.integers(0, _POOL_SIZE - n + 1))
        return pool[off:off + n]
    chunks, left = [], n
    while left > 0:
        m = min(left, half)
        off = int(rng.integers(0, _POOL_SIZE - m + 1))
        chunks.append(pool[off:off + m])
        left -= m
    return np.concatenate(chunks)


# Small caches: the gamma changes per image, but the instances of one image
# (RandomLowLight) and repeated replays share it.
_LUT_CACHE = {}
_LUT_CACHE_SIZE = 16


def _cached(key, make, *args):
    """``_LUT_CACHE[key]``, made by ``make(*args)`` on a miss (no closure a
    call on the hit path)."""
    lut = _LUT_CACHE.get(key)
    if lut is None:
        if len(_LUT_CACHE) >= _LUT_CACHE_SIZE:
            _LUT_CACHE.pop(next(iter(_LUT_CACHE)))  # oldest first
        lut = _LUT_CACHE[key] = make(*args)
    return lut


def _input_lut(gamma):
    """uint8 -> linear float32 (256,): inverse tone map, then ``x ** gamma``."""
    return _cached(('in', gamma), _make_input_lut, gamma)


def _make_input_lut(gamma):
    return (_tonemapped_levels() ** gamma).astype(np.float32)


@functools.lru_cache(maxsize=1)
def _tonemapped_levels():
    """``max(inverse_tonemap(v / 255), 1e-8)`` of the 256 levels, float64,
    made once (read-only)."""
    v = np.maximum(inverse_tonemap(np.arange(256, dtype=np.float64) / 255.0), 1e-8)
    v.setflags(write=False)
    return v


_OUT_BITS = 16
_U16_MAX = (1 << _OUT_BITS) - 1


_LOG_INDEX = []


def _log_index():
    """log(i / (2**16 - 1)) for every 16-bit index, float32, made once.

    log(0) is stood in by -1e4, whose exp is 0.
    """
    if not _LOG_INDEX:
        v = np.arange(1 << _OUT_BITS, dtype=np.float64) / _U16_MAX
        v[0] = 1.0
        v = np.log(v)
        v[0] = -1e4
        _LOG_INDEX.append(v.astype(np.float32).reshape(256, -1))
    return _LOG_INDEX[0]


def _output_lut(gamma, top=_U16_MAX):
    """16-bit index of linear [0, 1] -> uint8 sRGB, ``round(255 x^(1/g))``.

    16 bits, because the darkest tones matter most here: above index 8 one
    index step moves the output by under one level even for gamma 3.5. The
    gamma changes with every image, so the LUT is built as
    ``exp(log(x) / g)`` on a log table made once (3 vector passes, about 2.5x
    faster than ``x ** (1 / g)``). A black point is not in the LUT: it is an
    affine map of the index (:func:`_index_map`), so that the LUT stays the
    same for every black point.

    Only the rows of 256 entries up to index ``top`` are built (an image
    at darkness ``k`` reads about the first ``k`` of the LUT); a later call
    with the same gamma and a higher ``top`` builds the rest. Whole rows keep
    every entry on cv2.exp's vector path, so an entry does not depend on
    how many were built with it.

    Returns:
        np.ndarray: (2**16,) uint8, valid at the indices up to ``top``.
    """
    entry = _cached(('out', gamma), _new_output_lut)
    lut, done = entry
    need = (int(top) >> 8) + 1
    if need > done:
        log = _log_index()
        t = np.multiply(log[done:need], np.float32(1.0 / gamma))
        cv2.exp(t, t)
        cv2.convertScaleAbs(t, alpha=255.0,  # rounds, saturates
                            dst=lut.reshape(log.shape)[done:need])
        entry[1] = need
    return lut


def _new_output_lut():
    """An unbuilt output LUT entry: the table and how many rows are built."""
    return [np.empty(1 << _OUT_BITS, np.uint8), 0]


def _lookup16(lut, idx, out=None):
    """``lut[idx]`` of a 2**16-entry LUT and uint16 indices. Every uint16
    is an index of the LUT, so numpy's 'wrap' mode (a fifth faster than
    'clip', which 'raise' also pays with a copy of ``out``) never wraps."""
    return np.take(lut, idx, mode='wrap', out=out)


def _index_map(black):
    """``(scale, offset)`` of the output LUT's index of a linear value ``x``
    with the black point ``b``: ``index = scale * x + offset`` is
    ``(2**16 - 1) (x - b) / (1 - b)``; the saturating uint16 conversion
    clips it to the LUT (the black crush below ``b``)."""
    scale = _U16_MAX / (1.0 - black)
    return scale, -black * scale


def _check_image(img):
    if not isinstance(img, np.ndarray) or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError('expected an (H, W, 3) image array, got '
                         f'{getattr(img, "shape", type(img))}')
    if img.dtype not in (np.uint8, np.float32):
        raise ValueError(f'expected a uint8 or float32 image, got {img.dtype}')


# Pixels per block: the float32 temporaries of a block (~0.8 MB each) stay in
# cache; a whole 640x480 image at once is memory-bound and ~2x slower.
_BLOCK_PIXELS = 1 << 16


def apply(img, params, rng, channel_order='rgb'):
    """Apply one sampled degradation (fast path).

    Matches :func:`apply_reference` to within one 8-bit level when noise is
    off; with noise, the noise values come from :func:`normal_noise`. Large
    images are processed in blocks of rows; the noise is drawn block by
    block from ``rng``, so results depend only on the inputs. A target
    preset's parameters are exposed for this image first (:func:`expose`).

    The steps, each a function: :func:`_unprocess` (1-2),
    :func:`_add_noise` (3), :func:`_quantise` (4), then step 5 as one
    fused uint16 pass for 8-bit outputs (:func:`_process_to_index`), or
    :func:`_process` and :func:`_output_curve`; with ``chroma_nr`` the
    processed blocks are kept (signed) and :func:`_finish_signed` filters
    the chroma over the whole image.

    Args:
        img (np.ndarray): (H, W, 3) uint8 in [0, 255] or float32 in [0, 1];
            not modified.
        params (dict): from :func:`sample_params` (or :func:`expose`).
        rng (np.random.Generator): the noise source.
        channel_order (str): 'rgb' or 'bgr' (what cv2/mmcv load).

    Returns:
        np.ndarray: (H, W, 3), the input's dtype and shape.
    """
    _check_image(img)
    if channel_order not in ('rgb', 'bgr'):
        raise ValueError(f"channel_order must be 'rgb' or 'bgr', got "
                         f'{channel_order!r}')
    if not img.flags.c_contiguous:
        img = np.ascontiguousarray(img)
    params = expose(img, params, channel_order)
    c = _chain_constants(params, channel_order, img.dtype)
    h, w = img.shape[:2]
    rows = max(1, _BLOCK_PIXELS // max(w, 1))
    if c['path'] == 'signed':
        # The box filter spans block borders: blocks give the signed linear
        # image, chroma and the output curve run on the whole of it.
        out = _scratch('signed', img.shape, np.float32)
    else:
        out = np.empty(img.shape, img.dtype)
    for y in range(0, h, rows):
        _apply_block(img[y:y + rows], c, rng, out[y:y + rows])
    if c['path'] == 'signed':
        return _finish_signed(out, img.dtype, c['gamma'], c['from_ycc'], c['nr'],
                              c['black'], rows)
    return out


def _path(dtype, c):
    """Which ending of the chain a block takes (:func:`_apply_block`):
    'signed' with chroma_nr (processed signed values, finished on the whole
    image by :func:`_finish_signed`), 'index' for uint8 at most 16 bits
    (steps 4-5 fused to the output LUT's index), 'float' otherwise."""
    if c['nr']:
        return 'signed'
    return 'index' if dtype == np.uint8 and c['levels'] <= _U16_MAX else 'float'


# Scratch arrays of the fast path, reused from call to call (per thread).
# Fresh temporaries of a few hundred kB each cost page faults on every call
# wherever malloc hands them back to the system in between (glibc's mmap and
# trim thresholds): that tripled the time of a 256x192 crop in one process
# and not in another. Arrays over _SCRATCH_MAX values are not kept.
_SCRATCH = threading.local()
_SCRATCH_MAX = 1 << 22


def _scratch(name, shape, dtype):
    """An uninitialised C-contiguous array of ``shape`` and ``dtype``, a view
    of this thread's scratch array ``name`` (grown as needed); a fresh array
    when it is larger than ``_SCRATCH_MAX`` values. Callers never return
    one, nor hold one across another call that uses the same name."""
    views = getattr(_SCRATCH, 'views', None)
    if views is None:
        views = _SCRATCH.views = {}
    view = views.get((name, shape, dtype))
    if view is not None:  # the view of this shape made before
        return view
    n = math.prod(shape)
    if n > _SCRATCH_MAX:
        return np.empty(shape, dtype)
    pool = getattr(_SCRATCH, 'arrays', None)
    if pool is None:
        pool = _SCRATCH.arrays = {}
    key = (name, np.dtype(dtype))
    buf = pool.get(key)
    if buf is None or buf.size < n:
        buf = pool[key] = np.empty(n, key[1])
        # views of the old buffer would keep it alive
        for k in [k for k in views if k[0] == name and np.dtype(k[2]) == key[1]]:
            del views[k]
    if len(views) >= 64:
        views.clear()
    view = views[(name, shape, dtype)] = buf[:n].reshape(shape)
    return view


def _chain_constants(params, channel_order, dtype):
    """The matrices and scalars of one parameter set, in the image's channel
    order (the matrices are permuted, not the pixels), and ``path``, the
    chain's ending for an image of ``dtype`` (:func:`_path`).

    The element-wise products are plain Python floats (the same IEEE
    float64 operations, in the same order, as numpy's broadcasting of
    them); the inverse stays numpy's (LAPACK's pivoting order). ``m2``, the
    float ending's matrix, is made only for the paths that read it."""
    r = params['rgb2cam']
    g = params['rgb_gain']
    gains = [params['red_gain'] * g, g, params['blue_gain'] * g]  # _gains
    k = float(params['k'])
    tint = [float(t) for t in params.get('tint', (1.0, 1.0, 1.0))]
    luma = LUMA709
    if channel_order == 'bgr':
        # both axes reversed: the values of p @ rgb2cam @ p, p the reversal
        r = [row[::-1] for row in r[::-1]]
        gains, tint, luma = gains[::-1], tint[::-1], luma[::-1]
    r = [[float(v) for v in row] for row in r]
    rgb2cam = np.array(r, dtype=np.float64)
    inv = [1.0 / t for t in gains]
    nr = int(params.get('chroma_nr', 0))
    levels = float(2 ** int(params['bits']) - 1)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    # The camera image's gray is w . lin with w the column means of rgb2cam
    # (weights summing to 1, positive for these matrices), so it can pass the
    # inflection point only where some channel passes inflection / sum(w > 0):
    # blocks without bright pixels skip the test.
    gray_w = [(r00 + r10 + r20) / 3.0, (r01 + r11 + r21) / 3.0,
              (r02 + r12 + r22) / 3.0]  # rgb2cam.mean(axis=0)
    # highlight pixels undo their own protected gains (see
    # _safe_inverse_gains): the inverse CCM alone, per-pixel gains apart.
    ri = _inv(rgb2cam, r).tolist()
    cam2rgb = [[t * v for v in row] for t, row in zip(tint, ri)]
    # white balance + inverse CCM + tint in one matrix
    g0, g1, g2 = gains
    process = [[row[0] * g0, row[1] * g1, row[2] * g2] for row in cam2rgb]
    ki = [k * t for t in inv]
    c = dict(gamma=float(params['gamma']), rgb2cam=rgb2cam, inv=np.array(inv), k=k, nr=nr,
             black=float(params.get('black', 0.0)), levels=levels,
             shot=float(params['shot']), read=float(params['read']),
             m1=np.array([[t * v for v in row] for t, row in zip(ki, r)], np.float32),
             gray_w=np.array([gray_w], np.float32),
             bound=_INFLECTION / sum(v for v in gray_w if v > 0))
    if nr:
        # chroma_nr works in (luma, ch0 - luma, ch2 - luma): processing maps
        # straight there, so that only the two chroma planes are blurred and
        # one 3x3 transform a block returns to RGB (see _finish_signed).
        to_ycc = _ycc_matrix(luma)
        process, cam2rgb = to_ycc @ np.array(process), to_ycc @ np.array(cam2rgb)
        c['from_ycc'] = _from_ycc(channel_order)
        process = process.tolist()
    else:
        cam2rgb = np.array(cam2rgb)
    c['cam2rgb'] = cam2rgb
    c['path'] = path = _path(dtype, c)
    if path != 'index':
        c['m2'] = np.array(process, np.float32)
    # the same, with 1/levels folded in, to the output LUT's 16-bit index
    # with the black point (the fused uint8 path, levels <= 2**16 - 1): one
    # affine 3x4 matrix.
    scale, offset = _index_map(c['black'])
    s = scale / levels
    c['m2_u16'] = np.array([[row[0] * s, row[1] * s, row[2] * s, offset] for row in process],
                           np.float32)
    # The top of the raw values (before noise) that the quantisation's clip
    # at the top level can meet: lin <= 1, and highlight pixels' gains
    # (_unprocess) are at most max(1, inv); see _add_noise and
    # _process_to_index.
    c['x_top'] = k * max(1.0, max(inv)) * max(sum(v for v in row if v > 0) for row in r)
    return c


def _inv(m, rows=None):
    """``np.linalg.inv`` of a (3, 3) float64 matrix (``rows``: its values
    as nested lists, when the caller has them): the same LAPACK call
    (the gufunc ``np.linalg.inv`` calls inside an ``errstate`` block that
    costs several times the inversion; :mod:`lowlight_mm.compat` item 7),
    the same values; a singular or non-finite input (a determinant of 0 or
    not finite, or a result that is not finite) goes through
    ``np.linalg.inv``, which raises as before."""
    if _UMATH_INV is not None:
        (a, b, c), (d, e, f), (g, h, i) = m.tolist() if rows is None else rows
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        if det != 0.0 and math.isfinite(det):
            inv = _UMATH_INV(m, signature='d->d')
            if math.isfinite(inv.sum()):
                return inv
    return np.linalg.inv(m)


_UMATH_INV = numpy_inv_gufunc()  # the gufunc behind np.linalg.inv (compat item 7)


@functools.lru_cache(maxsize=2)
def _from_ycc(channel_order):
    """(3, 3) float32 inverse of :func:`_ycc_matrix` in a channel order
    (read-only: shared between calls)."""
    luma = LUMA709[::-1] if channel_order == 'bgr' else LUMA709
    m = np.linalg.inv(_ycc_matrix(luma)).astype(np.float32)
    m.setflags(write=False)
    return m


def _ycc_matrix(luma):
    """(3, 3) linear RGB (any channel order) -> (luma, ch0 - luma, ch2 - luma)."""
    e = np.eye(3)
    return np.stack([luma, e[0] - luma, e[2] - luma])


def _finish_signed(t, dtype, gamma_out, from_ycc, nr, black=0.0, rows=None):
    """chroma_nr's last steps on the whole signed image.

    ``t`` holds (luma, ch0 - luma, ch2 - luma): the chroma planes are
    box-filtered (what the reference writes as ``y + blur(x - y)``; the
    third chroma is a linear combination of these) into a scratch array
    (``t`` is left as it is), then per block of ``rows`` one 3x3 transform
    back to RGB and the output LUT, which stay in cache.

    Args:
        t (np.ndarray): (H, W, 3) float32, processed linear values (signed),
            in the luma/chroma basis.
        dtype: np.uint8 or np.float32, the output's.
        gamma_out (float): the output gamma.
        from_ycc (np.ndarray): (3, 3) float32, back to the image's channels.
        nr (int): box size of the chroma filter.
        black (float): the black point of the output curve.
        rows (int, optional): rows per block of the last steps.

    Returns:
        np.ndarray: (H, W, 3) of ``dtype``.
    """
    # out of place, then the luma plane copied over: one plane's pass less
    # than setting it aside and back (the same box filter values)
    b = cv2.blur(t, (nr, nr), dst=_scratch('blur', t.shape, np.float32))
    cv2.mixChannels([t], [b], [0, 0])
    t = b
    rows = rows or t.shape[0]
    if dtype == np.uint8:
        out = np.empty(t.shape, np.uint8)
        scale, offset = _index_map(black)
        # back to the channels and to the LUT's index in one affine 3x4 (the
        # float32 products of from_ycc * scale, the offset rounded to float32)
        m = np.empty((3, 4), np.float32)
        np.multiply(from_ycc, scale, out=m[:, :3])
        m[:, 3] = offset
        for r in range(0, t.shape[0], rows):
            block = t[r:r + rows]
            f = cv2.transform(block, m, dst=_scratch('x', block.shape, np.float32))
            idx = cv2.addWeighted(f, 1.0, f, 0.0, 0.0, dtype=cv2.CV_16U,  # rounds, saturates
                                  dst=_scratch('q', block.shape, np.uint16))
            lut = _output_lut(gamma_out, cv2.minMaxLoc(_flat(idx))[1])
            _lookup16(lut, idx, out[r:r + rows])
        return out
    return _output_curve(cv2.transform(t, from_ycc), dtype, gamma_out, black)


def _flat(a):
    """A 2-D view of an (h, w, 3) array, for cv2 calls with a scalar operand
    (cv2 reads a number as Scalar(v, 0, 0, 0): on 3 channels it would leave
    channels 1-2 to 0)."""
    return a.reshape(a.shape[0], -1)


def _unprocess(img, c):
    """Step 1-2 on a block: tone map + gamma through a LUT; CCM, inverse
    gains and ``k`` in one 3x3 matrix; the rare pixels past the highlight
    inflection get their protected gains (Brooks et al.).

    Returns:
        tuple: ``x`` (h, w, 3) float32 raw values, and ``hi``: the flat
        indices of the highlight pixels and their (n, 3) inverse gains, or
        None.
    """
    gamma = c['gamma']
    w = img.shape[1]
    if img.dtype == np.uint8:
        lut = _input_lut(gamma)
        lin = cv2.LUT(img, lut, dst=_scratch('lin', img.shape, np.float32))
        # the rows holding a level that can pass the inflection point (numpy,
        # not cv2.reduce: that starts OpenCV's thread pool, and a process
        # forked after it hangs in cv2.setNumThreads); first the image's
        # largest value, so that a crop with no value so bright skips the
        # row max
        level = int(np.searchsorted(lut, c['bound']))
        flat = _flat(img)
        rows = np.flatnonzero(flat.max(axis=1) >= level) \
            if level <= 255 and cv2.minMaxLoc(flat)[1] >= level else ()
        bright = len(rows) > 0
        if bright:
            r0, r1 = int(rows[0]), int(rows[-1]) + 1
    else:
        lin = np.maximum(inverse_tonemap(img), 1e-8).astype(np.float32)
        cv2.pow(lin, gamma, dst=lin)
        bright, r0, r1 = True, 0, img.shape[0]
    x = cv2.transform(lin, c['m1'], dst=_scratch('x', img.shape, np.float32))
    if not bright:
        return x, None
    gray = cv2.transform(lin[r0:r1], c['gray_w'])
    idx = np.flatnonzero(gray > _INFLECTION)
    if not len(idx):
        return x, None
    # The gain moves towards 1 in the highlights.
    m = _highlight_mask(gray.reshape(-1)[idx].astype(np.float64))[:, None]
    idx += r0 * w
    cam = lin.reshape(-1, 3)[idx].astype(np.float64) @ c['rgb2cam'].T
    eff = np.maximum(m + (1.0 - m) * c['inv'], c['inv'])
    x.reshape(-1, 3)[idx] = (c['k'] * cam * eff).astype(np.float32)
    return x, (idx, 1.0 / eff)  # step 5 of these pixels divides by eff


def _add_noise(x, c, rng):
    """Step 3, in place: ``x += sqrt(max(x * shot + read, 0)) * N(0, 1)``
    (the std in the scratch array of :func:`_unprocess`'s linear input,
    which is done with).

    On the 'index' path the ``max`` is left out: where ``x * shot + read``
    is negative, ``x`` itself is (shot, read > 0), the square root is NaN
    and so is the sum; the saturating uint16 conversion of
    :func:`_process_to_index` makes 0 of a NaN as of a negative value, so
    the quantised values are the same."""
    n = normal_noise(rng, x.size).reshape(x.shape)
    std = cv2.addWeighted(x, c['shot'], x, 0.0, c['read'],
                          dst=_scratch('lin', x.shape, np.float32))
    if not (c['path'] == 'index' and c['shot'] >= 0.0 and c['read'] >= 0.0):
        cv2.max(_flat(std), 0.0, dst=_flat(std))
    cv2.sqrt(std, std)
    cv2.accumulateProduct(std, n, x)  # x += std * n, one pass


def _quantise(x, levels, low):
    """Step 4, in place: ``round(clip(x, low, 1) * levels) / levels``.

    1/levels is not folded into the next matrix: cv2.transform loses
    precision (errors ~1e-2) on float32 values above 2**22."""
    np.multiply(x, levels, out=x)
    np.clip(x, low * levels, levels, out=x)
    np.rint(x, out=x)
    np.multiply(x, 1.0 / levels, out=x)
    return x


def _process(xq, c, hi, dst=None):
    """Step 5 in float: white balance + inverse CCM (+ tint, + the luma /
    chroma basis with chroma_nr) in one 3x3 transform (into ``dst``, else a
    new array); highlight pixels by their own gains. The reference clips
    between the gains and the CCM; only saturated pixels differ."""
    x = cv2.transform(xq, c['m2'], dst=dst)
    if hi is not None:
        idx, hi_inv = hi
        x.reshape(-1, 3)[idx] = (xq.reshape(-1, 3)[idx] * hi_inv) @ c['cam2rgb'].T
    return x


def _process_to_index(x, c, hi):
    """Steps 4-5 fused for 8-bit outputs (levels <= 2**16 - 1): quantise to
    uint16 (the saturating, rounding conversion clips at 0, a min at the
    top level), then white balance + inverse CCM straight to the 16-bit
    index of the output LUT (the transform rounds and saturates to
    [0, 1]); gamma and the 8-bit rounding are in the LUT."""
    levels = c['levels']
    q = cv2.addWeighted(x, levels, x, 0.0, 0.0, dtype=cv2.CV_16U,
                        dst=_scratch('q', x.shape, np.uint16))
    # 16 bits: the saturation is the clip; below, the clip at the top level
    # only where a value can reach it (:func:`_below_top`)
    if levels < _U16_MAX and not _below_top(c):
        cv2.min(_flat(q), levels, dst=_flat(q))
    if hi is not None:
        rows, hi_inv = hi
        q_hi = q.reshape(-1, 3)[rows]  # (a copy, before q becomes the index)
    # in place: one uint16 array less in cache (cv2.transform reads each
    # pixel before writing it)
    idx = cv2.transform(q, c['m2_u16'], dst=q)
    if hi is not None:
        scale, offset = _index_map(c['black'])
        v = (q_hi * hi_inv) @ (c['cam2rgb'].T * (scale / levels)) + offset
        idx.reshape(-1, 3)[rows] = np.clip(np.rint(v), 0, _U16_MAX)
    return idx


def _below_top(c):
    """Whether every noisy raw value of the chain ``c`` rounds below its top
    quantisation level: the raw values before noise are at most
    ``c['x_top']`` (:func:`_chain_constants`), the noise adds at most
    ``sqrt(x_top * shot + read)`` times the largest value of the noise pool
    (:func:`normal_noise`); with a margin for float32 rounding."""
    shot, read, x_top = c['shot'], c['read'], c['x_top']
    if not (shot >= 0.0 and read >= 0.0 and x_top >= 0.0):
        return False
    top = x_top + math.sqrt(x_top * shot + read) * _pool_max()
    return top * (1.0 + 1e-4) < 1.0


def _output_curve(x, dtype, gamma, black):
    """The output curve ``clip((x - black) / (1 - black), 0, 1) ** (1 /
    gamma)`` of processed linear values: through the 16-bit LUT for uint8,
    in place in float32 otherwise."""
    if dtype == np.uint8:
        scale, offset = _index_map(black)
        idx = cv2.addWeighted(x, scale, x, 0.0, offset, dtype=cv2.CV_16U)
        return _lookup16(_output_lut(gamma), idx)
    if black:
        np.multiply(np.subtract(x, black, out=x), 1.0 / (1.0 - black), out=x)
    np.clip(x, 0.0, 1.0, out=x)
    cv2.pow(x, 1.0 / gamma, dst=x)
    return x


def _apply_block(img, c, rng, out):
    """:func:`apply` on a block of rows, with the constants ``c`` ready, into
    ``out`` (the block's rows of the result): steps 1-3, then the ending of
    ``c['path']`` (:func:`_path`); 'signed' writes the processed, signed block
    in the luma/chroma basis."""
    x, hi = _unprocess(img, c)
    _add_noise(x, c, rng)
    if c['path'] == 'index':
        idx = _process_to_index(x, c, hi)
        top = cv2.minMaxLoc(_flat(idx))[1]
        _lookup16(_output_lut(c['gamma'], top), idx, out)
        return
    # signed: quantise below the black level too (a pedestal: clip at -1)
    signed = c['path'] == 'signed'
    xq = _quantise(x, c['levels'], -1.0 if signed else 0.0)
    if out.dtype != np.float32:  # uint8 beyond 16 bits: through a float block
        out[...] = _output_curve(_process(xq, c, hi), out.dtype, c['gamma'], c['black'])
        return
    x = _process(xq, c, hi, dst=out)
    if x is not out:  # (cv2 writes into a contiguous dst of its type)
        out[...] = x
    if not signed:
        _output_curve(out, out.dtype, c['gamma'], c['black'])


def synthesize(img, seed, *keys, preset='default', channel_order='rgb',
               **ranges):
    """Sample parameters from ``(seed, *keys)`` and apply them.

    The parameters come from ``derive_rng(seed, *keys)`` and the noise from
    ``derive_rng(seed, *keys, 'noise')``, so an image's result depends on its
    keys alone.

    Args:
        img (np.ndarray): (H, W, 3) uint8 or float32 image.
        seed (int): global seed.
        *keys: e.g. the image id.
        preset (str): a key of :data:`PRESETS`.
        channel_order (str): 'rgb' or 'bgr'.
        **ranges: overrides of :data:`DEFAULT_RANGES`.

    Returns:
        tuple[np.ndarray, dict]: the degraded image and its parameters.
    """
    params = expose(img, sample_params(derive_rng(seed, *keys), preset=preset, **ranges),
                    channel_order)
    out = apply(img, params, derive_rng(seed, *keys, 'noise'),
                channel_order=channel_order)
    return out, params
