"""Image statistics of a night (or day) footage: what calibration matches.

Three statistics of a set of RGB frames, pooled over every pixel of every
frame (as dataset normalisation constants are):

* the per-channel mean and std, over full scale ([0, 1]);
* the luminance histogram (Rec. 601 luma of the 8-bit values, 256 bins);
* the noise-level curve, noise std against intensity.

The noise-level curve uses the single-image estimator of

* J. Immerkaer, "Fast Noise Variance Estimation", Computer Vision and Image
  Understanding 64(2):300-302, 1996:
  ``sigma = sqrt(pi / 2) / 6 * mean(|I * N|)`` with the Laplacian difference
  ``N = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]]``, which cancels locally
  linear signal and leaves ``6 sigma``-std noise,

restricted to flat pixels, as in

* S.-C. Tai and S.-M. Yang, "A fast method for image noise estimation using
  Laplacian operator and adaptive edge detection", ISCCSP 2008: pixels whose
  Sobel gradient magnitude is in the top ``edge_fraction`` (10 %) of the
  image are left out,

and applied per intensity bin, the bins set by a pixel's 5x5 local mean (the
binning of Foi et al., "Practical Poissonian-Gaussian noise modeling and
fitting for single-image raw-data", IEEE TIP 17(10), 2008). Each colour
channel is estimated on its own and the channels are pooled.

Everything here is numpy/cv2 on arrays; :func:`load_frames` reads a folder
of images, a video or a list of videos.
"""
import glob
import math
import os.path as osp

import cv2
import numpy as np

from ..utils.cli import InputError
from ..utils.json_files import read_json

__all__ = ['IMAGE_EXTS', 'VIDEO_EXTS', 'LUMA601', 'IMMERKAER_KERNEL',
           'load_frames', 'channel_stats', 'luminance_histogram',
           'immerkaer_sigma', 'noise_level_curve', 'image_stats',
           'load_stats', 'StatsError', 'MIN_SIDE', 'MIN_COUNT', 'check_footage']

IMAGE_EXTS = ('.jpg', '.jpeg', '.png', '.bmp', '.tif', '.tiff', '.webp')
VIDEO_EXTS = ('.mp4', '.avi', '.mov', '.mkv', '.webm', '.m4v', '.mpg', '.mpeg')
LUMA601 = np.array([0.299, 0.587, 0.114])
IMMERKAER_KERNEL = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
# E|X| of X ~ N(0, (6 sigma)^2) is 6 sigma sqrt(2 / pi).
_IMMERKAER_SCALE = math.sqrt(math.pi / 2) / 6.0

# The minimum of footage, from what the estimators need:
#: a frame's smallest side: the 3x3 Laplacian and Sobel kernels leave a
#: one-pixel border out, so a side of 3 leaves one pixel to estimate from
#: (a 2x2 frame leaves none, and the edge quantile had nothing to rank).
MIN_SIDE = 3
#: flat pixel samples (pixels x channels) an intensity bin of the noise
#: curve needs for an estimate; :func:`image_stats` refuses footage where no
#: bin reaches it (its mean and std then come from too few pixels too).
MIN_COUNT = 2000


class StatsError(InputError):
    """Unreadable footage or a malformed stats file; names the file."""


