"""The toy action videos: dark capture statistics, ground truth, boxes, files."""
import json
import pickle

import cv2
import numpy as np
import pytest

from lowlight_mm.datasets.toy_actions import ACTIONS
from lowlight_mm.datasets.toy_video_sets import make_set
from lowlight_mm.datasets.toy_videos import (LUMA, bayer_channels, capture_dark,
                                             detections_from_clip, luminance, render_clip,
                                             sensor_moments, sensor_raw)


def test_sensor_raw_matches_shot_plus_read_noise_closed_form():
    # A flat patch of radiance x: electrons ~ Poisson(x N) + N(0, r^2), then
    # steps of e_per_dn. Mean and variance against the closed form
    # (Poisson variance = mean; independent variances add; rounding 1/12).
    params = dict(photons=400.0, read_noise=4.0, bits=12, exposure=0.5)
    x = 0.3
    rng = np.random.default_rng(0)
    dn = sensor_raw(np.full(400_000, x, np.float32), rng, **params).astype(np.float64)
    lam = x * params['photons']
    e_per_dn = params['photons'] / params['exposure'] / (2**12 - 1)
    mean_dn, var_dn, e = sensor_moments(x, **params)
    assert e == pytest.approx(e_per_dn)
    assert mean_dn == pytest.approx(lam / e_per_dn)
    assert var_dn == pytest.approx((lam + 16.0) / e_per_dn**2 + 1 / 12)
    se_mean = np.sqrt(var_dn / dn.size)
    assert abs(dn.mean() - mean_dn) < 5 * se_mean
    # variance of a sample variance ~ 2 var^2 / n for near-normal data
    assert abs(dn.var() - var_dn) < 5 * var_dn * np.sqrt(2 / dn.size)


def test_sensor_raw_is_poisson_not_gaussian_at_few_photons():
    # At 2 expected electrons and no read noise the counts are Poisson(2):
    # P(0) = e^-2, which a Gaussian of the same moments would not give.
    rng = np.random.default_rng(1)
    dn = sensor_raw(np.full(200_000, 0.5, np.float32), rng, photons=4.0, read_noise=0.0,
                    bits=8, exposure=4.0 / 255.0)  # one ADC step per electron
    assert (dn == 0).mean() == pytest.approx(np.exp(-2.0), abs=0.005)
    assert (dn == 3).mean() == pytest.approx(np.exp(-2.0) * 8 / 6, abs=0.005)


def test_sensor_raw_quantises_to_bits_and_clips():
    rng = np.random.default_rng(2)
    dn = sensor_raw(np.linspace(0, 1, 10_000, dtype=np.float32), rng, photons=50.0,
                    read_noise=2.0, bits=6, exposure=1.0)
    assert dn.min() >= 0 and dn.max() <= 63
    assert dn.max() == 63  # white at full exposure saturates


def test_bayer_mosaic_demosaics_a_flat_colour():
    frames = np.zeros((1, 8, 10, 3), np.uint8)
    frames[:] = (200, 100, 50)
    chan = bayer_channels(8, 10)
    assert chan[0, 0] == 0 and chan[0, 1] == 1 and chan[1, 0] == 1 and chan[1, 1] == 2
    # Noise-free capture: huge photon count, no read noise, 12 bits.
    out = capture_dark(frames, np.random.default_rng(0),
                       dict(photons=1e7, read_noise=0.0, bits=12, exposure=1.0, motion_blur=1))
    expect = 255 * (np.array([200, 100, 50]) / 255.0) ** 2.2
    np.testing.assert_allclose(out[0, 3, 3], expect, atol=1.5)


@pytest.mark.parametrize('index', [0, 1, 2, 3, 4, 5])
def test_dark_clips_are_at_most_15_percent_luminance(index):
    clip = render_clip(0, index, index % 5, num_frames=6, dark=True)
    lum = luminance(clip.frames)
    assert lum <= 0.15
    assert lum > 0.005  # not black: there is a scene to see
    lit = render_clip(0, index, index % 5, num_frames=6, dark=False)
    assert luminance(lit.frames) > 2 * lum


def test_luminance_is_rec601_of_bgr():
    f = np.zeros((1, 2, 2, 3), np.uint8)
    f[..., 2] = 255  # pure red in BGR
    assert luminance(f) == pytest.approx(0.299, abs=1e-6)
    assert LUMA.sum() == pytest.approx(1.0)


