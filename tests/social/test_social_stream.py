"""CostmapWriter on synthetic ActionStream events: people walking under a known camera."""
import math
import os

import numpy as np
import pytest

from lowlight_mm.social.camera import GroundCamera
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap
from lowlight_mm.social.nav2 import cost_to_occupancy, load_map
from lowlight_mm.social.stream import CostmapWriter
from lowlight_mm.utils.cli import InputError

CAM = GroundCamera.from_intrinsics(600.0, 600.0, 320.0, 240.0, 2.0, math.radians(25))
GRID = GridSpec(0.05, 1.0, -5.0, 200, 200)
FPS = 10.0
# id: (start xy m, velocity m/s, action, prob, confident ankles)
PEOPLE = {
    1: ((4.0, -3.0), (0.0, 1.2), 'pickup', 0.9, False),
    2: ((8.0, 2.0), (-0.8, -0.3), None, None, True),
    3: ((6.0, 0.0), (0.0, 0.0), 'drink', 0.8, False),
}


def _events(n_frames):
    for f in range(n_frames):
        t = f / FPS
        tracks = []
        for tid, (p0, v, action, prob, ankles) in PEOPLE.items():
            xy = np.add(p0, np.multiply(v, t))
            u, vv = CAM.ground_to_image(xy)
            kp = np.zeros((17, 2))
            sc = np.full(17, 0.9)
            if ankles:   # ankles either side of the foot point, bbox bottom lower (slack)
                kp[15], kp[16] = (u - 7, vv), (u + 7, vv)
                bottom = vv + 12
            else:
                sc[15:] = 0.05
                bottom = vv
            tracks.append({'id': tid, 'bbox': [u - 20, bottom - 150, u + 20, bottom],
                           'keypoints': kp.tolist(), 'scores': sc.tolist(), 'action': action,
                           'action_prob': prob, 'velocity': [0.0, 0.0], 'action_age': f})
        # a detection above the horizon: no floor point
        tracks.append({'id': 9, 'bbox': [300, -400, 340, -300], 'keypoints': None,
                       'scores': None, 'action': None, 'action_prob': None,
                       'velocity': [0, 0], 'action_age': 0})
        yield {'frame': f, 'time': t, 'tracks': tracks}


def _truth(t):
    return [Person(*np.add(p0, np.multiply(v, t)), velocity=v, action=a, prob=p)
            for p0, v, a, p, _ in PEOPLE.values()]


def test_writer_maps_video_and_velocity(tmp_path):
    out = tmp_path / 'maps'
    video = tmp_path / 'side.mp4'
    frame = np.full((480, 640, 3), 60, np.uint8)
    with CostmapWriter(str(out), CAM, GRID, every=5, video=str(video), fps=FPS) as w:
        for ev in _events(21):
            w.update(ev, frame)
        assert not video.exists()                       # renamed into place on close only
        speeds = {p.action: math.hypot(*p.velocity) for p in w.people}
    assert video.exists()
    names = sorted(os.listdir(out))
    assert not [n for n in names if n.startswith('.tmp-')]
    assert names == sorted(f'costmap_{f:06d}.{e}' for f in (0, 5, 10, 15, 20)
                           for e in ('yaml', 'pgm', 'png'))
    assert w.dropped == 21
    assert speeds['pickup'] == pytest.approx(1.2, rel=1e-6)
    assert speeds['drink'] == pytest.approx(0.0, abs=1e-6)

    # frame 20: a full second of history, so the slope is the true velocity
    m = load_map(str(out / 'costmap_000020.yaml'))
    assert m.grid == GRID and m.mode == 'raw'
    expect = cost_to_occupancy(SocialCostmap(speed_threshold=0.1)(_truth(2.0), GRID))
    diff = np.abs(m.occupancy.astype(int) - expect.astype(int))
    assert (expect > 0).sum() > 2000
    assert diff.max() <= 1 and (diff > 0).mean() < 1e-3   # float noise of the camera round trip

    import cv2
    cap = cv2.VideoCapture(str(video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 21
    assert int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == 480
    assert int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 640 + 480   # square map beside it
    cap.release()


def test_writer_discards_the_video_when_the_stream_fails(tmp_path):
    # An exception inside the block: no half-written video is renamed into place,
    # the previous file at that path is left as it was, and no temporary remains.
    video = tmp_path / 'side.avi'
    video.write_bytes(b'the previous run')
    frame = np.full((48, 64, 3), 60, np.uint8)
    with pytest.raises(RuntimeError, match='camera lost'):
        with CostmapWriter(str(tmp_path / 'maps'), CAM, GRID, every=5, video=str(video),
                           fps=FPS, fourcc='MJPG', write_png=False) as w:
            for ev in _events(3):
                w.update(ev, frame)
            raise RuntimeError('camera lost')
    assert video.read_bytes() == b'the previous run'
    assert [n for n in os.listdir(tmp_path) if n.startswith('.tmp')] == []


def test_writer_bad_event(tmp_path):
    w = CostmapWriter(str(tmp_path), CAM, GRID, every=1, write_png=False)
    with pytest.raises(InputError, match='event needs frame'):
        w.update({'tracks': []})
    with pytest.raises(InputError, match='frame 3: track needs id and bbox'):
        w.update({'frame': 3, 'time': 0.3, 'tracks': [{'id': 1}]})
    w.close()
    w.close()


def test_writer_every_n_frames_with_a_strided_stream(tmp_path):
    w = CostmapWriter(str(tmp_path), CAM, GRID, every=5, write_png=False)
    for ev in _events(30):
        if ev['frame'] % 3 == 0:             # the stream only delivers every third frame
            w.update(ev)
    w.close()
    assert [int(p[-11:-5]) for p in w.written] == [0, 6, 12, 18, 24]


def _tmp_names(d):
    return [n for n in os.listdir(d) if n.startswith('.tmp-')]


def test_writer_bad_fourcc_is_an_input_error_and_leaves_no_temporary(tmp_path):
    # A fourcc that is not 4 characters: a clear error naming it (not OpenCV's
    # TypeError), and no .tmp-*.mp4 beside the video path.
    frame = np.full((48, 64, 3), 60, np.uint8)
    with pytest.raises(InputError, match="'avc'"):
        with CostmapWriter(str(tmp_path / 'maps'), CAM, GRID, every=5,
                           video=str(tmp_path / 'side.mp4'), fps=FPS, fourcc='avc',
                           write_png=False) as w:
            for ev in _events(2):
                w.update(ev, frame)
    assert _tmp_names(tmp_path) == []
    assert not (tmp_path / 'side.mp4').exists()


def test_writer_removes_the_temporary_when_opencv_raises(tmp_path, monkeypatch):
    import cv2

    def broken(*args, **kwargs):
        raise RuntimeError('VideoWriter blew up')

    monkeypatch.setattr(cv2, 'VideoWriter', broken)
    frame = np.full((48, 64, 3), 60, np.uint8)
    w = CostmapWriter(str(tmp_path / 'maps'), CAM, GRID, every=5,
                      video=str(tmp_path / 'side.mp4'), fps=FPS, write_png=False)
    with pytest.raises(RuntimeError, match='VideoWriter blew up'):
        with w:
            for ev in _events(2):
                w.update(ev, frame)
    assert _tmp_names(tmp_path) == []
    assert w._vtmp is None
    assert not (tmp_path / 'side.mp4').exists()
