"""Image -> floor: homographies, the intrinsics + height + pitch camera, foot points, velocity."""
import math

import numpy as np
import pytest

from lowlight_mm.social.camera import (GroundCamera, foot_point, foot_points,
                                       heading_from_velocity, homography_from_intrinsics,
                                       track_velocity)
from lowlight_mm.utils.cli import InputError

FX, FY, CX, CY, H, PITCH = 500.0, 480.0, 320.0, 240.0, 1.5, math.radians(30)


def _ray_plane(u, v, fx, fy, cx, cy, height, pitch):
    """Independent: back-project the pixel to a ray, rotate it, intersect with Z = 0."""
    ray_cam = np.array([(u - cx) / fx, (v - cy) / fy, 1.0])       # OpenCV: x right, y down
    # camera -> ground: first axes to a level camera looking along +X (x_c -> -Y,
    # y_c -> -Z, z_c -> +X), then pitch down about +Y by `pitch`.
    level = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)
    c, s = math.cos(pitch), math.sin(pitch)
    pitch_down = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])     # rotates +X toward -Z
    d = pitch_down @ level @ ray_cam
    if d[2] >= 0:
        return np.array([np.nan, np.nan])
    t = height / -d[2]
    return np.array([t * d[0], t * d[1]])


def test_intrinsics_camera_hand_worked_points():
    cam = GroundCamera.from_intrinsics(FX, FY, CX, CY, H, PITCH)
    # The principal ray meets the floor at h / tan(pitch) straight ahead.
    np.testing.assert_allclose(cam.image_to_ground([CX, CY]), [H / math.tan(PITCH), 0.0],
                               atol=1e-12)
    # Worked by hand: ground (3, 1): depth 3 cos30 + 1.5 sin30 = 2.59808 + 0.75 = 3.34808;
    # u = 320 - 500 * 1 / 3.34808 = 320 - 149.3395 = 170.6605;
    # v = 240 + 480 (1.5 cos30 - 3 sin30) / 3.34808 = 240 + 480 (-0.200962) / 3.34808
    #   = 240 - 28.8111 = 211.1889
    np.testing.assert_allclose(cam.ground_to_image([3.0, 1.0]), [170.6605, 211.1889],
                               atol=1e-3)
    # The horizon row is v = cy - fy tan(pitch): above it there is no floor.
    v_h = CY - FY * math.tan(PITCH)
    assert np.isnan(cam.image_to_ground([CX, v_h - 1.0])).all()
    assert np.isfinite(cam.image_to_ground([CX, v_h + 1.0])).all()


def test_intrinsics_camera_matches_ray_plane_intersection():
    cam = GroundCamera.from_intrinsics(FX, FY, CX, CY, H, PITCH)
    rng = np.random.default_rng(0)
    uv = np.stack([rng.uniform(0, 640, 200), rng.uniform(-120, 480, 200)], 1)
    ours = cam.image_to_ground(uv)
    ref = np.array([_ray_plane(u, v, FX, FY, CX, CY, H, PITCH) for u, v in uv])
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9)
    assert np.isnan(ref).any() and np.isfinite(ref).any()   # both sides of the horizon


def test_homography_round_trips():
    rng = np.random.default_rng(1)
    h = homography_from_intrinsics(FX, FY, CX, CY, H, PITCH)
    for cam in (GroundCamera(h), GroundCamera(-2.5 * h),          # arbitrary scale and sign
                GroundCamera(h @ np.array([[1, 0.1, 0.3], [-0.2, 1.1, 0.0], [0, 0, 1.0]]))):
        xy = np.stack([rng.uniform(1, 12, 100), rng.uniform(-5, 5, 100)], 1)
        np.testing.assert_allclose(cam.image_to_ground(cam.ground_to_image(xy)), xy,
                                   rtol=1e-10, atol=1e-10)
        uv = cam.ground_to_image(xy)
        np.testing.assert_allclose(cam.ground_to_image(cam.image_to_ground(uv)), uv,
                                   rtol=1e-10, atol=1e-8)
    assert cam.image_to_ground(np.zeros((3, 4, 2))).shape == (3, 4, 2)


def test_bad_camera_input():
    with pytest.raises(InputError, match='singular'):
        GroundCamera(np.zeros((3, 3)))
    with pytest.raises(InputError, match='3x3'):
        GroundCamera(np.eye(2))
    with pytest.raises(InputError, match='height'):
        homography_from_intrinsics(FX, FY, CX, CY, 0.0, PITCH)


def test_foot_point_ankles_or_box_bottom():
    bbox = [100, 50, 140, 250]
    kp = np.zeros((17, 2))
    kp[15], kp[16] = (110, 244), (130, 248)
    sc = np.full(17, 0.9)
    np.testing.assert_allclose(foot_point(bbox, kp, sc), [120, 246])
    sc[16] = 0.1                                             # one ankle unsure: the box
    np.testing.assert_allclose(foot_point(bbox, kp, sc, ankle_thr=0.3), [120, 250])
    np.testing.assert_allclose(foot_point(bbox), [120, 250])
    many = foot_points([bbox, bbox], np.stack([kp, kp]), np.stack([np.full(17, 0.9), sc]))
    np.testing.assert_allclose(many, [[120, 246], [120, 250]])


def test_track_velocity_is_least_squares_slope():
    rng = np.random.default_rng(2)
    t = np.arange(0, 3, 0.1)
    xy = np.stack([0.5 + 1.2 * t, -0.3 - 0.4 * t], 1) + rng.normal(0, 0.02, (len(t), 2))
    v = track_velocity(t, xy, window_s=1.0)
    sel = t >= t[-1] - 1.0
    ref = [np.polyfit(t[sel], xy[sel, k], 1)[0] for k in range(2)]
    np.testing.assert_allclose(v, ref, rtol=1e-9)
    np.testing.assert_allclose(track_velocity(t, xy, 10.0),
                               [np.polyfit(t, xy[:, k], 1)[0] for k in range(2)], rtol=1e-9)
    np.testing.assert_array_equal(track_velocity([1.0], [[0, 0]]), [0, 0])
    assert heading_from_velocity([0, 2]) == pytest.approx(math.pi / 2)
    assert heading_from_velocity([0.01, 0.0], default=1.0, min_speed=0.1) == 1.0
