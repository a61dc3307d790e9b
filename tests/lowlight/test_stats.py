"""lowlight_mm.lowlight.stats: statistics of footage, against closed forms.

Every expected value comes from how the synthetic images were made: known
colours, known luma, and Gaussian noise of a known, signal-dependent std.
"""
import math
import os.path as osp

import cv2
import numpy as np
import pytest

from lowlight_mm.lowlight import stats as st


def _noisy_scene(rng, sigma_of, h=200, w=260):
    """A horizontal ramp (0.1-0.9) with flat squares (edges), plus Gaussian
    noise of std ``sigma_of(clean value)``, independent per channel."""
    base = np.tile(np.linspace(0.1, 0.9, w, dtype=np.float32), (h, 1))
    base = np.repeat(base[..., None], 3, axis=2)
    for _ in range(6):
        x0, y0 = rng.integers(0, w - 50), rng.integers(0, h - 50)
        base[y0:y0 + 50, x0:x0 + 50] = rng.uniform(0.1, 0.9)
    noise = rng.standard_normal(base.shape).astype(np.float32)
    return base + sigma_of(base) * noise


def test_channel_stats_of_known_colours():
    # Two frames: one (0.2, 0.4, 0.6) everywhere, one half (0, 0, 0) half
    # (1, 1, 1) by rows: pooled mean and std per channel follow by hand.
    a = np.empty((10, 8, 3), np.float32)
    a[:] = (0.2, 0.4, 0.6)
    b = np.zeros((10, 8, 3), np.float32)
    b[5:] = 1.0
    mean, std = st.channel_stats([a, b])
    exp_mean = (np.array([0.2, 0.4, 0.6]) + 0.5) / 2
    # E[x^2] = (v^2 + 0.5) / 2
    exp_std = np.sqrt((np.array([0.04, 0.16, 0.36]) + 0.5) / 2 - exp_mean ** 2)
    np.testing.assert_allclose(mean, exp_mean, rtol=1e-6)
    np.testing.assert_allclose(std, exp_std, rtol=1e-5)
    # uint8 frames are read over full scale 255.
    m8, s8 = st.channel_stats([np.full((4, 4, 3), 51, np.uint8)])
    np.testing.assert_allclose(m8, 0.2, rtol=1e-6)
    np.testing.assert_allclose(s8, 0.0, atol=1e-6)


def test_luminance_histogram_puts_known_luma_in_its_bin():
    # Pure red 255: luma 0.299 -> bin floor(0.299 * 256) = 76; gray 128 ->
    # 128/255 -> bin 128.
    red = np.zeros((4, 4, 3), np.uint8)
    red[..., 0] = 255
    gray = np.full((4, 12, 3), 128, np.uint8)
    h = st.luminance_histogram([red, gray])
    assert h.shape == (256, ) and h.sum() == pytest.approx(1.0)
    assert h[76] == pytest.approx(16 / 64)
    assert h[128] == pytest.approx(48 / 64)


def test_immerkaer_is_exact_on_noise_over_a_plane():
    """The Laplacian difference cancels a linear ramp exactly; the estimate
    of N(0, 0.03^2) noise is within 3 % (200x200 pixels: its sampling error
    is about 0.4 %)."""
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:200, 0:200].astype(np.float32)
    plane = 0.2 + 0.002 * xx + 0.001 * yy
    noisy = plane + 0.03 * rng.standard_normal(plane.shape).astype(np.float32)
    assert st.immerkaer_sigma(noisy) == pytest.approx(0.03, rel=0.03)
    assert st.immerkaer_sigma(plane) == pytest.approx(0.0, abs=1e-6)


def test_noise_level_curve_recovers_signal_dependent_noise():
    """Noise std sqrt(a x + b) (Poisson-Gaussian, Foi et al.'s model) with
    a = 4e-3, b = 1e-4, over a ramp with edges: each bin's estimate is within
    5 % of sqrt(a I + b) at the bin's mean intensity I."""
    a, b = 4e-3, 1e-4
    rng = np.random.default_rng(1)
    frames = [_noisy_scene(rng, lambda x: np.sqrt(a * x + b)) for _ in range(6)]
    nc = st.noise_level_curve(frames, bins=16, min_count=5000)
    ok = np.isfinite(nc['sigma'])
    assert ok.sum() >= 10  # the ramp covers most bins
    expected = np.sqrt(a * nc['intensity'][ok] + b)
    np.testing.assert_allclose(nc['sigma'][ok], expected, rtol=0.05)
    # ... and it is a curve: the brightest bin is noisier than the darkest.
    assert nc['sigma'][ok][-1] > 1.5 * nc['sigma'][ok][0]


