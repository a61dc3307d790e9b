"""tools/ros2/social_node.py: image bags in, People / grids / markers out, checked with rosbags.

The input bags are written by rosbags (its own CDR and its own rosbag2
writer, not the node's), the output bags are read back and decoded by
rosbags. The models are the zoo's trained toy pose model and toy ST-GCN
(checkpoints/); the boxes are the rendered ones (the zoo has no detector).
The clip is a rendered toy video, not camera footage; the last test also runs a clip
of a real photograph (scikit-image's astronaut, zoomed and panned: real image content,
synthetic motion).
"""
import json
import pathlib
import os.path as osp

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from helpers import ROOT, ZOO_M_B, ZOO_STGCN, load_tool, ros2_typestore
from lowlight_mm.testing.videos import ToyActor, boxes_records, render_toy_frames

POSE_CFG, POSE_CKPT = ZOO_M_B
ACT_CFG, ACT_CKPT = ZOO_STGCN
# the floor-facing camera of the toy video (320 x 240): f 320 px, 1.2 m up, 0.3 rad down
K = (320.0, 320.0, 160.0, 120.0)
BASE_NS = 1_700_000_000_123_456_789   # an epoch stamp that float seconds cannot hold exactly
FPS = 30
N = 16

TS = ros2_typestore()   # with people_msgs and map_msgs (tests/helpers.py)
T = TS.types


def _stamp(ns):
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns, frame='camera'):
    return T['std_msgs/msg/Header'](stamp=_stamp(ns), frame_id=frame)


def _info(ns):
    fx, fy, cx, cy = K
    return T['sensor_msgs/msg/CameraInfo'](
        header=_header(ns), height=240, width=320, distortion_model='plumb_bob',
        d=np.zeros(5), k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1.0]), r=np.eye(3).reshape(-1),
        p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1.0, 0]), binning_x=0, binning_y=0,
        roi=T['sensor_msgs/msg/RegionOfInterest'](x_offset=0, y_offset=0, height=0, width=0,
                                                  do_rectify=False))


def write_image_bag(path, images, stamps, kind='jpeg', storage=StoragePlugin.MCAP,
                    topic='/camera/image_raw/compressed', info_topic='/camera/camera_info',
                    encoding='bgr8'):
    """A rosbag2 written by rosbags: images (BGR) as CompressedImage (kind jpeg/png) or
    Image (kind 'raw', ``encoding``), in the order given, and one CameraInfo."""
    with Writer(path, version=8, storage_plugin=storage) as w:
        ty = 'sensor_msgs/msg/Image' if kind == 'raw' else 'sensor_msgs/msg/CompressedImage'
        conn = w.add_connection(topic, ty, typestore=TS)
        if info_topic:
            ic = w.add_connection(info_topic, 'sensor_msgs/msg/CameraInfo', typestore=TS)
            w.write(ic, int(stamps[0]), TS.serialize_cdr(_info(int(stamps[0])),
                                                         'sensor_msgs/msg/CameraInfo'))
        for img, ns in zip(images, stamps):
            ns = int(ns)
            if kind == 'raw':
                data = np.ascontiguousarray(img).view(np.uint8).reshape(-1)  # 16-bit too
                msg = T[ty](header=_header(ns), height=img.shape[0], width=img.shape[1],
                            encoding=encoding, is_bigendian=0,
                            step=img.shape[1] * (img.shape[2] if img.ndim == 3 else 1)
                            * img.itemsize, data=data)
            else:
                ok, buf = cv2.imencode('.' + kind, img)
                assert ok
                msg = T[ty](header=_header(ns), format=kind, data=buf.reshape(-1))
            w.write(conn, ns, TS.serialize_cdr(msg, ty))
    return str(path)