# ---------------------------------------------------------------------------
# Reading.
# ---------------------------------------------------------------------------
def _video_frames(path, max_frames):
    cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        raise StatsError(f'{path}: cannot open the video')
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    # Evenly spread frames when the count is known, else the first ones.
    step = max(1, n // max_frames) if n > 0 else 1
    frames, i = [], 0
    while len(frames) < max_frames:
        ok, f = cap.read()
        if not ok:
            break
        if i % step == 0:
            _check_side(f, path)
            frames.append(np.ascontiguousarray(f[..., ::-1]))
        i += 1
    cap.release()
    if not frames:
        raise StatsError(f'{path}: no decodable frame in the video')
    return frames


def _video_list(path):
    base = osp.dirname(path)
    with open(path) as f:
        names = [ln.strip() for ln in f if ln.strip() and not ln.startswith('#')]
    if not names:
        raise StatsError(f'{path}: the video list is empty')
    return [n if osp.isabs(n) else osp.join(base, n) for n in names]


def load_frames(sources, max_frames=200):
    """RGB frames of a folder of images, videos, or a text list of videos.

    Args:
        sources (str | list[str]): folders (their images, sorted, and their
            videos), image files, video files or ``.txt`` lists of video
            paths (one a line, relative to the list).
        max_frames (int): at most this many frames in all, spread evenly over
            the sources (and over each video's frames).

    Returns:
        list[np.ndarray]: (H, W, 3) uint8 RGB frames.

    Raises:
        StatsError: a missing or unreadable source, or no frame at all.
    """
    if isinstance(sources, str):
        sources = [sources]
    items = []  # ('image' | 'video', path)
    for src in sources:
        if osp.isdir(src):
            for p in sorted(glob.glob(osp.join(glob.escape(src), '*'))):
                ext = osp.splitext(p)[1].lower()
                if ext in IMAGE_EXTS:
                    items.append(('image', p))
                elif ext in VIDEO_EXTS:
                    items.append(('video', p))
        elif not osp.isfile(src):
            raise StatsError(f'{src}: no such file or folder')
        elif src.lower().endswith('.txt'):
            items += [('video', p) for p in _video_list(src)]
        elif osp.splitext(src)[1].lower() in VIDEO_EXTS:
            items.append(('video', src))
        elif osp.splitext(src)[1].lower() in IMAGE_EXTS:
            items.append(('image', src))
        else:
            raise StatsError(f'{src}: expected a folder, an image, a video '
                             f'({", ".join(VIDEO_EXTS)}) or a .txt list of videos')
    if not items:
        raise StatsError(f'{", ".join(sources)}: no image or video found')
    images = [p for kind, p in items if kind == 'image']
    videos = [p for kind, p in items if kind == 'video']
    frames = []
    if images:
        step = max(1, math.ceil(len(images) / max_frames))
        for p in images[::step][:max_frames]:
            img = cv2.imread(p, cv2.IMREAD_COLOR)
            if img is None:
                raise StatsError(f'{p}: cannot decode the image')
            _check_side(img, p)
            frames.append(np.ascontiguousarray(img[..., ::-1]))
    left = max_frames - len(frames)
    for j, v in enumerate(videos):
        share = left // (len(videos) - j) if left > 0 else 0
        if share < 1:
            break
        got = _video_frames(v, share)
        frames += got
        left -= len(got)
    if not frames:
        raise StatsError(f'{", ".join(sources)}: no frame read')
    return frames


# ---------------------------------------------------------------------------
# The minimum.
# ---------------------------------------------------------------------------
def _check_side(frame, where):
    h, w = frame.shape[:2]
    if min(h, w) < MIN_SIDE:
        raise StatsError(
            f'{where}: the frame is {w}x{h} pixels; the noise estimator needs at '
            f'least {MIN_SIDE}x{MIN_SIDE} (its 3x3 kernels leave out a one-pixel border)')


def _min_frame_side(min_count, edge_fraction=0.1):
    """The side of the smallest square frame, of one tone, whose flat
    samples fill one bin: ``3 (side - 2)**2 (1 - edge_fraction) >= min_count``."""
    return MIN_SIDE - 1 + math.ceil(math.sqrt(min_count / (3 * (1 - edge_fraction))))


def check_footage(frames, texture=False, count=None, source=None, min_count=MIN_COUNT):
    """Refuse footage below the minimum, naming it and the cause.

    The minimum: every frame at least :data:`MIN_SIDE` a side; some texture
    (no channel with one value in every pixel: its std is 0, calibration
    fits the std/mean ratio and :func:`load_stats` refuses a zero std); and
    at least ``min_count`` flat samples in one intensity bin of the noise
    curve (one 30x30 frame of one tone at the defaults; any number of frames
    from 1 up, pooled).

    Args:
        frames (list[np.ndarray]): (H, W, 3) frames.
        texture (bool): check that no channel is flat.
        count (array-like, optional): the noise curve's per-bin counts.
        source (str, optional): what the frames are, for the message.

    Raises:
        StatsError: the first rule broken.
    """
    name = f'{source or "the footage"} ({len(frames)} frame(s))'
    if not frames:
        raise StatsError(f'{source or "the footage"}: no frame')
    for i, f in enumerate(frames):
        _check_side(f, f'{name}, frame {i}')
    if texture:
        # min == max, not std == 0: the pooled std of a flat channel comes
        # out as float rounding (1e-9), which the fit then chases.
        lo = np.min([f.reshape(-1, 3).min(0) for f in frames], axis=0)
        hi = np.max([f.reshape(-1, 3).max(0) for f in frames], axis=0)
        flat = [c for c, a, b in zip('RGB', lo, hi) if not a < b]
        if flat:
            raise StatsError(
                f'{name}: no texture: the std of channel(s) {", ".join(flat)} is 0 '
                '(every pixel has the same value); calibration fits the std/mean '
                'ratio, which needs a std above 0 in every channel')
    if count is not None and not np.max(count) >= min_count:
        raise StatsError(
            f'{name}: too few pixels: the fullest intensity bin of the noise curve '
            f'holds {int(np.max(count))} flat samples (pixels x channels), under the '
            f'{min_count} an estimate needs; give more or larger frames (at least '
            f'{_min_frame_side(min_count)}x{_min_frame_side(min_count)} pixels of one tone)')


# ---------------------------------------------------------------------------
# Statistics.
# ---------------------------------------------------------------------------
def _as_float(frame):
    if frame.dtype == np.uint8:
        return frame.astype(np.float32) * np.float32(1 / 255.0)
    return frame.astype(np.float32)


def channel_stats(frames):
    """Per-channel mean and std over every pixel of every frame.

    Args:
        frames (list[np.ndarray]): (H, W, 3) uint8 (or float in [0, 1]).

    Returns:
        tuple[np.ndarray, np.ndarray]: (3,) mean and (3,) std, full scale 1.
    """
    n, s, s2 = 0, np.zeros(3), np.zeros(3)
    for f in frames:
        x = _as_float(f).reshape(-1, 3).astype(np.float64)
        n += len(x)
        s += x.sum(0)
        s2 += np.square(x).sum(0)
    mean = s / n
    return mean, np.sqrt(np.maximum(s2 / n - mean ** 2, 0.0))


def luminance_histogram(frames, bins=256):
    """Normalised histogram of the Rec. 601 luma over [0, 1].

    Returns:
        np.ndarray: (bins,) fractions summing to 1.
    """
    h = np.zeros(bins)
    for f in frames:
        y = _as_float(f) @ LUMA601.astype(np.float32)
        h += np.histogram(y, bins=bins, range=(0.0, 1.0))[0]
    return h / h.sum()


def immerkaer_sigma(img):
    """Immerkaer's noise std of a single-channel image (whole image, no mask).

    Args:
        img (np.ndarray): (H, W) float, H and W >= 3.

    Returns:
        float: ``sqrt(pi / 2) / (6 (W - 2) (H - 2)) * sum |I * N|``.
    """
    r = cv2.filter2D(np.asarray(img, np.float32), -1, IMMERKAER_KERNEL)
    return float(_IMMERKAER_SCALE * np.abs(r[1:-1, 1:-1]).mean())


def _flat_responses(ch, edge_fraction):
    """|Immerkaer response| and 5x5 local mean of one channel's flat pixels.

    Args:
        ch (np.ndarray): (H, W) float32.
        edge_fraction (float): share of pixels, by Sobel magnitude, left out.

    Returns:
        tuple[np.ndarray, np.ndarray]: (n,) |response|, (n,) local mean.
    """
    r = np.abs(cv2.filter2D(ch, -1, IMMERKAER_KERNEL))[1:-1, 1:-1]
    mu = cv2.blur(ch, (5, 5))[1:-1, 1:-1]
    gx = cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3)[1:-1, 1:-1]
    gy = cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3)[1:-1, 1:-1]
    g = np.abs(gx) + np.abs(gy)
    keep = g <= np.quantile(g, 1.0 - edge_fraction) if edge_fraction > 0 else \
        np.ones(g.shape, bool)
    return r[keep], mu[keep]


