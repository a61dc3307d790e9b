"""Live camera images on DDS, loopback only: the sensor-QoS subscriber, and the node end to end.

The camera here is the test's own Cyclone DDS writer: its IDL types are
written out below (not the package's), and each sample is rosbags' CDR of a
``sensor_msgs/msg/Image``, so nothing on the input side shares the node's
code. What the node sends is decoded by rosbags. Every participant is
loopback-only (``CYCLONEDDS_URI`` set to :func:`loopback_config` by
tests/conftest.py for this process, and here for the node's), and every wait
is bounded in count and time.
"""
import json
import os
import pathlib
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from helpers import ros2_typestore
from lowlight_mm.social.dds import DdsReceiver, loopback_config
from lowlight_mm.social.ros2_msgs import sink_topics
from lowlight_mm.social.subscriber import ImageSubscriber
from lowlight_mm.testing.videos import ToyActor, boxes_records, render_toy_frames

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOMAIN = 120 + os.getpid() % 25   # away from ROS's default 0 and test_ros2_dds's 150..229
TS = ros2_typestore()   # with people_msgs and map_msgs (tests/helpers.py)
T = TS.types


class Camera:
    """A camera driver's publisher: rosbags' CDR on the wire, our own IDL names for DDS."""

    def __init__(self, topic):
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.idl import IdlStruct
        from cyclonedds.idl.types import int32, sequence, uint8, uint32
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic
        from cyclonedds._clayer import ddspy_write

        @dataclass
        class Time(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):
            sec: int32
            nanosec: uint32

        @dataclass
        class Header(IdlStruct, typename='std_msgs::msg::dds_::Header_'):
            stamp: Time
            frame_id: str

        @dataclass
        class Image(IdlStruct, typename='sensor_msgs::msg::dds_::Image_'):
            header: Header
            height: uint32
            width: uint32
            encoding: str
            is_bigendian: uint8
            step: uint32
            data: sequence[uint8]

        # what a camera driver offers: rclcpp's sensor-data profile
        qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
                  Policy.History.KeepLast(1), Policy.DataRepresentation(
                      use_cdrv0_representation=True))
        self.dp = DomainParticipant(DOMAIN)
        self.writer = DataWriter(self.dp, Topic(self.dp, 'rt' + topic, Image, qos=qos), qos=qos)
        self._write = ddspy_write

    def wait_matched(self, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.writer.get_matched_subscriptions():
            time.sleep(0.02)
        return bool(self.writer.get_matched_subscriptions())

    def publish(self, img_bgr, ns):
        h, w = img_bgr.shape[:2]
        msg = T['sensor_msgs/msg/Image'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=ns // 10**9, nanosec=ns % 10**9), frame_id='camera'),
            height=h, width=w, encoding='rgb8', is_bigendian=0, step=3 * w,
            data=np.ascontiguousarray(img_bgr[:, :, ::-1]).reshape(-1))
        raw = bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/Image'))
        pad = -len(raw) % 4   # XTypes: the sample padded to 4, the count in the options
        raw = raw[:3] + bytes([raw[3] | pad]) + raw[4:] + b'\x00' * pad
        assert self._write(self.writer._ref, raw) >= 0

    def close(self):
        self.writer.__del__()
        self.dp.__del__()


def test_subscriber_gives_the_newest_frame_and_counts_the_dropped():
    topic = f'/cam_{os.getpid()}/image_raw'
    sub = ImageSubscriber(topic, 'sensor_msgs/msg/Image', domain_id=DOMAIN, loopback=True)
    cam = Camera(topic)
    try:
        assert cam.wait_matched(10)
        # both ends matched: a best-effort sample sent before the reader knows the writer
        # is lost
        deadline = time.monotonic() + 10
        while not sub.publishers() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert sub.publishers() == 1
        img = np.zeros((4, 5, 3), np.uint8)
        img[1, 2] = (10, 100, 200)   # BGR: the camera sends it as rgb8 (200, 100, 10)
        got, sent = [], 43   # the last 3 come after the last get in the loop
        for i in range(sent):
            img[0, 0, 0] = i
            cam.publish(img, 10**9 + i)
            time.sleep(0.005)
            if i % 8 == 7:   # a consumer slower than the camera: one frame per 8 sent
                s = sub.get(5.0)
                assert s is not None, (i, sub.received)
                got.append(s)
        deadline = time.monotonic() + 5
        while sub.received < sent and time.monotonic() < deadline:
            time.sleep(0.01)
        last = sub.get(5.0)
        assert last is not None, sub.received
        assert sub.get(0.2) is None   # nothing more: the slot held one frame, no queue
    finally:
        cam.close()
        sub.close()
    from lowlight_mm.social.images import decode_image_bytes
    assert sub.received >= sent - 2   # best effort on loopback: (almost) every sample
    assert sub.delivered + sub.dropped == sub.received
    assert sub.dropped >= sub.received - len(got) - 1 > 0
    seqs = [s.seq for s in got + [last]]
    assert seqs == sorted(set(seqs))
    # the one delivered after the camera stopped is the newest one received
    assert last.seq == sub.received - 1
    header, pix = decode_image_bytes(last.data, 'sensor_msgs/msg/Image')
    assert header.stamp.nanosec == pix[0, 0, 0] >= sent - 3   # one of the last sent
    img[0, 0, 0] = header.stamp.nanosec
    assert np.array_equal(pix, img)   # rgb8 back to the camera's BGR
    assert header.stamp.sec == 1


def test_a_camera_of_the_other_type_is_named():
    """A raw camera on a topic subscribed as compressed never matches (DDS types differ);
    the subscriber finds it in discovery and names its type, and run_live's warning says so."""
    from lowlight_mm.apis.ros2_node import run_live
    topic = f'/cam3_{os.getpid()}/image'
    sub = ImageSubscriber(topic, 'sensor_msgs/msg/CompressedImage', domain_id=DOMAIN,
                          loopback=True)
    cam = Camera(topic)
    try:
        deadline = time.monotonic() + 10
        while not sub.other_types() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert sub.other_types() == ['sensor_msgs/msg/Image']
        assert sub.publishers() == 0 and not cam.writer.get_matched_subscriptions()
        cam.publish(np.zeros((2, 2, 3), np.uint8), 10**9)
        logs = []
        node = SimpleNamespace(stats={})   # no frame reaches it
        res = run_live(node, sub, duration_s=1.0, warn_every_s=0.3, log=logs.append)
    finally:
        cam.close()
        sub.close()
    assert res['frames'] == res['received'] == 0 and res['warnings'] >= 1
    assert f'no frame on {topic} (sensor_msgs/msg/CompressedImage)' in logs[0]
    assert '0 publisher(s) matched; it is published as sensor_msgs/msg/Image, which this ' \
           'node does not subscribe to' in logs[0]


def test_sink_and_subscriber_share_one_loopback_domain():
    """A node has a sink and an image subscriber in one process, both loopback in one domain:
    Cyclone DDS takes one configuration per domain id, so the second one joins the first's
    (a second Domain(id, config) would fail), and closing the sink keeps the camera's frames
    coming to the subscriber."""
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.dds import SharedParticipant
    from lowlight_mm.social.ros2 import Ros2Sink
    topic = f'/cam2_{os.getpid()}/image_raw'
    sink = Ros2Sink(GridSpec.from_extent(0.0, -1.0, 2.0, 2.0, 0.5), publish=True,
                    domain_id=DOMAIN, topic=f'/grid2_{os.getpid()}', loopback=True)
    sub = cam = None
    try:
        sub = ImageSubscriber(topic, 'sensor_msgs/msg/Image', domain_id=DOMAIN, loopback=True)
        assert SharedParticipant._shared[DOMAIN][1] == 2
        sink.close()
        assert SharedParticipant._shared[DOMAIN][1] == 1
        cam = Camera(topic)
        assert cam.wait_matched(10)
        got = None
        for i in range(50):   # bounded: best effort may lose the first samples
            cam.publish(np.full((2, 3, 3), i, np.uint8), 10**9 + i)
            got = sub.get(0.1)
            if got is not None:
                break
        assert got is not None
    finally:
        if cam is not None:
            cam.close()
        if sub is not None:
            sub.close()
        sink.close()
    assert DOMAIN not in SharedParticipant._shared


def test_camera_info_gives_the_intrinsics_live():
    """A CameraInfo published beside the images (the test's own IDL type, rosbags' CDR with
    k, r, p as fixed arrays): the subscriber keeps the newest, whose fx, fy, cx, cy are what
    run_live hands SocialNode.set_camera_info."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, float64, int32, sequence, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds._clayer import ddspy_write
    from lowlight_mm.social.images import intrinsics_from_camera_info

    @dataclass
    class Time(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):
        sec: int32
        nanosec: uint32

    @dataclass
    class Header(IdlStruct, typename='std_msgs::msg::dds_::Header_'):
        stamp: Time
        frame_id: str

    @dataclass
    class RegionOfInterest(IdlStruct, typename='sensor_msgs::msg::dds_::RegionOfInterest_'):
        x_offset: uint32
        y_offset: uint32
        height: uint32
        width: uint32
        do_rectify: bool

    @dataclass
    class CameraInfo(IdlStruct, typename='sensor_msgs::msg::dds_::CameraInfo_'):
        header: Header
        height: uint32
        width: uint32
        distortion_model: str
        d: sequence[float64]
        k: array[float64, 9]
        r: array[float64, 9]
        p: array[float64, 12]
        binning_x: uint32
        binning_y: uint32
        roi: RegionOfInterest

    topic, info_topic = f'/cam4_{os.getpid()}/image_raw', f'/cam4_{os.getpid()}/camera_info'
    sub = ImageSubscriber(topic, 'sensor_msgs/msg/Image', camera_info_topic=info_topic,
                          domain_id=DOMAIN, loopback=True)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000),
              Policy.Durability.Volatile, Policy.History.KeepLast(1),
              Policy.DataRepresentation(use_cdrv0_representation=True))
    dp = DomainParticipant(DOMAIN)
    w = DataWriter(dp, Topic(dp, 'rt' + info_topic, CameraInfo, qos=qos), qos=qos)
    got = None
    try:
        deadline = time.monotonic() + 10
        while not w.get_matched_subscriptions() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert w.get_matched_subscriptions()
        for fx in (500.0, 525.0):   # the newest one is kept
            msg = T['sensor_msgs/msg/CameraInfo'](
                header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                    sec=1, nanosec=2), frame_id='camera'), height=480, width=640,
                distortion_model='plumb_bob', d=np.zeros(5),
                k=np.array([fx, 0, 319.5, 0, 526.0, 239.5, 0, 0, 1]), r=np.eye(3).reshape(-1),
                p=np.zeros(12), binning_x=0, binning_y=0,
                roi=T['sensor_msgs/msg/RegionOfInterest'](x_offset=0, y_offset=0, height=0,
                                                          width=0, do_rectify=False))
            raw = bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/CameraInfo'))
            pad = -len(raw) % 4
            assert ddspy_write(w._ref, raw[:3] + bytes([raw[3] | pad]) + raw[4:]
                               + b'\x00' * pad) >= 0
            time.sleep(0.3)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            got = sub.camera_info()
            if got is not None and intrinsics_from_camera_info(got)[0] == 525.0:
                break
            time.sleep(0.05)
    finally:
        w.__del__()
        dp.__del__()
        sub.close()
    assert got is not None
    assert intrinsics_from_camera_info(got) == (525.0, 526.0, 319.5, 239.5)
    assert sub.get(0.1) is None   # CameraInfo is not a frame


def _reader(proc, lines):
    for ln in proc.stdout:
        lines.put(ln.rstrip('\n'))
    lines.put(None)


def _wait_line(lines, seen, needle, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            ln = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        if ln is None:
            return None
        seen.append(ln)
        if needle in ln:
            return ln
    return None


@pytest.mark.slow
def test_node_live_round_trip_warning_and_ctrl_c(tmp_path):
    """Node in its own process: it warns while no camera publishes, then turns the camera's
    frames into People and grids stamped with each image's stamp, and Ctrl-C closes its bag."""
    vid = render_toy_frames([ToyActor('jump', (0.3, 0.6))], 24, seed=5)
    (tmp_path / 'boxes.json').write_text(json.dumps(boxes_records('cam', vid.boxes)))
    topic, grid_topic = f'/cam_{os.getpid()}/image_raw', f'/social_{os.getpid()}'
    people_topic = f'/people_{os.getpid()}'
    zoo = ROOT / 'checkpoints'
    params = dict(
        image_topic=topic, image_type='raw', publish=True, loopback=True, domain_id=DOMAIN,
        grid_topic=grid_topic, people_topic=people_topic, camera_intrinsics=[320.0, 320.0,
                                                                             160.0, 120.0],
        camera_height=1.2, camera_pitch=0.3, grid=[0.0, -4.0, 8.0, 8.0, 0.1],
        boxes=str(tmp_path / 'boxes.json'), video_id='cam',
        pose_config=str(ROOT / 'configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-'
                                '128x96.py'),
        pose_checkpoint=str(zoo / 'sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96_'
                                  '20261221-f5aba87f.pth'),
        threads=1, backend='torch', no_frame_warn_s=1.0, duration=120.0,
        output_bag=str(tmp_path / 'live.mcap'), out_jsonl=str(tmp_path / 'ev.jsonl'))
    import yaml
    (tmp_path / 'p.yaml').write_text(yaml.safe_dump({'social_node':
                                                     {'ros__parameters': params}}))
    rx = DdsReceiver(sink_topics(grid_topic, people_topic), DOMAIN, loopback=True)
    cam = None   # the camera starts after the node warned that no one publishes
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(), OMP_NUM_THREADS='1')
    proc = subprocess.Popen([sys.executable, str(ROOT / 'tools/ros2/social_node.py'),
                             '--params-file', str(tmp_path / 'p.yaml')], cwd=str(ROOT), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, seen = queue.Queue(), []
    threading.Thread(target=_reader, args=(proc, lines), daemon=True).start()
    got, stamps = [], []
    try:
        assert _wait_line(lines, seen, f'subscribes {topic} [sensor_msgs/msg/Image] QoS: best '
                                       'effort, volatile, keep last 1', 180), "\n".join(seen[-12:])
        warn = _wait_line(lines, seen, 'warning: no frame on', 30)
        assert warn and topic in warn and '0 publisher(s) matched' in warn, "\n".join(seen[-12:])
        cam = Camera(topic)
        assert cam.wait_matched(30)
        for i in range(len(vid.frames)):   # 5 Hz, each frame stamped by the camera
            ns = 1_800_000_000 * 10**9 + i * 200_000_000 + 7
            cam.publish(vid.frames[i], ns)
            stamps.append(ns)
            got += rx.receive(10**6, 0.2)
        people = [s for s in got if s[0] == people_topic]
        deadline = time.monotonic() + 30
        while len(people) < 3 and time.monotonic() < deadline:
            got += rx.receive(10**6, 0.2)
            people = [s for s in got if s[0] == people_topic]
        proc.send_signal(signal.SIGINT)   # Ctrl-C
        assert proc.wait(timeout=60) == 0, "\n".join(seen[-12:])
        got += rx.receive(10**6, 1.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        if cam is not None:
            cam.close()
        rx.close()
    _wait_line(lines, seen, '\0never', 2)
    summary = next(ln for ln in seen if 'frames processed' in ln)
    assert 'interrupted' in summary, "\n".join(seen[-12:])
    n = int(summary.split('social_node: ')[1].split()[0])
    people = [TS.deserialize_cdr(raw, 'people_msgs/msg/People') for t, raw in got
              if t == people_topic]
    grids = [TS.deserialize_cdr(raw, 'nav_msgs/msg/OccupancyGrid') for t, raw in got
             if t == grid_topic]
    assert n >= 3 and len(people) == n, (n, len(people), "\n".join(seen[-12:]))
    pstamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in people]
    assert pstamps == sorted(pstamps) and set(pstamps) <= set(stamps)
    assert grids and (grids[0].info.width, grids[0].info.height) == (80, 80)
    assert grids[0].header.stamp.sec * 10**9 + grids[0].header.stamp.nanosec in stamps
    assert all(p.people and p.people[0].name == '0' for p in people[1:])
    # the bag was closed on Ctrl-C: rosbags reads it, the same People as on the wire
    with AnyReader([tmp_path / 'live.mcap'], default_typestore=TS) as r:
        bag_people = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                      if c.topic == people_topic]
    assert [p.header.stamp.nanosec for p in bag_people] == [p.header.stamp.nanosec
                                                             for p in people]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.tmp-')]
    events = [json.loads(ln) for ln in (tmp_path / 'ev.jsonl').read_text().splitlines()]
    assert [e['stamp']['sec'] * 10**9 + e['stamp']['nanosec'] for e in events] == pstamps