@pytest.fixture(scope='module')
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp('social_node')
    vid = render_toy_frames([ToyActor('jump', (0.3, 0.6)), ToyActor('drink', (0.8, 0.7),
                                                                    height=0.5)], N, seed=3)
    # the frames as the bag will hold them: JPEG bytes, also written as a folder of
    # frames for video_actions.py (same bytes, so both decode the same pixels)
    frames_dir = d / 'clip'
    frames_dir.mkdir()
    jpegs = []
    for i, img in enumerate(vid.frames):
        ok, buf = cv2.imencode('.jpeg', img)
        (frames_dir / f'{i:04d}.jpg').write_bytes(buf.tobytes())
        jpegs.append(cv2.imdecode(buf, cv2.IMREAD_COLOR))
    (d / 'clip.json').write_text(json.dumps(boxes_records('clip', vid.boxes)))
    stamps = [BASE_NS + round(i * 1e9 / FPS) for i in range(N)]
    bag = write_image_bag(d / 'in_bag', vid.frames, stamps)
    return dict(dir=d, frames=vid.frames, jpegs=jpegs, stamps=stamps, bag=bag,
                boxes=str(d / 'clip.json'), frames_dir=str(frames_dir),
                tool=load_tool('ros2/social_node.py'))


def _params(tmp_path, clip, **extra):
    p = dict(image_topic='/camera/image_raw/compressed', camera_info_topic='/camera/camera_info',
             camera_height=1.2, camera_pitch=0.3, boxes=clip['boxes'], video_id='clip',
             pose_config=POSE_CFG, pose_checkpoint=POSE_CKPT, action_config=ACT_CFG,
             action_checkpoint=ACT_CKPT, labels='toy', window=8, stride=4, threads=1,
             backend='torch', grid=[0.0, -4.0, 8.0, 8.0, 0.1], costmap_every=2, full_every=3)
    p.update(extra)
    f = tmp_path / 'params.yaml'
    import yaml
    f.write_text(yaml.safe_dump({'/robot/social_node': {'ros__parameters': p}}))
    return str(f)


def _read_bag(path):
    with AnyReader([pathlib.Path(path)], default_typestore=TS) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
        msgs = [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]
    return topics, msgs


def _ns(stamp):
    return stamp.sec * 10**9 + stamp.nanosec


def _msg_stamps(m):
    """Header stamps of a message (each marker's for a MarkerArray)."""
    if hasattr(m, 'markers'):
        return [_ns(mk.header.stamp) for mk in m.markers]
    return [_ns(m.header.stamp)]


def _strip(e):
    return {k: v for k, v in e.items() if k not in ('timing', 'stamp', 'time')}