def test_clip_ground_truth_is_consistent():
    clip = render_clip(0, 7, 2, num_frames=10, dark=False, two_people_prob=1.0)
    P, T = clip.keypoints.shape[:2]
    assert P == 2 and T == 10 and clip.label == 2 and 'pickup' in clip.name
    assert clip.visible.shape == (P, T, 17) and clip.boxes.shape == (P, T, 4)
    h, w = clip.frames.shape[1:3]
    assert (h, w) == (240, 320)
    for p in range(P):
        for t in range(T):
            v, kp, (x, y, bw, bh) = clip.visible[p, t], clip.keypoints[p, t], clip.boxes[p, t]
            assert np.all(kp[v == 0] == 0)
            inside = kp[v > 0]
            assert np.all((inside[:, 0] >= 0) & (inside[:, 0] < w))
            assert np.all((inside[:, 1] >= 0) & (inside[:, 1] < h))
            if bw > 0:  # every labelled keypoint lies in its box
                assert np.all(inside[:, 0] >= x - 1e-3) and np.all(inside[:, 0] <= x + bw + 1e-3)
                assert np.all(inside[:, 1] >= y - 1e-3) and np.all(inside[:, 1] <= y + bh + 1e-3)
    # the actor (person 0) moves: the pickup crouch lowers the hips mid-clip
    hips = clip.keypoints[0, :, 11, 1]
    assert hips.max() - hips.min() > 5


def test_same_seed_same_clip_and_dark_shares_the_geometry():
    a = render_clip(3, 11, 4, num_frames=5, dark=True)
    b = render_clip(3, 11, 4, num_frames=5, dark=True)
    np.testing.assert_array_equal(a.frames, b.frames)
    lit = render_clip(3, 11, 4, num_frames=5, dark=False)
    np.testing.assert_array_equal(a.keypoints, lit.keypoints)
    np.testing.assert_array_equal(a.boxes, lit.boxes)
    assert a.sensor is not None and lit.sensor is None


def test_simulated_detections_jitter_and_miss_at_the_given_rates():
    clip = render_clip(0, 5, 0, num_frames=40, dark=False, two_people_prob=0.0)
    have = (clip.boxes[..., 2] > 0).sum()
    dets = detections_from_clip(clip, np.random.default_rng(0), box_jitter=0.0, miss_rate=0.0)
    assert len(dets) == have
    for d in dets:  # no jitter: the ground-truth box itself
        np.testing.assert_allclose(d['bbox'], clip.boxes[0, d['frame']], atol=0.01)
    dets = detections_from_clip(clip, np.random.default_rng(0), box_jitter=0.05, miss_rate=0.5)
    assert 0.25 * have < len(dets) < 0.75 * have


def test_make_set_writes_videos_boxes_labels_and_resumes(tmp_path):
    out = make_set(str(tmp_path), 'dark_val', 5, seed=0, first_index=200, dark=True,
                   num_frames=4)
    root = tmp_path / 'dark_val'
    labels = json.loads((root / 'labels.json').read_text())
    assert sorted(labels.values()) == [0, 1, 2, 3, 4] and set(labels) == set(out['videos'])
    boxes = json.loads((root / 'boxes.json').read_text())
    assert 'not a detector' in boxes['info']['boxes']
    img = {i['id']: (i['video'], i['frame']) for i in boxes['images']}
    assert len(img) == len(set(img.values()))  # one image record per (video, frame)
    assert all(a['image_id'] in img and len(a['bbox']) == 4 for a in boxes['annotations'])
    gt = pickle.loads((root / 'gt.pkl').read_bytes())
    for vid, label in labels.items():
        cap = cv2.VideoCapture(str(root / 'videos' / f'{vid}.avi'))
        n = 0
        while cap.read()[0]:
            n += 1
        assert n == 4
        assert gt[vid]['label'] == label and ACTIONS[label].replace(' ', '_') in vid
        assert gt[vid]['luminance'] <= 0.15
    mtime = (root / 'videos' / f'{vid}.avi').stat().st_mtime_ns
    again = make_set(str(tmp_path), 'dark_val', 5, seed=0, first_index=200, dark=True,
                     num_frames=4)
    assert (root / 'videos' / f'{vid}.avi').stat().st_mtime_ns == mtime  # kept
    assert again['mean_luminance'] == pytest.approx(out['mean_luminance'])


def test_dark_capture_is_not_the_isp_twin():
    # The dark set must come from another process than the training twin.
    import lowlight_mm.datasets.toy_videos as tv
    src = open(tv.__file__).read()
    assert 'lowlight.isp' not in src and 'from ..lowlight' not in src
