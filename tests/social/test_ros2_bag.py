"""rosbag2 MCAP bags of the sink, read back with rosbags (and mcap_ros2) independently."""
import math
import os

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from lowlight_mm.social.bag import BagWriter
from lowlight_mm.social.camera import GroundCamera
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap
from lowlight_mm.social.nav2 import cost_to_occupancy
from lowlight_mm.social.ros2 import Ros2Sink, TrackedPerson
from lowlight_mm.utils.cli import InputError

GRID = GridSpec(0.1, -1.0, -3.0, 60, 40)
T0 = 1_700_000_000.0   # stamp origin, s
LAYER = SocialCostmap(speed_threshold=0.1)


def _frames(n):
    """(t, people) of a person walking along +x and one who leaves after frame 2."""
    out = []
    for k in range(n):
        t = 0.1 * k
        people = [TrackedPerson(1, 0.5 + 0.8 * t, -1.0, 0.0, 0.8, 'pickup', 0.7)]
        if k <= 2:
            people.append(TrackedPerson(2, 3.0, 0.5, math.pi, 0.0, None, None))
        out.append((t, people))
    return out


def _cost(people):
    return LAYER([Person(p.x, p.y, p.heading, p.speed, p.action, p.prob) for p in people], GRID)


def _write(path, frames, full_every):
    with Ros2Sink(GRID, bag=path, frame_id='map', full_every=full_every, stamp_origin=T0) as s:
        assert not os.path.exists(path)            # renamed into place on close only
        for t, people in frames:
            s.write(_cost(people), people, t)
    return s


def _replay(path):
    """The grid as a StaticLayer with subscribe_to_updates would hold it, after each message."""
    grids, markers, stamps = [], [], []
    with AnyReader([__import__('pathlib').Path(path)]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        cur = None
        for conn, t_ns, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp if conn.msgtype != 'visualization_msgs/msg/MarkerArray' \
                else msg.markers[0].header.stamp
            assert t_ns == stamp.sec * 10**9 + stamp.nanosec   # log time = header stamp
            if conn.msgtype == 'nav_msgs/msg/OccupancyGrid':
                assert (msg.info.width, msg.info.height) == (GRID.width, GRID.height)
                assert msg.info.resolution == pytest.approx(GRID.resolution)
                assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-1.0, -3.0)
                assert msg.header.frame_id == 'map'
                cur = msg.data.reshape(GRID.shape).copy()
                grids.append(cur.copy())
                stamps.append(t_ns)
            elif conn.msgtype == 'map_msgs/msg/OccupancyGridUpdate':
                cur[msg.y:msg.y + msg.height, msg.x:msg.x + msg.width] = \
                    msg.data.reshape(msg.height, msg.width)
                grids.append(cur.copy())
                stamps.append(t_ns)
            else:
                markers.append(msg)
    return types, grids, markers, stamps


@pytest.mark.parametrize('full_every', [1, 3])
def test_bag_reads_back_equal(tmp_path, full_every):
    path = str(tmp_path / 'social.mcap')
    frames = _frames(6)
    sink = _write(path, frames, full_every)
    assert sorted(os.listdir(tmp_path)) == ['social.mcap']
    types, grids, markers, stamps = _replay(path)
    assert types == {'/social_costmap': 'nav_msgs/msg/OccupancyGrid',
                     '/social_costmap_updates': 'map_msgs/msg/OccupancyGridUpdate',
                     '/social_costmap_people': 'visualization_msgs/msg/MarkerArray'}
    expect = [cost_to_occupancy(_cost(p)) for _, p in frames]
    # every frame's grid changes (the walker moves), so each frame gives one message
    assert len(grids) == 6
    for got, want in zip(grids, expect):
        assert np.array_equal(got, want)
    assert stamps == [int(round((T0 + t) * 1e9)) for t, _ in frames]
    assert sink.sent['nav_msgs/msg/OccupancyGrid'] == len(range(0, 6, full_every))
    # markers: frame 3 deletes person 2's three markers (no skeleton given)
    assert len(markers) == 6
    f0 = {(mk.ns, mk.id, mk.action) for mk in markers[0].markers}
    assert f0 == {(ns, i, 0) for ns in ('person', 'heading', 'action') for i in (1, 2)}
    f3 = {(mk.ns, mk.id, mk.action) for mk in markers[3].markers}
    assert f3 == {(ns, 1, 0) for ns in ('person', 'heading', 'action')} | \
        {(ns, 2, 2) for ns in ('person', 'heading', 'action')}
    text = [mk.text for mk in markers[0].markers if mk.ns == 'action']
    assert text == ['pickup 0.70', 'unknown']