def test_bag_in_bag_out_people_grids_and_stamps(clip, tmp_path, capsys):
    out, ev = tmp_path / 'out.mcap', tmp_path / 'ev.jsonl'
    rc = clip['tool'].main(['--params-file', _params(tmp_path, clip),
                            '--input-bag', clip['bag'], '--output-bag', str(out),
                            '--out-jsonl', str(ev)])
    text = capsys.readouterr().out
    assert rc == 0, text
    # every topic with its type and QoS, at start
    assert 'reads /camera/image_raw/compressed [sensor_msgs/msg/CompressedImage]' in text
    assert f'records into {out}: /people [people_msgs/msg/People] QoS: reliable, volatile' in text
    assert '/social_costmap [nav_msgs/msg/OccupancyGrid] QoS: reliable, transient local' in text
    assert f'{N} of {N} frames processed in stamp order; 0 with non-monotonic stamps' in text
    events = [json.loads(ln) for ln in ev.read_text().splitlines()]
    assert [e['frame'] for e in events] == list(range(N))
    assert [e['stamp']['sec'] * 10**9 + e['stamp']['nanosec'] for e in events] == clip['stamps']
    topics, msgs = _read_bag(out)
    assert topics == {'/social_costmap': 'nav_msgs/msg/OccupancyGrid',
                      '/social_costmap_updates': 'map_msgs/msg/OccupancyGridUpdate',
                      '/social_costmap_people': 'visualization_msgs/msg/MarkerArray',
                      '/people': 'people_msgs/msg/People'}
    # a map every 2 frames: frames 0, 2, ..., each message stamped with its image's stamp
    map_stamps = [clip['stamps'][i] for i in range(0, N, 2)]
    people = [m for t, _, m in msgs if t == '/people']
    assert [_ns(m.header.stamp) for m in people] == map_stamps
    stamps = [(log_t, _msg_stamps(m)) for _, log_t, m in msgs]
    assert all(set(ss) == {log_t} for log_t, ss in stamps)   # log time = header stamps
    assert {log_t for log_t, _ in stamps} == set(map_stamps)
    grids = [m for t, _, m in msgs if t in ('/social_costmap', '/social_costmap_updates')]
    assert len(grids) == len(map_stamps)   # one grid or update per map (toy people move)
    assert (grids[0].info.width, grids[0].info.height) == (80, 80)
    # People: name = track id, tags = action / action_prob, reliability = mean keypoint score
    for m in people:
        i = clip['stamps'].index(_ns(m.header.stamp))
        tracks = {str(t['id']): t for t in events[i]['tracks']}
        assert m.header.frame_id == 'map'
        assert {p.name for p in m.people} <= set(tracks) and m.people
        for p in m.people:
            tr = tracks[p.name]
            assert p.reliability == pytest.approx(np.mean(tr['scores']), abs=1e-12)
            if tr['action'] is None:
                assert list(p.tagnames) == [] and list(p.tags) == []
            else:
                assert list(p.tagnames) == ['action', 'action_prob']
                assert p.tags[0] == tr['action']
                assert float(p.tags[1]) == pytest.approx(tr['action_prob'], rel=1e-5)
            assert p.position.z == 0.0 and p.velocity.z == 0.0
    assert any(p.tagnames for m in people for p in m.people)  # actions reached the People


def _floor(u, v, height=1.2, pitch=0.3):
    """The floor point of pixel (u, v), by intersecting its ray with z = 0 (closed form;
    REP-103: x forward, y left), the camera of K at ``height`` m looking ``pitch`` down."""
    fx, fy, cx, cy = K
    d_cam = np.array([(u - cx) / fx, (v - cy) / fy, 1.0])      # right, down, forward
    s, c = np.sin(pitch), np.cos(pitch)
    right, down, fwd = np.array([0, -1, 0.0]), np.array([-s, 0, -c]), np.array([c, 0, -s])
    d = d_cam[0] * right + d_cam[1] * down + d_cam[2] * fwd
    t = -height / d[2]
    return t * d[:2]


def test_people_positions_are_the_foot_points_on_the_floor(clip, tmp_path, capsys):
    """The People position of a track whose ankles are confident is the ankle midpoint's ray
    through the CameraInfo camera, meeting the floor."""
    out, ev = tmp_path / 'out', tmp_path / 'ev.jsonl'
    assert clip['tool'].main(['--params-file', _params(tmp_path, clip), '--input-bag',
                              clip['bag'], '--output-bag', str(out), '--out-jsonl', str(ev),
                              '--max-frames', '10', '--costmap-every', '1']) == 0
    assert 'metadata.yaml' in {p.name for p in out.iterdir()}  # a rosbag2 folder
    events = [json.loads(ln) for ln in ev.read_text().splitlines()]
    _, msgs = _read_bag(out)
    checked = 0
    for m in (m for t, _, m in msgs if t == '/people'):
        e = events[clip['stamps'].index(_ns(m.header.stamp))]
        for p in m.people:
            tr = next(t for t in e['tracks'] if str(t['id']) == p.name)
            sc, kp = tr['scores'], tr['keypoints']
            if min(sc[15], sc[16]) < 0.3:
                continue
            u, v = (kp[15][0] + kp[16][0]) / 2, (kp[15][1] + kp[16][1]) / 2
            assert (p.position.x, p.position.y) == pytest.approx(tuple(_floor(u, v)), abs=1e-9)
            checked += 1
    assert checked >= 3


