"""Discard unreliable keypoints: the pure numpy filter.

The method drops every joint whose confidence is below a threshold ``T``
(fitted on the bimodal score distribution) before the skeleton reaches the
action recogniser. :func:`filter_keypoints` is the core, used at conversion
time (``tools/dataset_converters/alphapose_to_mmaction.py --score-thr``), by
the streaming recogniser, and by the thin MMAction2 adapter
:class:`lowlight_mm.action.KeypointScoreFilter` (in the skeleton pipeline,
after ``PreNormalize2D``). :func:`filter_pose_instances` applies the same rule
to MMPose predictions. :func:`threshold_spec` turns the threshold settings a
config gives (a number, a thresholds file, a per-clip fit) into one
:class:`ThresholdSpec`. numpy only.
"""
from __future__ import annotations

import os.path as osp

import numpy as np

from .api import fit_threshold, load_threshold
from .common import ThresholdError

__all__ = ['FILTER_MODES', 'filter_keypoints', 'filter_pose_instances',
           'clip_threshold', 'ThresholdSpec', 'threshold_spec']

FILTER_MODES = ('zero', 'interpolate')


def _check_threshold(threshold):
    try:
        t = float(threshold)
    except (TypeError, ValueError):
        raise TypeError(f'threshold must be a real number, got {threshold!r}') from None
    if not np.isfinite(t):
        raise ValueError(f'threshold must be finite, got {threshold!r}')
    return t


def _check_arrays(keypoint, keypoint_score, need_time):
    keypoint = np.asarray(keypoint)
    keypoint_score = np.asarray(keypoint_score)
    if keypoint.ndim < 2 or keypoint.shape[-1] < 2:
        raise ValueError('keypoint must have shape (..., V, C) with C >= 2, got '
                         f'{keypoint.shape}')
    if keypoint_score.shape != keypoint.shape[:-1]:
        raise ValueError(f'keypoint_score must have shape {keypoint.shape[:-1]} to '
                         f'match keypoint {keypoint.shape}, got {keypoint_score.shape}')
    if need_time and keypoint.ndim != 4:
        raise ValueError("mode='interpolate' needs keypoint of shape (M, T, V, C), "
                         f'got {keypoint.shape}')
    bad = int(np.count_nonzero(~np.isfinite(keypoint_score)))
    if bad:
        raise ValueError(f'keypoint_score holds {bad} NaN/inf value(s); '
                         'a confidence must be a finite number')
    return keypoint, keypoint_score


def _interpolate_in_time(keypoint, keypoint_score, kept):
    """Fill dropped joints from the nearest kept frames of the same person/joint.

    Args:
        keypoint (np.ndarray): (M, T, V, C) coordinates.
        keypoint_score (np.ndarray): (M, T, V) confidences.
        kept (np.ndarray): (M, T, V) bool, the joints that pass the threshold.

    Returns:
        tuple[np.ndarray, np.ndarray]: new keypoint (M, T, V, C) and score
        (M, T, V) arrays.
    """
    M, T, V, _ = keypoint.shape
    t = np.arange(T).reshape(1, T, 1)
    # Index of the last kept frame at or before t, and the first at or after t.
    prev = np.maximum.accumulate(np.where(kept, t, -1), axis=1)
    nxt = np.flip(np.minimum.accumulate(np.flip(np.where(kept, t, T), axis=1), axis=1),
                  axis=1)
    has_prev, has_next = prev >= 0, nxt < T
    lo = np.where(has_prev, prev, np.where(has_next, nxt, 0))
    hi = np.where(has_next, nxt, lo)
    span = (hi - lo).astype(np.float64)
    # w = 0 at kept joints and at the held ends (lo == hi).
    w = np.divide(t - lo, span, out=np.zeros(span.shape), where=span > 0)

    # Channels last: coordinates and the score are interpolated alike, so an
    # interpolated joint carries the confidence of the detections it came from.
    full = np.concatenate([keypoint.astype(np.float64),
                           keypoint_score[..., None].astype(np.float64)], axis=-1)
    f_lo = np.take_along_axis(full, lo[..., None], axis=1)
    f_hi = np.take_along_axis(full, hi[..., None], axis=1)
    out = (1.0 - w)[..., None] * f_lo + w[..., None] * f_hi
    never = ~(has_prev | has_next)  # the joint is never kept in this clip
    out[never] = 0.0
    out[kept] = full[kept]  # kept joints pass through bit for bit
    return (out[..., :-1].astype(keypoint.dtype, copy=False),
            out[..., -1].astype(keypoint_score.dtype, copy=False))


