"""tools/demo/video_actions.py: JSONL events, annotated video, costmaps, a clean Ctrl-C.

The pose and action models are the zoo's trained ones (checkpoints/: the toy FastPose M_b and
the toy ST-GCN), so the keypoints sit on the rendered figures and are checked against them."""
import json
import os.path as osp

import cv2
import pytest

from helpers import ZOO_M_B, ZOO_STGCN, load_tool
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video

POSE_CFG, POSE_CKPT = ZOO_M_B
ACT_CFG, ACT_CKPT = ZOO_STGCN


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp('video_actions')
    toy = write_toy_video(str(d / 'clip.avi'), [ToyActor('drink', (0.2, 0.4)),
                                                ToyActor('jump', (0.8, 0.6), height=0.5)],
                          12, seed=8)
    (d / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    return dict(dir=d, video=str(d / 'clip.avi'), boxes=str(d / 'boxes.json'), toy=toy,
                tool=load_tool('demo/video_actions.py'))


def _args(s, *extra):
    return [s['video'], '--boxes', s['boxes'], '--pose-config', POSE_CFG,
            '--pose-checkpoint', POSE_CKPT, '--action-config', ACT_CFG,
            '--action-checkpoint', ACT_CKPT, '--labels', 'toy', '--window', '8',
            '--stride', '4', '--print-every', '0', *extra]


# the camera of --camera below: f 320 px, principal point (160, 120), 1.2 m up, 0.3 rad down
CAMERA = (320.0, 320.0, 160.0, 120.0, 1.2, 0.3)
GRID = (0.0, -4.0, 0.05, 160, 160)   # video_actions.py's default --grid: x0, y0, res, W, H
# docs/social.md's profile table: (amplitude, front, rear, side, lethal radius); blend law
# below p < 0.6 toward 'unknown'; cutoff 10
PROFILES = {'jump': (240, 1.0, 1.0, 1.0, 0.4), 'pickup': (200, 0.5, 0.35, 0.3, 0.25),
            'stand up': (200, 0.45, 0.3, 0.35, 0.25), 'drink': (180, 0.2, 0.2, 0.2, 0.0),
            'sit down': (180, 0.2, 0.2, 0.2, 0.0), 'unknown': (220, 0.6, 0.45, 0.45, 0.3)}
CONFIDENCE, CUTOFF = 0.6, 10


def _floor_point(track):
    """A track's floor point by docs/social.md's rule, worked here: the ankles' midpoint when
    both ankle scores reach 0.3, else the box's bottom centre; through the inverse of
    H = K [[0, -1, 0], [-sin p, 0, h cos p], [cos p, 0, h sin p]]."""
    import numpy as np
    kp, sc, (x1, y1, x2, y2) = np.asarray(track['keypoints']), track['scores'], track['bbox']
    u, v = kp[15:17].mean(0) if min(sc[15], sc[16]) >= 0.3 else ((x1 + x2) / 2, y2)
    fx, fy, cx, cy, h, p = CAMERA
    H = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]) @ np.array(
        [[0, -1, 0], [-np.sin(p), 0, h * np.cos(p)], [np.cos(p), 0, h * np.sin(p)]])
    g = np.linalg.solve(H, [u, v, 1.0])
    return g[0] / g[2], g[1] / g[2]


def _profile(track):
    """(amplitude, front, rear, side, lethal radius) of a track's action and its probability
    by docs/social.md's table and blend law (each parameter w action + (1 - w) unknown,
    w = p / confidence below the confidence)."""
    import numpy as np
    unknown = np.array(PROFILES['unknown'], float)
    if track['action'] is None:
        return unknown
    w = min(1.0, track['action_prob'] / CONFIDENCE)
    return w * np.array(PROFILES[track['action']], float) + (1 - w) * unknown