def test_bag_layout_for_ros2_bag_play(tmp_path):
    """The folder form (Humble's ros2 bag play): metadata.yaml + x_0.mcap, and the
    MCAP records rosbag2 writes (profile, ros2msg schemas, cdr channels, QoS, metadata)."""
    from mcap.reader import make_reader
    path = str(tmp_path / 'run1')
    _write(path, _frames(3), full_every=10)
    assert sorted(os.listdir(path)) == ['metadata.yaml', 'run1_0.mcap']
    with Reader(path) as r:   # rosbags parses metadata.yaml here
        assert r.message_count == 6
        counts = {c.topic: c.msgcount for c in r.connections}
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in r.connections}
    assert counts == {'/social_costmap': 1, '/social_costmap_updates': 2,
                      '/social_costmap_people': 3}
    assert qos['/social_costmap'].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/social_costmap'].depth == 1
    assert qos['/social_costmap_people'].durability.name == 'VOLATILE'
    with open(os.path.join(path, 'run1_0.mcap'), 'rb') as f:
        rd = make_reader(f)
        header = rd.get_header()
        summary = rd.get_summary()
        meta = {m.name: m.metadata for m in rd.iter_metadata()}
    assert header.profile == 'ros2'
    assert {s.name: s.encoding for s in summary.schemas.values()} == {
        'nav_msgs/msg/OccupancyGrid': 'ros2msg', 'map_msgs/msg/OccupancyGridUpdate': 'ros2msg',
        'visualization_msgs/msg/MarkerArray': 'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert 'message_count: 6' in meta['rosbag2']['serialized_metadata']


def test_bag_decodes_with_mcap_ros2(tmp_path):
    """A second independent reader: mcap-ros2-support's decoder, from the schema text."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    path = str(tmp_path / 'b.mcap')
    frames = _frames(2)
    _write(path, frames, full_every=1)
    with open(path, 'rb') as f:
        got = [(ch.topic, msg) for _, ch, _, msg in
               make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    grids = [m for t, m in got if t == '/social_costmap']
    assert len(grids) == 2
    want = cost_to_occupancy(_cost(frames[1][1])).reshape(-1)
    assert np.array_equal(np.frombuffer(bytes(np.asarray(grids[1].data, np.int8)), np.int8),
                          want)
    arrows = [mk for t, m in got if t == '/social_costmap_people' for mk in m.markers
              if mk.ns == 'heading']
    assert arrows and arrows[0].scale.x == pytest.approx(0.3 + 0.5 * 0.8)


def test_sink_update_from_events_with_skeletons(tmp_path):
    cam = GroundCamera.from_intrinsics(600.0, 600.0, 320.0, 240.0, 2.0, math.radians(25))
    path = str(tmp_path / 'ev.mcap')
    with Ros2Sink(GRID, cam, bag=path, every=2, stamp_origin=0.0) as s:
        for f in range(5):
            u, v = cam.ground_to_image((2.0 + 0.1 * f, 0.0))
            kp = np.zeros((17, 2))
            kp[:, 0], kp[:, 1] = u, v - np.linspace(150, 0, 17)   # head high, ankles at v
            kp[15], kp[16] = (u - 5, v), (u + 5, v)                # both ankles on the floor
            sc = np.full(17, 0.9)
            sc[0] = 0.1                                           # nose unsure: its bones drop
            ev = {'frame': f, 'time': f / 10, 'tracks': [
                {'id': 4, 'bbox': [u - 20, v - 150, u + 20, v], 'keypoints': kp.tolist(),
                 'scores': sc.tolist(), 'action': 'jump', 'action_prob': 0.95}]}
            cost = s.update(ev)
            assert (cost is not None) == (f % 2 == 0)
        p = s.people[0]
    assert p.x == pytest.approx(2.4, abs=1e-6) and p.speed == pytest.approx(1.0, rel=1e-6)
    assert np.isnan(p.skeleton[0]).all()
    # the ankles stand on the floor at the foot point, the head is above it
    assert p.skeleton[15, 2] == pytest.approx(0.0, abs=1e-9)
    assert p.skeleton[5, 2] > 0.5
    with AnyReader([__import__('pathlib').Path(path)]) as r:
        msgs = [(c.topic, r.deserialize(raw, c.msgtype)) for c, _, raw in r.messages()]
    skel = [mk for t, m in msgs if t.endswith('_people') for mk in m.markers
            if mk.ns == 'skeleton']
    assert len(skel) == 3                                       # frames 0, 2, 4
    assert len(skel[-1].points) == 2 * 17                       # 19 bones, 2 touch the nose
    assert min(pt.z for pt in skel[-1].points) == pytest.approx(0.0, abs=1e-9)


def test_bag_errors(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(InputError, match='must not exist yet'):
        BagWriter(str(tmp_path / 'exists'))
    with pytest.raises(InputError, match='compression must be one of'):
        BagWriter(str(tmp_path / 'a.mcap'), compression='bz2')
    w = BagWriter(str(tmp_path / 'b.mcap'))
    with pytest.raises(InputError, match='was not declared'):
        w.write('/nope', b'')
    w.close()
    w.close()
    with pytest.raises(InputError, match='expected a bag path, publish=True, or both'):
        Ros2Sink(GRID)
    with pytest.raises(InputError, match=r'DDS domain id must be 0\.\.232'):   # after the bag
        Ros2Sink(GRID, bag=str(tmp_path / 'c.mcap'), publish=True, domain_id=999, loopback=True)
    with pytest.raises(RuntimeError):
        with BagWriter(str(tmp_path / 'd.mcap')) as w:
            w.add_topic('/x', 'nav_msgs/msg/OccupancyGrid')
            raise RuntimeError('the recording loop failed')
    assert sorted(os.listdir(tmp_path)) == ['b.mcap', 'exists']   # no c, no d, no temporaries


def _tmp_names(d):
    return [n for n in os.listdir(d) if n.startswith('.tmp-')]


@pytest.mark.parametrize('fail_in', ['init', 'start'])
@pytest.mark.parametrize('name', ['x.mcap', 'folder'])
def test_bag_constructor_failure_leaves_no_temporary(tmp_path, monkeypatch, fail_in, name):
    import mcap.writer

    class Broken(mcap.writer.Writer):
        def __init__(self, *args, **kwargs):
            if fail_in == 'init':
                raise RuntimeError('mcap writer failed')
            super().__init__(*args, **kwargs)

        def start(self, *args, **kwargs):
            raise RuntimeError('mcap writer failed')

    monkeypatch.setattr(mcap.writer, 'Writer', Broken)   # what bag.py imports
    with pytest.raises(RuntimeError, match='mcap writer failed'):
        BagWriter(str(tmp_path / name))
    with pytest.raises(RuntimeError, match='mcap writer failed'):   # through its owner too
        Ros2Sink(GRID, bag=str(tmp_path / name))
    assert _tmp_names(tmp_path) == []
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('step', ['replace', 'atomic_write_text', 'rename'])
def test_bag_folder_close_failure_leaves_no_temporary(tmp_path, monkeypatch, step):
    import lowlight_mm.social.bag as bag_mod

    w = BagWriter(str(tmp_path / 'rec'))
    w.add_topic('/x', 'nav_msgs/msg/OccupancyGrid')

    def broken(*args, **kwargs):
        raise OSError(f'{step} failed')

    if step == 'atomic_write_text':
        monkeypatch.setattr(bag_mod, 'atomic_write_text', broken)
    else:
        monkeypatch.setattr(bag_mod.os, step, broken)
    with pytest.raises(OSError, match=f'{step} failed'):
        w.close()
    monkeypatch.undo()
    assert _tmp_names(tmp_path) == []
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('how', ['abort', 'close'])
@pytest.mark.parametrize('name', ['x.mcap', 'folder'])
def test_bag_removes_the_temporary_when_the_flush_fails(tmp_path, how, name):
    w = BagWriter(str(tmp_path / name))
    w.add_topic('/x', 'nav_msgs/msg/OccupancyGrid')

    class Full:
        def __init__(self, f):
            self.f = f

        def close(self):
            self.f.close()
            raise OSError('No space left on device')

    w._f = Full(w._f)
    with pytest.raises(OSError, match='No space left'):
        getattr(w, how)()
    assert _tmp_names(tmp_path) == []
    assert os.listdir(tmp_path) == []
