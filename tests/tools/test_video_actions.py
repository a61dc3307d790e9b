"""tools/demo/video_actions.py: JSONL events, annotated video, costmaps, a clean Ctrl-C."""
import json
import os.path as osp

import cv2
import pytest

from helpers import load_tool
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
from toy_models import (TOY_ACTION_CONFIG, TOY_POSE_CONFIG, save_random_action_checkpoint,
                        save_random_pose_checkpoint)


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp('video_actions')
    toy = write_toy_video(str(d / 'clip.avi'), [ToyActor('drink', (0.2, 0.4)),
                                                ToyActor('jump', (0.8, 0.6), height=0.5)],
                          12, seed=8)
    (d / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    return dict(dir=d, video=str(d / 'clip.avi'), boxes=str(d / 'boxes.json'),
                pose=save_random_pose_checkpoint(d / 'pose.pth'),
                act=save_random_action_checkpoint(d / 'act.pth'), tool=load_tool(
                    'demo/video_actions.py'))


def _args(s, *extra):
    return [s['video'], '--boxes', s['boxes'], '--pose-config', TOY_POSE_CONFIG,
            '--pose-checkpoint', s['pose'], '--action-config', TOY_ACTION_CONFIG,
            '--action-checkpoint', s['act'], '--labels', 'toy', '--window', '8',
            '--stride', '4', '--print-every', '0', *extra]


def test_jsonl_video_and_costmap(setup, tmp_path, capsys):
    jsonl, video, cm = tmp_path / 'ev.jsonl', tmp_path / 'out.avi', tmp_path / 'costmap'
    rc = setup['tool'].main(_args(setup, '--out-jsonl', str(jsonl), '--out-video', str(video),
                                  '--costmap', str(cm), '--costmap-every', '5',
                                  '--camera', '320', '320', '160', '120', '1.2', '0.3'))
    out = capsys.readouterr().out
    assert rc == 0 and 'video_actions: 12 frames' in out and 'first action label at frame 3' in out
    events = [json.loads(ln) for ln in jsonl.read_text().splitlines()]
    assert [e['frame'] for e in events] == list(range(12))
    assert {t['action'] for t in events[-1]['tracks']} <= {'drink', 'jump', 'pickup',
                                                            'sit down', 'stand up'}
    assert events[2]['tracks'][0]['action'] is None and events[3]['tracks'][0]['action_age'] == 0
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.set(cv2.CAP_PROP_POS_FRAMES, 8)
    ok, img = cap.read()
    assert ok and n == 12
    cv2.imwrite(str(tmp_path / 'frame8.png'), img)
    # costmaps on frames 0, 5 and 10 (every 5 frames from the first)
    assert sorted(p.name for p in cm.glob('*.yaml')) == [
        'costmap_000000.yaml', 'costmap_000005.yaml', 'costmap_000010.yaml']


def test_jsonl_is_whole_after_ctrl_c(setup, tmp_path, capsys, monkeypatch):
    tool = setup['tool']
    real = tool._Frames.__iter__

    def interrupted(self):
        for i, fr in enumerate(real(self)):
            if i == 5:
                raise KeyboardInterrupt  # Ctrl-C while the 6th frame is read
            yield fr

    monkeypatch.setattr(tool._Frames, '__iter__', interrupted)
    jsonl = tmp_path / 'ev.jsonl'
    rc = tool.main(_args(setup, '--out-jsonl', str(jsonl)))
    assert rc == 0 and '; interrupted' in capsys.readouterr().out
    text = jsonl.read_text()
    assert text.endswith('\n')
    assert [json.loads(ln)['frame'] for ln in text.splitlines()] == [0, 1, 2, 3, 4]


def test_bad_input_is_one_line(setup, tmp_path, capsys):
    tool = setup['tool']
    assert tool.main([str(tmp_path / 'none.mp4'), '--boxes', setup['boxes'], '--pose-config',
                      TOY_POSE_CONFIG, '--pose-checkpoint', setup['pose']]) == 2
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
    # the toy config has no filter: the threshold given is added, and the line says so
    assert 'keypoint filter: threshold 0.4 (given), added after PreNormalize2D' in out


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


def test_labels_arid5_with_a_head_already_cut_to_arid5(setup, tmp_path, capsys):
    """The ARID-5 config's head gives 5 scores: --labels arid5 names them, picks no subset."""
    tool = setup['tool']
    assert tool._labels('arid5', 5) == (['drink', 'jump', 'pickup', 'sit down', 'stand up'],
                                        None)
    names, subset = tool._labels('arid5', 60)
    assert subset == [0, 26, 5, 7, 8] and len(names) == 5
    from lowlight_mm.utils.cli import CLIError
    with pytest.raises(CLIError, match='this one gives 7'):
        tool._labels('arid5', 7)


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
            '--pose-config', TOY_POSE_CONFIG, '--pose-checkpoint', setup['pose'],
            '--max-frames', '2', '--print-every', '0',
            '--backend', 'onnxruntime-int8', '--det-backend', 'onnxruntime']
    assert setup['tool'].main(args) == 0
    out = capsys.readouterr().out
    assert 'detector lean numpy, onnxruntime; pose lean numpy, onnxruntime-int8, flip off' in out
