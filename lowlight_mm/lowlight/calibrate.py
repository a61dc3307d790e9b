"""Fit the ISP's ranges so that the twins' statistics match a target's.

The target is a stats dict (:func:`.stats.image_stats`, or just ``mean`` and
``std`` as for :data:`.isp.ARID_STATS`), or frames to compute it from. The
twins are the ISP's output on a few source (day) images, resized to at most
256 pixels a side; each source image always draws its parameters and noise
from the same keys (``derive_rng(seed, 'calibrate', i)``, or the image ids
that the converter passes), so a candidate's twins vary smoothly with the
ranges (common random numbers) and the fit is deterministic.

The fit sets four camera settings (see :mod:`.isp`), each from the
statistic it mainly drives; the output is about
``((tint k x_lin - black) / (1 - black))**(1 / gamma)``:

* darkness: the centre ``c`` of the log-uniform
  ``darkness_range = (c / spread, c * spread)``, for the mean (monotone: a
  bracketed 1-D solve);
* black point ``black = beta * c``, for the std/mean ratio (monotone; as a
  fraction of ``c``, so that the darkness solve hardly moves the ratio);
* tint: ``log tint_ch += 0.5 * gamma * log`` of the channel's mean ratio
  relative to the overall one (half the closed-form step of the power law:
  the black point makes the curve steeper);
* noise (only when the target has a noise-level curve): ``shot_range``
  times a factor ``a``, the read noise following on Brooks et al.'s line
  (``read_line`` kept); shot noise alone would scale the noise std by
  ``sqrt(a)``: ``log a += 2 * mean log(target sigma / twin sigma)`` over the
  shared bins. Read noise is not fitted apart from the shot noise: the black
  point crushes the darkest tones, where it would show, and a fit of both
  traded one for the other at 2x on known cameras.

The iteration stops once the channel means are within 2 %, the mean std
within 3 % and the noise curve within 5 % (well inside the goals: 10, 15,
25 %), or after ``max_iter`` rounds.
"""
import dataclasses
import math
import time

import cv2
import numpy as np

from . import isp, stats as st

__all__ = ['calibrate', 'FitVector', 'fit_exposure', 'simulate', 'compare', 'source_frames',
           'TOLERANCES', 'target_stats', 'CAST_KEPT']

#: the fit's goals: relative errors of the per-channel mean, std and the
#: noise-level curve (over the intensities both cover).
TOLERANCES = dict(mean=0.10, std=0.15, noise=0.25)
_STOP = dict(mean=0.02, std=0.03, noise=0.05)
_FIT_SIDE = 256


def source_frames(frames, side=_FIT_SIDE):
    """The source images at most ``side`` pixels a side (INTER_AREA).

    Args:
        frames (list[np.ndarray]): (H, W, 3) uint8 RGB.

    Returns:
        list[np.ndarray]: resized copies, same order.
    """
    out = []
    for f in frames:
        s = side / max(f.shape[:2])
        if s < 1:
            f = cv2.resize(f, (max(1, round(f.shape[1] * s)), max(1, round(f.shape[0] * s))),
                           interpolation=cv2.INTER_AREA)
        out.append(np.ascontiguousarray(f))
    return out


def target_stats(target, max_frames=200):
    """A stats dict from a dict, a stats JSON path or footage paths.

    Args:
        target (dict | str | list[str]): a stats dict (``mean``, ``std``,
            optionally ``noise_curve``), a ``.json`` written by
            ``image_stats.py``, a preset name of :data:`.isp.ARID_STATS`, or
            what :func:`.stats.load_frames` reads.

    Returns:
        dict: with ``mean``, ``std`` and maybe ``noise_curve``.

    Raises:
        StatsError: footage below the minimum of :func:`.stats.check_footage`
            (too small a frame, no texture, too few pixels), or a dict whose
            mean or std is not 3 positive numbers (the fit takes their logs).
    """
    if isinstance(target, dict):
        for key in ('mean', 'std'):
            v = target.get(key)
            if not (v is not None and len(v) == 3 and all(t > 0 for t in v)):
                raise st.StatsError(f'the target stats: "{key}" must be 3 positive '
                                    f'numbers (RGB, full scale 1); got {v!r:.80}')
        return target
    if isinstance(target, str) and target in isp.ARID_STATS:
        return {k: list(v) for k, v in isp.ARID_STATS[target].items()}
    if isinstance(target, str) and target.lower().endswith('.json'):
        return st.load_stats(target)
    name = target if isinstance(target, str) else ', '.join(target)
    return st.image_stats(st.load_frames(target, max_frames=max_frames), source=name)