def _occupancy(cost):
    """nav2's cost -> occupancy (docs/social.md): 0 -> 0, 1..252 -> 1 + 97 (c - 1) // 251."""
    import numpy as np
    c = np.asarray(cost, np.int64)
    return np.where(c <= 0, 0, 1 + 97 * (np.clip(c, 1, 252) - 1) // 251)


def _read_costmap(yaml_path):
    """(occupancy[j, i] with row 0 the lowest y, the YAML) of a raw-mode map_server map, read
    with PyYAML and cv2 by docs/social.md's rules (pixel = occupancy, image row 0 the top)."""
    import yaml
    meta = yaml.safe_load(open(yaml_path))
    img = cv2.imread(osp.join(osp.dirname(yaml_path), meta['image']), cv2.IMREAD_UNCHANGED)
    return img[::-1].astype(int), meta


def _cell_distances(people):
    """(P, H, W) distances (m) from each cell centre to each floor point."""
    import numpy as np
    x0, y0, res, w, h = GRID
    xs, ys = x0 + (np.arange(w) + 0.5) * res, y0 + (np.arange(h) + 0.5) * res
    return np.stack([np.hypot(xs[None, :] - px, ys[:, None] - py) for px, py in people])


def test_jsonl_video_and_costmap(setup, tmp_path, capsys):
    """The events equal ActionStream's run directly on the same video with the rendered boxes;
    the video has every frame at the source's size, the event drawn on it; the costmaps' cells
    are what docs/social.md's rule gives the people of their frame."""
    import numpy as np
    from lowlight_mm.apis.outputs import draw_event
    from lowlight_mm.apis.stream import ActionStream
    from lowlight_mm.datasets.toy_actions import ACTIONS
    jsonl, video, cm = tmp_path / 'ev.jsonl', tmp_path / 'out.avi', tmp_path / 'costmap'
    rc = setup['tool'].main(_args(setup, '--out-jsonl', str(jsonl), '--out-video', str(video),
                                  '--costmap', str(cm), '--costmap-every', '5',
                                  '--camera', *map(str, CAMERA)))
    out = capsys.readouterr().out
    assert rc == 0 and 'video_actions: 12 frames' in out and 'first action label at frame 3' in out
    events = [json.loads(ln) for ln in jsonl.read_text().splitlines()]
    assert [e['frame'] for e in events] == list(range(12))
    assert {t['action'] for t in events[-1]['tracks']} <= set(ACTIONS)
    assert events[2]['tracks'][0]['action'] is None and events[3]['tracks'][0]['action_age'] == 0

    # the independent path: ActionStream on the video file, the toy's own boxes every frame
    # (not the --boxes file), the models built by ActionStream from (config, checkpoint)
    xywh = setup['toy'].boxes

    def truth(index, _boxes):
        b = xywh[:, index]
        return np.concatenate([b[:, :2], b[:, :2] + b[:, 2:], np.ones((len(b), 1))], 1)

    ref = list(ActionStream(None, (POSE_CFG, POSE_CKPT), (ACT_CFG, ACT_CKPT), labels=ACTIONS,
                            schedule=dict(det_every=1, merge_iou=None), boxes_hook=truth,
                            recognition=dict(window=8, stride=4),
                            build=dict(backend='onnxruntime'))(setup['video']))
    assert len(ref) == len(events) == 12
    for ours, theirs in zip(events, ref):
        assert ours['frame'] == theirs['frame'] and ours['time'] == pytest.approx(theirs['time'])
        assert [t['id'] for t in ours['tracks']] == [t['id'] for t in theirs['tracks']]
        for a, b in zip(ours['tracks'], theirs['tracks']):
            assert (a['action'], a['action_age']) == (b['action'], b['action_age'])
            assert a['bbox'] == pytest.approx(b['bbox'], abs=1e-3)
            assert np.asarray(a['keypoints']) == pytest.approx(np.asarray(b['keypoints']),
                                                               abs=1e-2)
            if a['action'] is not None:
                assert a['action_prob'] == pytest.approx(b['action_prob'], abs=1e-4)
    assert sum(len(e['tracks']) for e in events) == 24   # both actors on every frame

    # the joints are on the rendered figures: each track's 17 joints against the rendered
    # joints of the figure whose box it holds, mean distance over the box height; a pose
    # at the box centre (an untrained model's) is a third of the box height off or more
    err, centre_err = [], []
    for e in events:
        for t in e['tracks']:
            x1, y1, x2, y2 = t['bbox']
            who = int(np.argmin(np.abs(xywh[:, e['frame'], :2] - [x1, y1]).sum(1)))
            true_kp, h = setup['toy'].keypoints[who, e['frame']], y2 - y1
            err.append(np.linalg.norm(np.asarray(t['keypoints']) - true_kp, axis=1).mean() / h)
            centre_err.append(np.linalg.norm(true_kp - [(x1 + x2) / 2, (y1 + y2) / 2],
                                             axis=1).mean() / h)
    assert max(err) < 0.05 and min(centre_err) > 0.25   # measured: 0.016 max, 0.31 min

    # the video: 12 frames at the source's size; frame 8 is the event drawn on source frame 8
    src, cap = cv2.VideoCapture(setup['video']), cv2.VideoCapture(str(video))
    src_frames, out_frames = [], []
    for c, acc in ((src, src_frames), (cap, out_frames)):
        while True:
            ok, img = c.read()
            if not ok:
                break
            acc.append(img)
        c.release()
    assert len(out_frames) == len(src_frames) == 12
    assert {f.shape for f in out_frames} == {src_frames[0].shape} == {(240, 320, 3)}
    drawn = draw_event(src_frames[8], events[8])
    strokes = np.abs(drawn.astype(int) - src_frames[8]).max(2) > 60
    assert strokes.sum() > 200
    err_drawn = np.abs(out_frames[8].astype(int) - drawn)[strokes].mean()
    err_plain = np.abs(out_frames[8].astype(int) - src_frames[8])[strokes].mean()
    assert err_drawn < 25 < err_plain   # MJPG noise, against the strokes themselves
    cv2.imwrite(str(tmp_path / 'frame8.png'), out_frames[8])

    # costmaps on frames 0, 5 and 10 (every 5 frames from the first)
    assert sorted(p.name for p in cm.glob('*.yaml')) == [
        'costmap_000000.yaml', 'costmap_000005.yaml', 'costmap_000010.yaml']
    x0, y0, res, w, h = GRID
    for frame in (0, 5, 10):
        occ, meta = _read_costmap(str(cm / f'costmap_{frame:06d}.yaml'))
        assert occ.shape == (h, w) and meta['resolution'] == res
        assert meta['origin'][:2] == [x0, y0]
        tracks = events[frame]['tracks']
        people = [_floor_point(t) for t in tracks]
        assert all(x0 < px < x0 + w * res and y0 < py < y0 + h * res for px, py in people)
        d = _cell_distances(people)
        prof = np.array([_profile(t) for t in tracks])
        # the lethal core (254, occupancy 100): exactly the cells whose centre is within
        # each person's lethal radius of the action and its probability
        core = np.any(d <= prof[:, 4, None, None], 0)
        assert np.array_equal(occ == 100, core), frame
        # none only where every action there has none ('drink' at p >= 0.6: frames 5, 10)
        assert core.sum() > 0 or prof[:, 4].max() == 0, frame
        assert frame != 0 or core.sum() > 0   # frame 0: both 'unknown', 0.3 m
        # the graded margin: at least the Gaussian of the action's amplitude and its
        # smallest variance (walking only stretches the front), taken one cell diagonal
        # farther, as ROS's sampling may put the bump up to a cell off the cell centres
        slack = res * np.sqrt(2)
        lo = prof[:, 0, None, None] * np.exp(-(d + slack) ** 2 /
                                             (2 * prof[:, 1:4].min(1)[:, None, None]))
        lo = np.where(lo < CUTOFF, 0, lo).max(0)
        assert (occ >= _occupancy(np.floor(lo))).all(), frame
        assert (lo >= CUTOFF).sum() > 300, frame
    # frame 0: no action yet and no floor history (speed 0): both people 'unknown', A 220,
    # front 0.60, rear and side 0.45 m2; each graded cell also at most the Gaussian of the
    # largest variance taken one cell diagonal nearer; cells beyond its cutoff (2 m) free
    occ, _ = _read_costmap(str(cm / 'costmap_000000.yaml'))
    d = _cell_distances([_floor_point(t) for t in events[0]['tracks']])
    a, front, rear, side, _ = PROFILES['unknown']
    hi = a * np.exp(-np.maximum(d - slack, 0) ** 2 / (2 * max(front, rear, side)))
    hi = np.where(hi < CUTOFF, 0, hi).max(0)
    assert (occ[occ < 100] <= _occupancy(np.ceil(hi))[occ < 100]).all()
    assert (occ[d.min(0) > 2.0] == 0).all() and (d.min(0) > 2.0).sum() > 10000
    assert ((occ > 0) & (occ < 100)).sum() > 500   # a wide graded margin around both


def test_jsonl_is_whole_after_ctrl_c(setup, tmp_path, capsys, monkeypatch):
    from lowlight_mm.apis.video_job import SourceFrames
    tool = setup['tool']
    real = SourceFrames.__iter__

    def interrupted(self):
        for i, fr in enumerate(real(self)):
            if i == 5:
                raise KeyboardInterrupt  # Ctrl-C while the 6th frame is read
            yield fr

    monkeypatch.setattr(SourceFrames, '__iter__', interrupted)
    jsonl = tmp_path / 'ev.jsonl'
    rc = tool.main(_args(setup, '--out-jsonl', str(jsonl)))
    assert rc == 0 and '; interrupted' in capsys.readouterr().out
    text = jsonl.read_text()
    assert text.endswith('\n')
    assert [json.loads(ln)['frame'] for ln in text.splitlines()] == [0, 1, 2, 3, 4]


def test_bad_input_is_one_line(setup, tmp_path, capsys):
    tool = setup['tool']
    assert tool.main([str(tmp_path / 'none.mp4'), '--boxes', setup['boxes'], '--pose-config',
                      POSE_CFG, '--pose-checkpoint', POSE_CKPT]) == 2
    err = capsys.readouterr().err
    assert 'none.mp4: no such video' in err and len(err.strip().splitlines()) == 1
    assert tool.main(_args(setup, '--video-id', 'other')) == 2
    assert "no boxes of video 'other'" in capsys.readouterr().err
    assert osp.exists(setup['video'])


def test_output_video_keeps_the_source_rate_and_says_what_runs(setup, tmp_path, capsys):
    from lowlight_mm.testing.videos import render_toy_frames, write_video
    toy = render_toy_frames([ToyActor('drink', (0.3, 0.3))], 6, seed=2)
    src = write_video(str(tmp_path / 'clip.avi'), toy.frames, fps=12.5)
    (tmp_path / 'b.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    video = tmp_path / 'out.avi'
    args = _args(setup, '--out-video', str(video), '--thresholds', '0.4')
    args[0], args[2] = src, str(tmp_path / 'b.json')
    assert setup['tool'].main(args) == 0
    out = capsys.readouterr().out
    cap = cv2.VideoCapture(str(video))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(12.5)
    cap.release()
    assert 'output video 12.5 fps (container)' in out
    assert 'pose lean numpy, onnxruntime, flip off; threads 2' in out
    # the zoo ST-GCN's config filters at 0.0: the threshold given replaces it, the line says so
    assert "keypoint filter: threshold 0.4 (given), replacing the config's 0.0" in out


def test_unwritable_video_and_costmap_without_camera_are_errors(setup, tmp_path, capsys):
    """A video whose folder can be made is written (the folder made); one under a file is
    refused in one line before any work; --costmap without --camera is refused."""
    tool = setup['tool']
    made = tmp_path / 'no' / 'dir' / 'x.avi'
    assert tool.main(_args(setup, '--out-video', str(made), '--max-frames', '3')) == 0
    cap = cv2.VideoCapture(str(made))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    cap.release()
    capsys.readouterr()
    (tmp_path / 'afile').write_text('x')
    bad = tmp_path / 'afile' / 'x.avi'
    assert tool.main(_args(setup, '--out-video', str(bad))) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'video_actions: error: --out-video {bad}: '
                                               'cannot write there: ')
    assert (tmp_path / 'afile').read_text() == 'x'
    assert tool.main(_args(setup, '--costmap', str(tmp_path / 'cm'))) == 2
    assert '--costmap needs --camera' in capsys.readouterr().err
    assert not (tmp_path / 'cm').exists()


def test_drawing_scales_with_the_frame_and_shows_on_dark_and_bright():
    import numpy as np
    from lowlight_mm.apis.outputs import draw_event
    kp = [[960 + 10 * (j % 3), 300 + 40 * j] for j in range(17)]
    event = dict(tracks=[dict(id=3, bbox=[800, 250, 1120, 1000], keypoints=kp,
                              scores=[0.9] * 17, action='drink', action_prob=0.8)])
    for level in (5, 250):  # a dark and a bright frame
        img = np.full((1080, 1920, 3), level, np.uint8)
        out = draw_event(img, event)
        changed = (np.abs(out.astype(int) - level).max(2) > 60)
        # the label above the box: rows with drawn pixels between the frame top and the box
        rows = np.flatnonzero(changed[:250, 800:1400].any(1))
        assert rows.max() - rows.min() >= 30  # text + bar at least 30 px tall at 1080p
        # the box's left edge is several pixels wide, not a 1-pixel line
        cols = np.flatnonzero(changed[600, 780:830])
        assert len(cols) >= 4
    small = draw_event(np.full((240, 320, 3), 5, np.uint8),
                       dict(tracks=[dict(event['tracks'][0], bbox=[100, 60, 180, 230],
                                         keypoints=[[140, 70 + 9 * j] for j in range(17)])]))
    assert (np.abs(small.astype(int) - 5).max(2) > 60).sum() > 0


def test_ros2_bag_holds_the_costmaps_of_the_run(setup, tmp_path, capsys):
    """--ros2-bag next to --costmap: one map message per costmap file, on rosbag2's topics."""
    import pathlib
    from rosbags.highlevel import AnyReader
    bag, cm = tmp_path / 'run.mcap', tmp_path / 'cm'
    cam = ['--camera', '320', '320', '160', '120', '1.2', '0.3']
    assert setup['tool'].main(_args(setup, '--costmap', str(cm), '--costmap-every', '5',
                                    '--ros2-bag', str(bag), '--ros2-frame-id', 'odom',
                                    *cam)) == 0
    with AnyReader([pathlib.Path(bag)]) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
        maps, people = [], 0
        for conn, _, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            if conn.msgtype == 'nav_msgs/msg/OccupancyGrid':
                maps.append((msg.header.frame_id, msg.info.width, msg.info.height))
            elif conn.msgtype == 'map_msgs/msg/OccupancyGridUpdate':
                maps.append((msg.header.frame_id, None, None))
            else:
                people += 1
    assert topics == {'/social_costmap': 'nav_msgs/msg/OccupancyGrid',
                      '/social_costmap_updates': 'map_msgs/msg/OccupancyGridUpdate',
                      '/social_costmap_people': 'visualization_msgs/msg/MarkerArray'}
    # the default --grid 8 x 8 m at 0.05 m: 160 x 160 cells; one map per costmap file
    assert len(maps) == len(list(cm.glob('*.yaml'))) == 3
    assert maps[0] == ('odom', 160, 160) and all(m[0] == 'odom' for m in maps)
    assert people >= 1
    assert setup['tool'].main(_args(setup, '--ros2-bag', str(tmp_path / 'b.mcap'))) == 2
    assert '--ros2-bag/--ros2-publish needs --camera' in capsys.readouterr().err


def test_int8_pose_beside_a_float_detector(setup, tmp_path, capsys):
    """--backend onnxruntime-int8 --det-backend onnxruntime: each model runs the back-end named."""
    from toy_models import RTMDET_TINY, save_random_rtmdet_checkpoint
    det = save_random_rtmdet_checkpoint(tmp_path / 'det.pth')
    args = [setup['video'], '--det-config', RTMDET_TINY, '--det-checkpoint', det,
            '--pose-config', POSE_CFG, '--pose-checkpoint', POSE_CKPT,
            '--max-frames', '2', '--print-every', '0',
            '--backend', 'onnxruntime-int8', '--det-backend', 'onnxruntime']
    assert setup['tool'].main(args) == 0
    out = capsys.readouterr().out
    assert 'detector lean numpy, onnxruntime; pose lean numpy, onnxruntime-int8, flip off' in out