def test_edge_mask_leaves_out_the_sharpest_tenth():
    """Tai and Yang's mask drops the 10 % of pixels with the largest Sobel
    magnitude, and those are the squares' borders: with the mask the
    estimate of std 0.01 on the edged scene stays within 5 %."""
    rng = np.random.default_rng(2)
    frames = [_noisy_scene(rng, lambda x: 0.01 + 0 * x) for _ in range(4)]
    masked = st.noise_level_curve(frames, bins=8)
    raw = st.noise_level_curve(frames, bins=8, edge_fraction=0.0)
    assert masked['count'].sum() == pytest.approx(0.9 * raw['count'].sum(), rel=0.01)
    ok = np.isfinite(masked['sigma'])
    np.testing.assert_allclose(masked['sigma'][ok], 0.01, rtol=0.05)


def test_image_stats_is_json_ready():
    rng = np.random.default_rng(3)
    f = np.clip(_noisy_scene(rng, lambda x: 0.02 + 0 * x) * 255, 0, 255).astype(np.uint8)
    d = st.image_stats([f, f])
    assert d['frames'] == 2 and len(d['mean']) == 3 and len(d['histogram']) == 256
    nc = d['noise_curve']
    assert len(nc['bin_edges']) == len(nc['sigma']) + 1
    assert any(v is None for v in nc['sigma'])  # empty bins are None, not NaN
    import json
    json.dumps(d, allow_nan=False)


def test_the_stats_figure_is_a_two_panel_png():
    from lowlight_mm.lowlight.stats_figure import stats_figure_png
    rng = np.random.default_rng(3)
    f = np.clip(_noisy_scene(rng, lambda x: 0.02 + 0 * x) * 255, 0, 255).astype(np.uint8)
    png = stats_figure_png(st.image_stats([f]), 'scene')
    assert png[:8] == b'\x89PNG\r\n\x1a\n'
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[:2] == (round(3.8 * 110), 10 * 110)  # figsize x dpi
    # the histogram's bars are dark gray (0.35), the noise curve red (C3)
    # (text is anti-aliased, so a few gray pixels stand in either half)
    half = img.shape[1] // 2
    gray = np.all(np.abs(img.astype(int) - round(0.35 * 255)) <= 2, -1)
    assert gray[:, :half].sum() > 50 * max(gray[:, half:].sum(), 1)
    red = (img[..., 2] > 180) & (img[..., 1] < 80) & (img[..., 0] < 80)
    assert red[:, half:].sum() > 50 and red[:, :half].sum() == 0


def test_load_frames_reads_folders_videos_and_lists(tmp_path):
    d = tmp_path / 'imgs'
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f'{i}.png'), np.full((8, 10, 3), (10 * i, 0, 255), np.uint8))
    frames = st.load_frames(str(d))
    assert len(frames) == 3 and frames[0].shape == (8, 10, 3)
    assert tuple(frames[0][0, 0]) == (255, 0, 0)  # BGR file -> RGB frame
    video = str(tmp_path / 'clip.avi')
    w = cv2.VideoWriter(video, cv2.VideoWriter_fourcc(*'MJPG'), 10, (32, 24))
    for i in range(12):
        w.write(np.full((24, 32, 3), 20 * i, np.uint8))
    w.release()
    assert len(st.load_frames(video, max_frames=4)) == 4
    lst = tmp_path / 'videos.txt'
    lst.write_text('clip.avi\nclip.avi\n')
    assert len(st.load_frames(str(lst), max_frames=6)) == 6
    assert len(st.load_frames([str(d), video], max_frames=100)) == 3 + 12


@pytest.mark.parametrize('bad, why', [('missing_dir', 'no such file or folder'),
                                      ('notes.md', 'expected a folder'),
                                      ('broken.jpg', 'cannot decode')])
def test_load_frames_names_the_bad_input(tmp_path, bad, why):
    (tmp_path / 'notes.md').write_text('x')
    (tmp_path / 'broken.jpg').write_bytes(b'not a jpeg')
    path = osp.join(str(tmp_path), bad)
    with pytest.raises(st.StatsError, match=why) as e:
        st.load_frames(path)
    assert path in str(e.value)


def test_load_stats_checks_fields(tmp_path):
    p = tmp_path / 's.json'
    p.write_text('{"mean": [0.1, 0.1], "std": [0.1, 0.1, 0.1]}')
    with pytest.raises(st.StatsError, match='"mean" must be 3 positive'):
        st.load_stats(str(p))
    p.write_text('{"mean": [0.1, 0.1, 0.1], "std": [0.1, 0.1, 0.1]}')
    assert st.load_stats(str(p))['mean'] == [0.1] * 3
    assert math.isfinite(st.load_stats(str(p))['std'][0])


@pytest.mark.parametrize('content, why', [(None, 'no such file or folder'),
                                          ('{"mean": ', 'not valid JSON'),
                                          ('', 'not valid JSON')])
def test_load_stats_names_an_unreadable_file(tmp_path, content, why):
    p = tmp_path / 's.json'
    if content is not None:
        p.write_text(content)
    with pytest.raises(st.StatsError, match=why) as e:
        st.load_stats(str(p))
    assert str(e.value).startswith(f'{p}: {why}')