def _video_actions_events(clip, out, capsys):
    """video_actions.py's events on the clip's folder of frames, with the node's models and
    settings: the independent path the node's events are compared with."""
    va = load_tool('demo/video_actions.py')
    assert va.main([clip['frames_dir'], '--boxes', clip['boxes'], '--video-id', 'clip',
                    '--pose-config', POSE_CFG, '--pose-checkpoint', POSE_CKPT,
                    '--action-config', ACT_CFG, '--action-checkpoint', ACT_CKPT,
                    '--labels', 'toy', '--window', '8', '--stride', '4', '--threads', '1',
                    '--backend', 'torch', '--fps', str(FPS), '--print-every', '0',
                    '--out-jsonl', str(out)]) == 0
    capsys.readouterr()
    return [json.loads(ln) for ln in out.read_text().splitlines()]


def test_events_equal_video_actions_on_the_same_frames(clip, tmp_path, capsys):
    """The bag's JPEG frames through the node and, as a folder of the same JPEG files,
    through video_actions.py with the same models and settings: the same events."""
    ev, ref = tmp_path / 'node.jsonl', tmp_path / 'video_actions.jsonl'
    assert clip['tool'].main(['--params-file', _params(tmp_path, clip), '--input-bag',
                              clip['bag'], '--output-bag', str(tmp_path / 'o.mcap'),
                              '--out-jsonl', str(ev)]) == 0
    ours = [json.loads(ln) for ln in ev.read_text().splitlines()]
    theirs = _video_actions_events(clip, ref, capsys)
    assert len(ours) == len(theirs) == N
    # the node's times are whole-ns stamps (round(i * 1e9 / 30)), video_actions' i / 30: the
    # times and the image velocities (px/s, float32) agree to rounding, the rest exactly
    def vel(es):
        return [v for e in es for t in e['tracks'] for v in (t.get('velocity') or [])]

    def no_vel(es):
        return [dict(_strip(e), tracks=[{k: v for k, v in t.items() if k != 'velocity'}
                                        for t in e['tracks']]) for e in es]
    assert no_vel(ours) == no_vel(theirs)
    assert [e['time'] for e in ours] == pytest.approx([e['time'] for e in theirs], abs=1e-9)
    assert vel(ours) == pytest.approx(vel(theirs), rel=1e-6, abs=1e-4) and vel(ours)
    assert any(t['action'] for e in ours for t in e['tracks'])