def simulate(sources, ranges, seed=0, keys=None):
    """The twins of ``sources`` under ``ranges`` (RGB in, RGB out).

    Args:
        sources (list[np.ndarray]): (H, W, 3) uint8 RGB day images.
        ranges (dict): complete ranges (:func:`.isp.resolve_ranges`).
        seed (int): the global seed.
        keys (list, optional): image ``i`` draws from ``derive_rng(seed,
            keys[i])`` as :func:`.isp.synthesize` does (the converter passes
            the image ids: the fit sees the very twins it will write);
            default ``('calibrate', i)``.

    Returns:
        list[np.ndarray]: (H, W, 3) uint8 RGB twins.
    """
    out = []
    for i, img in enumerate(sources):
        key = (keys[i], ) if keys is not None else ('calibrate', i)
        p = isp.sample_params(isp.derive_rng(seed, *key), **ranges)
        out.append(isp.apply(img, p, isp.derive_rng(seed, *key, 'noise')))
    return out


#: a bin is covered by a set of frames when it holds this share of their
#: flat pixels. Sparser bins are left out: in the bright tail of 20 frames
#: (1-3 % of the pixels, from a few frames) the estimates of twins and
#: target differed by 25-50 % with the shot noise recovered within 1.3x.
COVER = 0.03


def _curve(d):
    """(edges, intensity, sigma) of a stats dict's noise curve, uncovered
    bins NaN; None without a curve."""
    nc = d.get('noise_curve') if d else None
    if not nc:
        return None
    inten = np.array([np.nan if v is None else v for v in nc['intensity']], float)
    sigma = np.array([np.nan if v is None else v for v in nc['sigma']], float)
    if nc.get('count') is not None:
        count = np.asarray(nc['count'], float)
        sigma[count < COVER * count.sum()] = np.nan
    return np.asarray(nc['bin_edges'], float), inten, sigma


def compare(twin, target):
    """Relative errors of ``twin``'s statistics against ``target``'s.

    Args:
        twin, target (dict): stats dicts (``mean``, ``std``, optional
            ``noise_curve`` on the same bins).

    Returns:
        dict: ``mean`` and ``std`` (3,) lists of ``twin / target - 1``;
        ``noise`` (bins,) list of ``sigma ratio - 1`` (None outside the
        bins both cover, see :data:`COVER`) and ``noise_max`` (max abs over the shared bins), or
        None without a target curve; ``noise_range`` the shared intensities.
    """
    out = dict(mean=(np.divide(twin['mean'], target['mean']) - 1).tolist(),
               std=(np.divide(twin['std'], target['std']) - 1).tolist(),
               noise=None, noise_max=None, noise_range=None)
    a, b = _curve(twin), _curve(target)
    if a is None or b is None:
        return out
    if len(a[0]) != len(b[0]) or not np.allclose(a[0], b[0]):
        raise ValueError('the noise curves have different bins')
    shared = np.isfinite(a[2]) & np.isfinite(b[2]) & (b[2] > 0)
    if not shared.any():
        return out
    r = np.full(len(a[2]), np.nan)
    r[shared] = a[2][shared] / b[2][shared] - 1
    edges = a[0]
    idx = np.flatnonzero(shared)
    out.update(noise=[None if not np.isfinite(v) else float(v) for v in r],
               noise_max=float(np.nanmax(np.abs(r))),
               noise_range=[float(edges[idx[0]]), float(edges[idx[-1] + 1])])
    return out


def _twin_stats(twins, bins, with_noise):
    mean, std = st.channel_stats(twins)
    d = dict(mean=mean.tolist(), std=std.tolist())
    if with_noise:
        nc = st.noise_level_curve(twins, bins=bins)
        d['noise_curve'] = dict(bin_edges=nc['bin_edges'].tolist(),
                                intensity=nc['intensity'].tolist(),
                                sigma=nc['sigma'].tolist(),
                                count=nc['count'].tolist())
    return d