def noise_level_curve(frames, bins=32, edge_fraction=0.1, min_count=MIN_COUNT):
    """Noise std against intensity (see the module doc for the estimator).

    Args:
        frames (list[np.ndarray]): (H, W, 3) uint8 or float in [0, 1].
        bins (int): equal intensity bins over [0, 1].
        edge_fraction (float): Tai and Yang's share of edge pixels left out
            of each frame and channel.
        min_count (int): bins with fewer flat pixels get no estimate.

    Returns:
        dict: ``bin_edges`` (bins + 1,), ``intensity`` (bins,) mean local
        intensity, ``sigma`` (bins,) noise std over full scale, ``count``
        (bins,) pixels; bins under ``min_count`` have NaN intensity and
        sigma.

    Raises:
        StatsError: a frame under :data:`MIN_SIDE` a side.
    """
    for i, f in enumerate(frames):
        _check_side(f, f'frame {i}')
    edges = np.linspace(0.0, 1.0, bins + 1)
    s_abs, s_mu, cnt = np.zeros(bins), np.zeros(bins), np.zeros(bins)
    for f in frames:
        x = _as_float(f)
        for c in range(x.shape[2]):
            r, mu = _flat_responses(np.ascontiguousarray(x[..., c]), edge_fraction)
            b = np.clip((mu * bins).astype(np.int64), 0, bins - 1)
            s_abs += np.bincount(b, r, bins)
            s_mu += np.bincount(b, mu, bins)
            cnt += np.bincount(b, minlength=bins)
    ok = cnt >= min_count
    with np.errstate(invalid='ignore', divide='ignore'):
        sigma = np.where(ok, _IMMERKAER_SCALE * s_abs / cnt, np.nan)
        inten = np.where(ok, s_mu / cnt, np.nan)
    return dict(bin_edges=edges, intensity=inten, sigma=sigma, count=cnt)