def test_non_monotonic_stamps_sqlite3_bag_and_a_raw_topic(clip, tmp_path, capsys):
    """A sqlite3 bag of raw rgb8 Images recorded out of stamp order: processed in stamp
    order, the count reported."""
    order = [0, 1, 3, 2, 4, 6, 5, 7]   # 2 messages stamped before an earlier one
    imgs = [cv2.cvtColor(clip['frames'][i], cv2.COLOR_BGR2RGB) for i in order]
    stamps = [clip['stamps'][i] for i in order]
    bag = write_image_bag(tmp_path / 'raw_bag', imgs, stamps, kind='raw', encoding='rgb8',
                          storage=StoragePlugin.SQLITE3, topic='/camera/image_raw')
    ev = tmp_path / 'ev.jsonl'
    rc = clip['tool'].main(['--params-file', _params(tmp_path, clip), '--input-bag', bag,
                            '--image-topic', '/camera/image_raw', '--output-bag',
                            str(tmp_path / 'o.mcap'), '--out-jsonl', str(ev)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert '2 of 8 messages on /camera/image_raw have non-monotonic stamps' in text
    assert '8 of 8 frames processed in stamp order; 2 with non-monotonic stamps' in text
    events = [json.loads(ln) for ln in ev.read_text().splitlines()]
    assert [e['stamp']['sec'] * 10**9 + e['stamp']['nanosec'] for e in events] == \
        sorted(stamps)


def test_bad_input_is_one_line(clip, tmp_path, capsys):
    tool = clip['tool']
    params = _params(tmp_path, clip)
    # a bag without the topic: the error lists the bag's topics
    assert tool.main(['--params-file', params, '--input-bag', clip['bag'], '--image-topic',
                      '/front/image', '--output-bag', str(tmp_path / 'a.mcap')]) == 2
    err = capsys.readouterr().err
    assert 'no topic /front/image in the bag; its topics: /camera/camera_info ' \
           '(sensor_msgs/msg/CameraInfo), /camera/image_raw/compressed ' \
           '(sensor_msgs/msg/CompressedImage)' in err and len(err.strip().splitlines()) == 1
    # an unsupported encoding: named
    bag = write_image_bag(tmp_path / 'b16', [np.zeros((4, 4), np.uint16)] * 2,
                          clip['stamps'][:2], kind='raw', encoding='mono16',
                          topic='/camera/image_raw')
    assert tool.main(['--params-file', params, '--input-bag', bag, '--image-topic',
                      '/camera/image_raw', '--output-bag', str(tmp_path / 'b.mcap')]) == 2
    assert "encoding 'mono16' is not supported" in capsys.readouterr().err
    assert not (tmp_path / 'b.mcap').exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.tmp-')]
    # a corrupt JPEG after 3 good frames: named with its place and stamp, one line; no
    # output bag that looks finished, the JSONL keeps the 3 frames before it
    bag = tmp_path / 'corrupt'
    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/camera/image_raw/compressed',
                                'sensor_msgs/msg/CompressedImage', typestore=TS)
        for i, ns in enumerate(clip['stamps'][:5]):
            ok, buf = cv2.imencode('.jpeg', clip['frames'][i])
            data = buf.reshape(-1)[:50] if i == 3 else buf.reshape(-1)   # truncated JPEG
            w.write(conn, ns, TS.serialize_cdr(T['sensor_msgs/msg/CompressedImage'](
                header=_header(ns), format='jpeg', data=data), 'sensor_msgs/msg/CompressedImage'))
    ev = tmp_path / 'c.jsonl'
    assert tool.main(['--params-file', params, '--input-bag', str(bag), '--camera-info-topic',
                      '', '--camera-intrinsics', *map(str, K), '--output-bag',
                      str(tmp_path / 'c.mcap'), '--out-jsonl', str(ev)]) == 2
    err = capsys.readouterr().err
    assert f"/camera/image_raw/compressed message 3 in stamp order (stamp {clip['stamps'][3]} " \
           "ns): sensor_msgs/CompressedImage ('jpeg', 50 bytes): OpenCV cannot decode it" in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'c.mcap').exists()
    assert [json.loads(ln)['frame'] for ln in ev.read_text().splitlines()] == [0, 1, 2]
    # an image topic of another type
    assert tool.main(['--params-file', params, '--input-bag', clip['bag'], '--image-topic',
                      '/camera/camera_info', '--output-bag', str(tmp_path / 'd.mcap')]) == 2
    assert 'is sensor_msgs/msg/CameraInfo, expected one of' in capsys.readouterr().err
    # an output bag that exists; a params file for another node; an unknown parameter
    assert tool.main(['--params-file', params, '--input-bag', clip['bag'], '--output-bag',
                      clip['bag']]) == 2
    assert 'the output bag exists already' in capsys.readouterr().err
    assert tool.main(['--params-file', params, '--node-name', 'other']) == 2
    assert "no entry for node 'other'" in capsys.readouterr().err
    bad = _params(tmp_path, clip, camera_heigth=1.0)
    assert tool.main(['--params-file', bad]) == 2
    assert "unknown parameter 'camera_heigth'" in capsys.readouterr().err


def test_shipped_params_file_is_the_nodes(clip):
    """configs/social/social_node.yaml (docs/social.md's robot section) reads as the node's
    parameters: every name known, every type right, the zoo files it names present."""
    tool = clip['tool']
    path = osp.join(ROOT, 'configs/social/social_node.yaml')
    from lowlight_mm.social.node_params import PARAMS, read_params
    params = read_params(path)
    assert set(params) <= set(PARAMS) and len(params) >= 30
    args = tool.parse_args(['--params-file', path, '--image-type', 'raw'])
    assert (args.image_type, args.people_topic, args.camera_height) == ('raw', '/people', 1.2)
    for name in ('pose_config', 'pose_checkpoint', 'action_config', 'action_checkpoint'):
        assert osp.isfile(osp.join(ROOT, params[name])), name