_LOG_K_MIN = math.log(1e-5)
_BLACK_MAX, _BETA_MAX = 0.05, 1.0


def _solve_increasing(f, lo, hi, target, tol, max_eval=12):
    """``x`` in [lo, hi] with ``f(x) = target`` for increasing ``f``.

    Regula falsi with the Illinois modification (robust like bisection,
    near-secant speed); a bound when the target lies outside ``f``'s range.
    """
    flo, fhi = f(lo) - target, f(hi) - target
    if flo >= 0:
        return lo
    if fhi <= 0:
        return hi
    side = 0
    x = lo
    for _ in range(max_eval):
        x = (lo * fhi - hi * flo) / (fhi - flo)
        fx = f(x) - target
        if abs(fx) < tol:
            break
        if fx < 0:
            lo, flo = x, fx
            if side == -1:
                fhi /= 2
            side = -1
        else:
            hi, fhi = x, fx
            if side == 1:
                flo /= 2
            side = 1
    return x


def _solve_near(f, x0, step, lo, hi, target, tol):
    """:func:`_solve_increasing` on a bracket grown from ``x0`` by doubling
    ``step``: a warm start costs a few evaluations, not a whole bisection."""
    f0 = f(x0) - target
    if abs(f0) < tol:
        return x0
    sign = 1.0 if f0 < 0 else -1.0  # increasing f: go up when below target
    a = x0
    while True:
        b = min(hi, max(lo, a + sign * step))
        fb = f(b) - target
        if (fb > 0) == (f0 < 0) or b in (lo, hi):
            break
        a, f0, step = b, fb, 2 * step
    left, right = (a, b) if a < b else (b, a)
    return _solve_increasing(f, left, right, target, tol)


def _sig(x, digits=5):
    """``x`` rounded to ``digits`` significant digits (readable manifests)."""
    return float(f'{x:.{digits}g}')


#: share of the target's colour cast that a target preset keeps (ARID v1.5's
#: own cast, R 9 % above the channels' average, would break the 5 % goal;
#: 40 % of it keeps every channel within 10 % of the target's mean).
CAST_KEPT = 0.4


def fit_exposure(target, sources, preset='arid', seeds=(0, ), cast_kept=CAST_KEPT,
                 max_iter=6, keys=None, log=None):
    """Fit a target preset's auto-exposure targets (:func:`.isp.expose`) so
    that its twins, noise included, have ``target``'s statistics.

    :func:`.isp.expose` meets its noise-free targets on every image; the
    noise then lifts the mean and the std by about the same share on any
    image (the exposure sets the signal level the noise is added to). A
    fixed-point iteration divides that share out: each channel's mean target
    by the twins' mean over the goal, the std/mean target likewise.

    Args:
        target: see :func:`target_stats`.
        sources (list[np.ndarray]): (H, W, 3) uint8 RGB day images.
        preset (str): a preset with ``exposure`` (its other ranges stay).
        seeds (list[int]): the twins of these seeds are pooled.
        cast_kept (float): the goal's channel means are the target's average
            plus this share of each channel's deviation from it.
        max_iter (int): rounds at most (stops when the means are within 1 %
            and the std within 2 %).
        keys (list, optional): the sources' keys (see :func:`simulate`).
        log (callable, optional): called with one line per round.

    Returns:
        dict: ``exposure`` (the fitted 4 targets), ``goal`` (mean, std),
        ``twin`` (mean, std), ``errors`` (relative, against ``goal``),
        ``iterations``.
    """
    tgt = target_stats(target)
    t_mean, t_std = np.asarray(tgt['mean'], float), np.asarray(tgt['std'], float)
    goal = t_mean.mean() + cast_kept * (t_mean - t_mean.mean())
    goal_cv = t_std.mean() / t_mean.mean()
    base = isp.resolve_ranges(preset)
    if not base.get('exposure'):
        raise ValueError(f'preset {preset!r} has no exposure targets to fit')
    sources = source_frames(sources)
    ae = np.concatenate([goal, [goal_cv]])
    for it in range(1, max_iter + 1):
        full = dict(base, exposure=tuple(_sig(v) for v in ae))
        twins = [t for sd in seeds for t in simulate(sources, full, sd, keys)]
        m, sd_ = st.channel_stats(twins)
        err_m, err_cv = m / goal - 1, (sd_.mean() / m.mean()) / goal_cv - 1
        if log:
            log(f'fit_exposure: round {it}: mean err {np.round(err_m, 4).tolist()}, '
                f'std/mean err {err_cv:.4f}')
        if np.abs(err_m).max() < 0.01 and abs(err_cv) < 0.02:
            break
        # The level in full steps, the channels' balance in half steps: the
        # chroma noise reduction couples the channels (a channel's output is
        # the luma plus its blurred chroma), full steps there oscillate.
        level = float(np.mean(err_m))
        ae[:3] = ae[:3] / ((1 + level) * (1 + 0.5 * (err_m - level)))
        ae[3] = ae[3] / (1 + err_cv)
    return dict(exposure=[_sig(v) for v in ae], goal=dict(mean=goal.tolist(),
                std=(goal * goal_cv).tolist()),
                twin=dict(mean=m.tolist(), std=sd_.tolist()),
                errors=dict(mean=err_m.tolist(), cv=float(err_cv)), iterations=it)