def image_stats(frames, noise_bins=32, source=None):
    """All statistics of ``frames`` as a JSON-ready dict.

    Args:
        frames (list[np.ndarray]): (H, W, 3) uint8 RGB (or float in [0, 1]).
        noise_bins (int): bins of the noise-level curve.
        source (str, optional): what the frames are, named in the errors.

    Returns:
        dict: ``frames``, ``mean`` and ``std`` (3 lists, RGB, full scale 1),
        ``histogram`` (256 fractions of the luma), ``noise_curve``
        (``estimator``, ``bin_edges``, ``intensity``, ``sigma``, ``count``;
        None where a bin has too few flat pixels).

    Raises:
        StatsError: footage below the minimum (see :func:`check_footage`).
    """
    check_footage(frames, texture=True, source=source)
    mean, std = channel_stats(frames)
    nc = noise_level_curve(frames, bins=noise_bins)
    check_footage(frames, count=nc['count'], source=source)
    nan_none = (lambda a: [None if not np.isfinite(v) else float(v) for v in a])
    return dict(
        frames=len(frames), channel_order='rgb', mean=mean.tolist(),
        std=std.tolist(), histogram=luminance_histogram(frames).tolist(),
        noise_curve=dict(
            estimator='Immerkaer 1996 on Tai-Yang 2008 flat pixels, per 5x5 '
                      'local-mean bin (Foi et al. 2008), channels pooled',
            bin_edges=nc['bin_edges'].tolist(), intensity=nan_none(nc['intensity']),
            sigma=nan_none(nc['sigma']), count=nc['count'].astype(int).tolist()))


def load_stats(path):
    """Read and check a stats JSON (from ``tools/analysis/image_stats.py``).

    Only ``mean`` and ``std`` are required; ``noise_curve`` is optional.

    Raises:
        StatsError: missing file, bad JSON, or malformed fields.
    """
    d = read_json(path, StatsError, missing='no such file or folder')
    for key in ('mean', 'std'):
        v = d.get(key) if isinstance(d, dict) else None
        if not (isinstance(v, list) and len(v) == 3
                and all(isinstance(t, (int, float)) and t > 0 for t in v)):
            raise StatsError(f'{path}: "{key}" must be 3 positive numbers '
                             f'(RGB, full scale 1); got {v!r:.80}')
    nc = d.get('noise_curve')
    if nc is not None and not (isinstance(nc, dict) and all(
            isinstance(nc.get(k), list) for k in ('bin_edges', 'sigma', 'intensity'))):
        raise StatsError(f'{path}: "noise_curve" must have bin_edges, '
                         'intensity and sigma lists')
    return d