def test_ctrl_c_during_a_bag_replay_finishes_the_bag(clip, tmp_path):
    """Ctrl-C at the 4th frame of a bag: run_bag reports it, and close() finishes the
    output bag, which rosbags reads: the 3 maps sent before it, with their images' stamps.
    (A stand-in stream: one person at a fixed box, no models.)"""
    from lowlight_mm.apis.ros2_node import SocialNode, run_bag
    from lowlight_mm.social.costmap import GridSpec

    class Session:
        def step(self, frame):
            if frame.index == 3:
                raise KeyboardInterrupt
            return dict(frame=frame.index, time=frame.time, tracks=[dict(
                id=1, bbox=[150.0, 100.0, 170.0, 200.0], keypoints=None, scores=None,
                action=None, action_prob=None)])

    class Stream:
        def session(self):
            return Session()

    out = tmp_path / 'out.mcap'
    node = SocialNode(Stream(), GridSpec.from_extent(0.0, -4.0, 8.0, 8.0, 0.1),
                      camera_height=1.2, camera_pitch=0.3, intrinsics=K, out_bag=str(out))
    try:
        res = run_bag(node, clip['bag'], '/camera/image_raw/compressed', log=lambda *a: None)
    finally:
        node.close()
    assert res['interrupted'] and res['frames'] == 3
    _, msgs = _read_bag(out)
    people = [m for t, _, m in msgs if t == '/people']
    assert [_ns(m.header.stamp) for m in people] == clip['stamps'][:3]
    assert [p.name for m in people for p in m.people] == ['1', '1', '1']
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.tmp-')]


# A clip of real camera content: scikit-image's astronaut (a 512 x 512 photograph of a
# person, NASA), seen by a camera that zooms in and pans right and down over 16 frames.
# Each frame is a crop of the photo resized to 320 x 240 (4:3, BGR) and JPEG-coded, so the
# frames carry a real photo's texture, noise and JPEG statistics (not a rendered scene).
# The person's box in photo coordinates was read off the photo by eye (hair top to the
# photo's bottom edge, left arm to right elbow): x 20..365, y 12..512. Mapped through each
# crop (clipped to it, then scaled), it is the --boxes record of that frame.
ASTRO_BOX = (20.0, 12.0, 365.0, 512.0)      # x1, y1, x2, y2 in the photo
CROP_A, CROP_B = (0, 0, 512, 384), (16, 8, 416, 312)    # x0, y0, w, h (w:h = 4:3)


def _astronaut_clip(n=N, size=(320, 240)):
    from skimage import data
    photo = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2BGR)
    frames, boxes = [], np.zeros((1, n, 4))
    for i in range(n):
        a = i / (n - 1)
        x0, y0, w, h = (round(p + a * (q - p)) for p, q in zip(CROP_A, CROP_B))
        frames.append(cv2.resize(photo[y0:y0 + h, x0:x0 + w], size,
                                 interpolation=cv2.INTER_AREA))
        sx, sy = size[0] / w, size[1] / h
        x1, y1 = (max(ASTRO_BOX[0], x0) - x0) * sx, (max(ASTRO_BOX[1], y0) - y0) * sy
        x2, y2 = (min(ASTRO_BOX[2], x0 + w) - x0) * sx, (min(ASTRO_BOX[3], y0 + h) - y0) * sy
        boxes[0, i] = (x1, y1, x2 - x1, y2 - y1)
    return frames, boxes