def filter_keypoints(keypoint, keypoint_score, threshold, mode='zero'):
    """Drop the joints whose confidence is below ``threshold``.

    A joint is dropped when ``score < threshold``; a score equal to the
    threshold is kept. ``num_dropped`` counts only dropped joints that were
    detections (``score > 0``): a score of exactly 0 is how MMAction2 marks
    padded persons and missing frames, and counting those would make the
    number depend on padding instead of on the detector.

    Args:
        keypoint (np.ndarray): (M, T, V, C) coordinates, C >= 2 (persons,
            frames, joints, channels). For ``mode='zero'`` any leading shape
            (..., V, C) is accepted.
        keypoint_score (np.ndarray): (M, T, V) confidences (or (..., V)).
        threshold (float): the confidence threshold T.
        mode (str): ``'zero'`` sets the coordinates and score of every dropped
            joint to 0, the values MMAction2 pads persons with in the
            normalised frame. ``'interpolate'`` linearly interpolates the
            coordinates and the score of each dropped joint in time, from the
            nearest kept detections of the same person and joint; a joint
            before the first (after the last) kept detection holds that
            detection, and a joint never kept in the clip is zeroed.

    Returns:
        tuple[np.ndarray, np.ndarray, int]: new ``keypoint`` (M, T, V, C) and
        ``keypoint_score`` (M, T, V) arrays with the input dtypes (the inputs
        are never modified), and ``num_dropped``.

    Raises:
        ValueError: on mismatched shapes, an unknown mode, a non-finite
            threshold or non-finite scores.
    """
    if mode not in FILTER_MODES:
        raise ValueError(f'mode must be one of {FILTER_MODES}, got {mode!r}')
    t = _check_threshold(threshold)
    keypoint, keypoint_score = _check_arrays(keypoint, keypoint_score,
                                             need_time=mode == 'interpolate')
    dropped = keypoint_score < t
    num_dropped = int(np.count_nonzero(dropped & (keypoint_score > 0)))
    if mode == 'zero':
        kp = keypoint.copy()
        sc = keypoint_score.copy()
        kp[dropped] = 0
        sc[dropped] = 0
        return kp, sc, num_dropped
    kp, sc = _interpolate_in_time(keypoint, keypoint_score, ~dropped)
    return kp, sc, num_dropped


def filter_pose_instances(pred_instances, threshold):
    """Apply the threshold to MMPose predictions (one image), returning a copy.

    Joints below ``threshold`` get coordinates and score 0 (the ``'zero'``
    mode of :func:`filter_keypoints`; one image has no time axis to
    interpolate along).

    Args:
        pred_instances (mmengine.structures.InstanceData | dict): with
            ``keypoints`` (N, K, C) and ``keypoint_scores`` (N, K), as in
            ``PoseDataSample.pred_instances`` or a dumped prediction.
        threshold (float): the confidence threshold T.

    Returns:
        tuple: (a new object of the same type with filtered ``keypoints``
        and ``keypoint_scores``, ``num_dropped``).
    """
    kp, sc, n = filter_keypoints(pred_instances['keypoints'],
                                 pred_instances['keypoint_scores'], threshold)
    if isinstance(pred_instances, dict):
        out = dict(pred_instances)
        out['keypoints'], out['keypoint_scores'] = kp, sc
    else:
        out = pred_instances.clone()
        out.keypoints, out.keypoint_scores = kp, sc
    return out, n