@dataclasses.dataclass(frozen=True)
class FitVector:
    """The fit's free parameters, on the scales its steps work in.

    Attributes:
        log_c (float): log of the darkness centre ``c``.
        beta (float): the black point as a fraction of ``c``: scaling ``c``
            then scales signal and black point alike, the std/mean ratio
            hardly moves, and the two 1-D solves barely interact.
        log_tint (np.ndarray): (3,) log of the white-balance tint.
        log_a (float): log of the noise factor (shot and read alike).
    """
    log_c: float
    beta: float
    log_tint: np.ndarray
    log_a: float = 0.0

    @classmethod
    def start(cls, base):
        """The vector at a resolved preset's ranges (``c`` the geometric
        centre of its ``darkness_range``)."""
        lo, hi = base['darkness_range']
        log_c = 0.5 * math.log(lo * hi)
        return cls(log_c=log_c, beta=float(base.get('black', 0.0)) / math.exp(log_c),
                   log_tint=np.log(np.asarray(base.get('tint', (1.0, 1.0, 1.0)), float)))

    def with_(self, **change):
        """A copy with ``change``d fields."""
        return dataclasses.replace(self, **change)

    def ranges(self, base, spread, with_noise):
        """The fitted ranges at this vector: overrides of ``base`` (a
        resolved preset), rounded to 5 significant digits."""
        c = math.exp(self.log_c)
        r = dict(darkness='loguniform',
                 darkness_range=(_sig(c / spread), _sig(min(1.0, c * spread))),
                 black=_sig(min(self.beta * c, _BLACK_MAX)),
                 tint=tuple(_sig(t) for t in np.exp(self.log_tint)),
                 chroma_nr=int(base.get('chroma_nr', 0)))
        if base.get('exposure'):
            # a target preset: the fitted fixed ranges replace its
            # auto-exposure (which would reset darkness, black and tint)
            r['exposure'] = ()
        if with_noise:
            a, shot = math.exp(self.log_a), base['shot_range']
            # shot * a; read follows on Brooks et al.'s line (read_line kept).
            r['shot_range'] = (_sig(shot[0] * a), _sig(shot[1] * a))
        return r


class _Twins:
    """What the fit measures: the pooled twins of the sources under a
    :class:`FitVector`'s ranges, and their statistics."""

    def __init__(self, sources, preset, ranges, seeds, keys, spread, with_noise, bins):
        self.sources, self.preset, self.overrides = sources, preset, dict(ranges or {})
        self.seeds, self.keys, self.spread = seeds, keys, spread
        self.with_noise, self.bins = with_noise, bins
        self.base = isp.resolve_ranges(preset, **self.overrides)

    def ranges(self, v):
        """:meth:`FitVector.ranges` on this fit's preset."""
        return v.ranges(self.base, self.spread, self.with_noise)

    def stats(self, v, noise=False):
        """``(fitted ranges, stats dict of the twins)`` at ``v``; the noise
        curve only with ``noise``."""
        fit = self.ranges(v)
        full = isp.resolve_ranges(self.preset, **dict(self.overrides, **fit))
        twins = [t for sd in self.seeds for t in simulate(self.sources, full, sd, self.keys)]
        return fit, _twin_stats(twins, self.bins, noise)

    def log_level(self, v):
        """``(log mean, log std/mean)`` of the twins at ``v``, guarded
        against all-black twins."""
        tw = self.stats(v)[1]
        m, s = max(np.mean(tw['mean']), 1e-6), max(np.mean(tw['std']), 1e-6)
        return math.log(m), math.log(s / m)