@pytest.fixture(scope='module')
def real_clip(tmp_path_factory):
    """The astronaut clip as the bag will hold it (JPEG bytes), the same bytes as a folder
    of frames for video_actions.py, and the mapped boxes as --boxes records."""
    d = tmp_path_factory.mktemp('social_node_real')
    frames, boxes = _astronaut_clip()
    frames_dir = d / 'clip'
    frames_dir.mkdir()
    for i, img in enumerate(frames):
        ok, buf = cv2.imencode('.jpeg', img)
        assert ok
        (frames_dir / f'{i:04d}.jpg').write_bytes(buf.tobytes())
    (d / 'clip.json').write_text(json.dumps(boxes_records('clip', boxes)))
    stamps = [BASE_NS + round(i * 1e9 / FPS) for i in range(N)]
    bag = write_image_bag(d / 'in_bag', frames, stamps)
    return dict(dir=d, frames=frames, boxes_xywh=boxes, stamps=stamps, bag=bag,
                boxes=str(d / 'clip.json'), frames_dir=str(frames_dir),
                tool=load_tool('ros2/social_node.py'))


def test_real_photo_clip_events_equal_video_actions(real_clip, tmp_path, capsys):
    """A real clip as a CompressedImage bag: the node's events equal video_actions.py's
    on the same frames, here on frames of a real photograph (scikit-image's
    astronaut, zoomed and panned), not a camera video: the repository has none."""
    rc = real_clip
    # the bag holds what was meant: 16 JPEG CompressedImages of 320 x 240, in stamp order
    _, msgs = _read_bag(rc['bag'])
    imgs = [m for t, _, m in msgs if t == '/camera/image_raw/compressed']
    assert [m.format for m in imgs] == ['jpeg'] * N
    assert [_ns(m.header.stamp) for m in imgs] == rc['stamps']
    first = cv2.imdecode(np.asarray(imgs[0].data), cv2.IMREAD_COLOR)
    assert first.shape == (240, 320, 3)
    assert np.abs(first.astype(int) - rc['frames'][0]).mean() < 4   # a JPEG of frame 0
    ev, ref = tmp_path / 'node.jsonl', tmp_path / 'video_actions.jsonl'
    assert rc['tool'].main(['--params-file', _params(tmp_path, rc), '--input-bag', rc['bag'],
                            '--output-bag', str(tmp_path / 'o.mcap'),
                            '--out-jsonl', str(ev)]) == 0
    assert f'{N} of {N} frames processed in stamp order' in capsys.readouterr().out
    ours = [json.loads(ln) for ln in ev.read_text().splitlines()]
    theirs = _video_actions_events(rc, ref, capsys)
    # every frame processed, one track (the astronaut) on each, its box the given one
    # (--boxes: a detection every frame, so the box is the record's, xywh -> xyxy)
    assert [e['frame'] for e in ours] == list(range(N))
    for e in ours:
        assert len(e['tracks']) == 1, e['frame']
        x, y, w, h = rc['boxes_xywh'][0, e['frame']]
        assert e['tracks'][0]['bbox'] == pytest.approx([x, y, x + w, y + h], abs=1e-3)
    assert len({t['id'] for e in ours for t in e['tracks']}) == 1
    # the same events as video_actions.py: times and image velocities to rounding (the
    # node's times are whole-ns stamps), the rest exactly
    assert len(theirs) == N

    def vel(es):
        return [v for e in es for t in e['tracks'] for v in (t.get('velocity') or [])]

    def no_vel(es):
        return [dict(_strip(e), tracks=[{k: v for k, v in t.items() if k != 'velocity'}
                                        for t in e['tracks']]) for e in es]
    assert no_vel(ours) == no_vel(theirs)
    assert [e['time'] for e in ours] == pytest.approx([e['time'] for e in theirs], abs=1e-9)
    assert vel(ours) == pytest.approx(vel(theirs), rel=1e-6, abs=1e-4) and vel(ours)
    # the camera moves, so the box does: the velocities are not all zero
    assert max(abs(v) for v in vel(ours)) > 1.0


class _Built(Exception):
    """Raised by the stand-in ActionStream once it has the stream's settings."""