def clip_threshold(keypoint_score, method='otsu', default=None, require_bimodal=True,
                   **options):
    """Fit a threshold on one clip's own scores, falling back to ``default``.

    Person-frames whose every score is exactly 0 are padding and are left out.
    The fallback is used when the clip's scores cannot be fitted (none, all
    equal, a collapsed mixture, no WMM crossing) and, with
    ``require_bimodal``, when they are not bimodal: a well-lit clip has one
    high mode, and splitting it would discard good joints.

    Args:
        keypoint_score (np.ndarray): (M, T, V) confidences.
        method (str): 'otsu', 'gmm' or 'wmm'.
        default (float | None): the fallback; None raises instead.
        require_bimodal (bool): fall back on unimodal clips too.
        **options: passed to :func:`lowlight_mm.thresholds.fit_threshold`.

    Returns:
        tuple[float, str]: the threshold and where it came from, ``'clip'``
        or ``'default: <cause>'``.
    """
    s = np.asarray(keypoint_score)
    if s.ndim >= 1 and s.size:
        s = s[np.any(s != 0, axis=-1)]
    try:
        res = fit_threshold(s.astype(np.float32, copy=False).reshape(-1), method, **options)
        if not res.found:
            cause = res.message
        elif require_bimodal and not res.bimodal:
            cause = 'the clip\'s scores are not bimodal'
        else:
            return float(res.threshold), 'clip'
    except ThresholdError as e:  # empty, degenerate, ...
        cause = str(e)
    if default is None:
        raise ValueError(f'cannot fit a per-clip {method} threshold ({cause}) and no '
                         'default was given')
    return float(default), f'default: {cause}'


class ThresholdSpec:
    """Where a filter's threshold comes from: fixed, a thresholds file, or each clip.

    Build it with :func:`threshold_spec`. ``resolve(keypoint_score)`` gives
    the threshold for one clip and its source.

    Attributes:
        value (float | None): the threshold, None when fitted per clip.
        source (str): 'fixed', 'file' or 'clip'.
        clip (dict | None): the per-clip fit's settings
            (:func:`clip_threshold`'s keyword arguments).
    """

    def __init__(self, value, source, clip=None):
        self.value, self.source, self.clip = value, source, clip

    def resolve(self, keypoint_score):
        """The threshold for one clip.

        Args:
            keypoint_score (np.ndarray): (M, T, V) the clip's confidences;
                read only when the threshold is fitted per clip.

        Returns:
            tuple[float, str]: the threshold and its source ('fixed', 'file',
            'clip' or 'default: <cause>').
        """
        if self.clip is not None:
            return clip_threshold(keypoint_score, **self.clip)
        return self.value, self.source


def threshold_spec(threshold):
    """Parse a filter's ``threshold`` setting.

    Args:
        threshold (float | dict): a float; ``dict(file='thresholds.json',
            method='otsu')``, read once from a file that
            ``tools/analysis/fit_threshold.py`` wrote; or
            ``dict(method='otsu', scope='clip', default=0.5)``, fitted on each
            clip's own scores, with ``default`` used when the clip's
            distribution is degenerate or (unless ``require_bimodal=False``)
            not bimodal. Other keys of a clip dict (``bins``, ...) go to the
            fitter.

    Returns:
        ThresholdSpec: the parsed setting.

    Raises:
        ValueError: on a malformed setting or a threshold outside [0, 1].
    """
    if not isinstance(threshold, dict):
        return ThresholdSpec(_check_threshold(threshold), 'fixed')
    cfg = dict(threshold)
    scope = cfg.pop('scope', 'file' if 'file' in cfg else None)
    if scope == 'clip':
        if 'file' in cfg:
            raise ValueError("threshold: give either 'file' or scope='clip', not both")
        method = cfg.pop('method', 'otsu')
        clip = dict(method=method, default=cfg.pop('default', None),
                    require_bimodal=cfg.pop('require_bimodal', True), **cfg)
        if clip['default'] is not None:
            clip['default'] = _check_threshold(clip['default'])
        return ThresholdSpec(None, 'clip', clip)
    if scope == 'file':
        unknown = set(cfg) - {'file', 'method'}
        if unknown or 'file' not in cfg:
            raise ValueError("threshold dict from a file takes keys 'file' and "
                             f"'method', got {sorted(threshold)}")
        path = osp.expanduser(cfg['file'])
        return ThresholdSpec(load_threshold(path, cfg.get('method', 'otsu')), 'file')
    raise ValueError(f"threshold dict needs 'file' or scope='clip', got {threshold!r}")