def _solve_level(twins, v, goal_mean, goal_cv, fit_black):
    """Coordinate steps, each a monotone 1-D solve: the darkness for the
    mean, then the black point for the std/mean ratio; then the darkness
    once more (in the darkest targets the noise floor does not scale with
    ``c``)."""
    def solve_c(v):
        return _solve_near(lambda t: twins.log_level(v.with_(log_c=t))[0], v.log_c, 0.5,
                           _LOG_K_MIN, 0.0, goal_mean, 0.005)

    v = v.with_(log_c=solve_c(v))
    if fit_black:
        v = v.with_(beta=_solve_near(lambda t: twins.log_level(v.with_(beta=t))[1], v.beta,
                                     0.05, 0.0, _BETA_MAX, goal_cv, 0.01))
        v = v.with_(log_c=solve_c(v))
    return v


def _tint_and_noise_step(v, twin, err, t_mean, expo, with_noise):
    """The closed-form steps: the tint from the channels' means relative to
    the overall one (output ~ tint**(1 / gamma); half steps, as the black
    point makes the output steeper than that power; the darkness carries
    the level), and the noise factor from the mean log sigma ratio over the
    shared bins, doubled (noise std ~ sqrt(a) at every intensity)."""
    m = np.asarray(twin['mean'])
    rel = np.log(t_mean / m) - math.log(t_mean.mean() / m.mean())
    log_tint = v.log_tint + 0.5 * expo * rel
    log_tint -= log_tint.mean()
    v = v.with_(log_tint=log_tint)
    if with_noise and err['noise'] is not None:
        lr = [-math.log1p(t) for t in err['noise'] if t is not None]
        v = v.with_(log_a=float(np.clip(v.log_a + 2 * np.mean(lr), -8, 8)))
    return v


def _converged(err, twin, t_std, with_noise):
    """Every statistic within :data:`_STOP` (the std as one ratio: its
    channel balance follows)."""
    return bool(np.abs(err['mean']).max() < _STOP['mean']
                and abs(np.mean(twin['std']) / t_std.mean() - 1) < _STOP['std']
                and (not with_noise or (err['noise_max'] is not None
                                        and err['noise_max'] < _STOP['noise'])))


def _round_line(it, err):
    nm = err['noise_max']
    return (f'calibrate: round {it}: mean err {np.round(err["mean"], 3).tolist()}, std err '
            f'{np.round(err["std"], 3).tolist()}, noise err max '
            f'{nm if nm is None else round(nm, 3)}')


def _within(err):
    """Per statistic, whether :func:`compare`'s errors ``err`` are within
    :data:`TOLERANCES` (``noise`` None without a noise curve)."""
    return dict(mean=bool(np.abs(err['mean']).max() <= TOLERANCES['mean']),
                std=bool(np.abs(err['std']).max() <= TOLERANCES['std']),
                noise=None if err['noise_max'] is None
                else bool(err['noise_max'] <= TOLERANCES['noise']))


def _check_inputs(sources, keys, spread, seed, seeds):
    """The seeds to pool; ValueError on what :func:`calibrate` refuses."""
    if not sources:
        raise ValueError('calibration needs at least one source image')
    if keys is not None and len(keys) != len(sources):
        raise ValueError(f'{len(keys)} keys for {len(sources)} source images')
    if spread < 1:
        raise ValueError(f'spread must be >= 1, got {spread}')
    for i, f in enumerate(sources):
        if min(f.shape[:2]) < st.MIN_SIDE:
            raise ValueError(f'source image {i} is {f.shape[1]}x{f.shape[0]} pixels; '
                             f'the noise estimator of the fit needs at least '
                             f'{st.MIN_SIDE}x{st.MIN_SIDE}')
    seeds = [seed] if seeds is None else [int(v) for v in seeds]
    if not seeds:
        raise ValueError('seeds must list at least one seed')
    return seeds