def test_both_tools_take_one_merge_iou_and_one_video_id(tmp_path, monkeypatch, capsys):
    """video_actions.py and the node build their stream by the same two rules. With a
    detector, the merge IoU is the detector schedule's default (Schedule's own field) unless
    merge_iou / --merge-iou sets it (the node once merged at 0.5). With boxes, the boxes
    served are the source's name's (video_actions' SOURCE clip.avi, the node's input bag
    clip.mcap), not the boxes file's name (other.json, which the node once took). Stand-in
    models and stream: only the settings each tool gives the stream are read."""
    import lowlight_mm.apis.inference as inference
    import lowlight_mm.apis.stream as stream_module
    from lowlight_mm.apis.follow import Schedule
    from lowlight_mm.apis.social_node_job import build_node_stream
    from lowlight_mm.social.node_params import node_settings
    from lowlight_mm.utils.cli import CLIError

    class StandIn:
        def __init__(self, *a, **k):
            pass

    seen = []

    def stream(det, pose, action, **kw):
        seen.append(kw)
        raise _Built

    monkeypatch.setattr(inference, 'PersonDetector', StandIn)
    monkeypatch.setattr(inference, 'BatchTopdownPose', StandIn)
    monkeypatch.setattr(stream_module, 'ActionStream', stream)
    for name in ('clip.avi', 'clip.mcap', 'det.pth', 'pose.pth'):
        (tmp_path / name).write_bytes(b'x')
    # one boxes file, two videos: 'clip' (the source's) and 'other' (the file's own name)
    boxes = tmp_path / 'other.json'
    boxes.write_text(json.dumps([dict(video='clip', frame=0, bbox=[10, 20, 30, 40]),
                                 dict(video='other', frame=0, bbox=[100, 50, 20, 60])]))
    va = load_tool('demo/video_actions.py')

    def va_stream(*opts):
        with pytest.raises(_Built):
            va.main([str(tmp_path / 'clip.avi'), '--pose-config', POSE_CFG, '--pose-checkpoint',
                     str(tmp_path / 'pose.pth'), '--threads', '1', *opts])
        return seen.pop()

    def node_stream(**settings):
        args = node_settings(None, 'social_node', dict(
            pose_config=POSE_CFG, pose_checkpoint=str(tmp_path / 'pose.pth'), threads=1,
            input_bag=str(tmp_path / 'clip.mcap'), **settings))
        with pytest.raises(_Built):
            build_node_stream(args)
        return seen.pop()

    det = dict(det_config='det.py', det_checkpoint=str(tmp_path / 'det.pth'))
    det_flags = ['--det-config', 'det.py', '--det-checkpoint', str(tmp_path / 'det.pth')]
    default = Schedule().merge_iou
    for kw in (va_stream(*det_flags), node_stream(**det)):
        assert Schedule.of(kw['schedule']).merge_iou == default == 0.3
        assert Schedule.of(kw['schedule']).det_every == 5
    for kw in (va_stream(*det_flags, '--merge-iou', '0.45'), node_stream(**det, merge_iou=0.45)):
        assert Schedule.of(kw['schedule']).merge_iou == 0.45

    clip_box = np.array([[10, 20, 40, 60, 1]], np.float32)   # xywh -> x1 y1 x2 y2, score 1
    for kw in (va_stream('--boxes', str(boxes)), node_stream(boxes=str(boxes))):
        assert kw['boxes_hook'](0, None) == pytest.approx(clip_box)
        assert Schedule.of(kw['schedule']).merge_iou is None
    # video_id given: that video, for both
    for kw in (va_stream('--boxes', str(boxes), '--video-id', 'other'),
               node_stream(boxes=str(boxes), video_id='other')):
        assert kw['boxes_hook'](0, None) == pytest.approx(np.array([[100, 50, 120, 110, 1]]))
    # a live node has no source name: boxes need video_id, said before any model
    live = node_settings(None, 'social_node', dict(
        pose_config=POSE_CFG, pose_checkpoint=str(tmp_path / 'pose.pth'), boxes=str(boxes)))
    with pytest.raises(CLIError, match='^boxes on a live source needs video_id'):
        build_node_stream(live)
    assert seen == []
    capsys.readouterr()