def calibrate(target, sources, preset='arid', ranges=None, seed=0, spread=3.0,
              max_iter=8, fit_noise=True, fit_black=True, keys=None, log=None,
              seeds=None):
    """Fit darkness, black point, tint (and noise) to ``target``.

    Args:
        target: see :func:`target_stats`.
        sources (list[np.ndarray]): (H, W, 3) uint8 RGB day images, e.g. the
            first 20 of the dataset to convert.
        preset (str): the starting preset; its other ranges (gamma, gains,
            bits, ``chroma_nr``) stay. A target preset's auto-exposure
            (``exposure``) is turned off in the fitted ranges: they are a
            fixed-range camera fitted to ``sources``.
        ranges (dict, optional): overrides of the preset to start from.
        seed (int): the fit's seed.
        seeds (list[int], optional): fit the twins of all these seeds,
            pooled, instead of ``seed``'s alone. For a preset meant for any
            seed: one seed's twins of a few hundred images carry that
            seed's draws of darkness and gamma (their pooled mean moves by
            several percent from seed to seed), and a fit to them keeps
            that draw's offset.
        spread (float): ``darkness_range`` is ``(c / spread, c * spread)``
            (capped at 1), log-uniform: the frames' spread in brightness.
        max_iter (int): rounds at most.
        fit_noise (bool): fit ``shot_range`` and ``read_line`` when the
            target has a noise-level curve.
        fit_black (bool): fit the black point (linear, at most 0.05 and the
            darkness centre) to the target's std/mean ratio; else keep the
            preset's.
        keys (list, optional): the sources' keys (see :func:`simulate`).
        log (callable, optional): called with one line per round.

    Returns:
        dict: ``ranges`` (overrides of ``preset``: pass them as ``ranges``
        with the same preset), ``preset``, ``base_ranges``, ``seed``, ``seeds``,
        ``spread``, ``target`` (mean, std, whether a noise curve), ``twin``
        (mean, std), ``errors`` (:func:`compare`), ``within`` (bool per
        statistic, against :data:`TOLERANCES`), ``iterations``, ``sources``,
        ``seconds``.

    Raises:
        ValueError: no source image, one under :data:`.stats.MIN_SIDE` a
            side, or a bad spread.
        StatsError: a target below the minimum (see :func:`target_stats`).
    """
    t0 = time.perf_counter()
    seeds = _check_inputs(sources, keys, spread, seed, seeds)
    tgt = target_stats(target)
    tcurve = _curve(tgt)
    with_noise = fit_noise and tcurve is not None
    twins = _Twins(source_frames(sources), preset, ranges, seeds, keys, spread, with_noise,
                   bins=len(tcurve[0]) - 1 if with_noise else 32)
    expo = float(np.mean(twins.base['gamma_range']))  # output ~ (... x_lin)**(1 / gamma)
    v = FitVector.start(twins.base)
    t_mean, t_std = np.asarray(tgt['mean'], float), np.asarray(tgt['std'], float)
    goal_mean = math.log(t_mean.mean())
    goal_cv = math.log(t_std.mean() / t_mean.mean())
    it, err = 0, None
    for it in range(1, max_iter + 1):
        v = _solve_level(twins, v, goal_mean, goal_cv, fit_black)
        fit, twin = twins.stats(v, noise=with_noise)
        err = compare(twin, tgt)
        if log:
            log(_round_line(it, err))
        if _converged(err, twin, t_std, with_noise) or it == max_iter:
            break
        v = _tint_and_noise_step(v, twin, err, t_mean, expo, with_noise)
    return dict(ranges=fit, preset=preset, base_ranges=dict(ranges or {}),
                seed=seed, seeds=seeds, spread=spread,
                target=dict(mean=list(map(float, t_mean)), std=list(map(float, t_std)),
                            noise_curve=tcurve is not None),
                twin=dict(mean=twin['mean'], std=twin['std']), errors=err,
                within=_within(err), iterations=it, sources=len(sources),
                seconds=round(time.perf_counter() - t0, 2))
