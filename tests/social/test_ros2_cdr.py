"""Our ROS 2 CDR bytes against hand-worked bytes and against rosbags, an independent codec."""
import math
import re
import struct
import subprocess
import sys
import os.path as osp

import numpy as np
import pytest

from helpers import ROS2_MSGS_NOT_IN_ROSBAGS, ros2_typestore
from lowlight_mm.social import ros2_msgs as m
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap
from lowlight_mm.social.nav2 import cost_to_occupancy
from lowlight_mm.social.ros2 import (COCO_BONES, TrackedPerson, grid_update, occupancy_grid,
                                     people_markers)
from lowlight_mm.utils.cli import InputError

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))

# map_msgs and people_msgs are not in rosbags' stores: helpers registers their upstream
# definitions.
MAP_MSGS_UPDATE = ROS2_MSGS_NOT_IN_ROSBAGS['map_msgs/msg/OccupancyGridUpdate']
TS = ros2_typestore()


def to_rosbags(msg):
    """Our message -> the rosbags class of that type, field by field (rosbags' own field list)."""
    t = msg.__msgtype__
    cls = TS.types[t]
    kw = {}
    for name, (kind, spec) in TS.fielddefs[t][1]:
        v = getattr(msg, name)
        if kind.name in ('SEQUENCE', 'ARRAY') and spec[0][0].name == 'BASE':
            base = spec[0][1][0]
            v = list(v) if base == 'string' else np.asarray(v, dtype=base)
        elif kind.name in ('SEQUENCE', 'ARRAY'):
            v = [to_rosbags(x) for x in v]
        elif kind.name == 'NAME':
            v = to_rosbags(v)
        kw[name] = v
    return cls(**kw)


def rosbags_cdr(msg):
    return bytes(TS.serialize_cdr(to_rosbags(msg), msg.__msgtype__))


def test_grid_bytes_by_hand():
    g = m.OccupancyGrid(
        header=m.Header(m.Time(5, 6), 'map'),
        info=m.MapMetaData(m.Time(5, 6), 0.05, 3, 2, m.Pose(m.Point(-1.5, 2.25, 0.0))),
        data=np.array([0, 100, -1, 1, 98, 99], np.int8))
    expect = (b'\x00\x01\x00\x00'                      # CDR little-endian, options 0
              + struct.pack('<iI', 5, 6)               # stamp
              + struct.pack('<I', 4) + b'map\x00'      # frame_id: length with the NUL
              + struct.pack('<iI', 5, 6)               # map_load_time (offset 16)
              + struct.pack('<fII', 0.05, 3, 2)        # resolution, width, height: offset 36
              + b'\x00' * 4                            # float64 aligned to 8
              + struct.pack('<7d', -1.5, 2.25, 0, 0, 0, 0, 1)
              + struct.pack('<I', 6) + bytes([0, 100, 255, 1, 98, 99]))
    assert m.serialize(g) == expect


@pytest.mark.parametrize('typename', sorted(m.MSG))
def test_default_message_equals_rosbags(typename):
    msg = m.MSG[typename]()
    assert m.serialize(msg) == rosbags_cdr(msg)


def _marker(rng, k):
    return m.Marker(
        header=m.Header(m.Time(int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))),
                        'map' * k), ns='heading', id=-k, type=m.Marker.ARROW,
        action=m.Marker.ADD,
        pose=m.Pose(m.Point(*rng.normal(size=3)), m.Quaternion(*rng.normal(size=4))),
        scale=m.Vector3(*rng.uniform(size=3)), color=m.ColorRGBA(*rng.uniform(size=4)),
        lifetime=m.Duration(-1, 7), frame_locked=bool(k % 2),
        points=[m.Point(*rng.normal(size=3)) for _ in range(k)],
        colors=[m.ColorRGBA(*rng.uniform(size=4)) for _ in range(k // 2)],
        texture_resource='tex', texture=m.CompressedImage(format='png', data=[1, 2, 3]),
        uv_coordinates=[m.UVCoordinate(0.5, 0.25)] * (k % 3),
        text=f'stand up {0.87:.2f} — ü', mesh_resource='',
        mesh_file=m.MeshFile('a.dae', [9] * k),
        mesh_use_embedded_materials=True)


def test_populated_messages_equal_rosbags():
    rng = np.random.default_rng(0)
    msgs = [m.Time(1, 2), m.Duration(-3, 4), m.Header(m.Time(7, 8), 'base_link'),
            m.ColorRGBA(0.1, 0.2, 0.3, 0.4), m.Point(1.5, -2.5, 3.5),
            m.Quaternion(0.1, 0.2, 0.3, 0.9), m.Vector3(1, 2, 3),
            m.Pose(m.Point(1, 2, 3), m.Quaternion(0, 0, 1, 0)),
            m.MapMetaData(m.Time(1, 1), 0.1, 7, 9, m.Pose(m.Point(-3, 4, 0))),
            m.OccupancyGridUpdate(m.Header(m.Time(3, 4), 'odom'), -2, 5, 3, 1, [1, -1, 100]),
            m.CompressedImage(m.Header(frame_id='cam'), 'jpeg', np.arange(7, dtype=np.uint8)),
            m.UVCoordinate(0.3, 0.7), m.MeshFile('x', [1, 2])]
    msgs += [_marker(rng, k) for k in range(5)]
    msgs.append(m.MarkerArray(markers=[_marker(rng, k) for k in range(7)]))
    for msg in msgs:
        assert m.serialize(msg) == rosbags_cdr(msg), msg.__msgtype__


@pytest.mark.parametrize('shape', [(0, 0), (1, 1), (3, 5), (2000, 1500)])
def test_grids_equal_rosbags_empty_to_large(shape):
    rng = np.random.default_rng(1)
    data = rng.integers(-1, 101, size=shape[0] * shape[1]).astype(np.int8)
    g = m.OccupancyGrid(header=m.Header(m.Time(1, 2), 'map'),
                        info=m.MapMetaData(m.Time(1, 2), 0.05, shape[1], shape[0],
                                           m.Pose(m.Point(-1.0, -2.0, 0.0))),
                        data=data)
    ours = m.serialize(g)
    assert ours == rosbags_cdr(g)
    back = TS.deserialize_cdr(ours, 'nav_msgs/msg/OccupancyGrid')
    assert np.array_equal(back.data, data) and back.info.width == shape[1]


def test_msgdef_equals_rosbags_generator():
    for t in m.MSG:
        ours = m.msgdef(t)
        if t.startswith('map_msgs'):
            assert ours.startswith(MAP_MSGS_UPDATE)
            continue
        # rosbags writes no field defaults (ROS 2's Quaternion has w 1)
        ours = re.sub(r'^(float64 [xyzw]) [01]$', r'\1', ours, flags=re.M)
        assert ours == TS.generate_msgdef(t, ros_version=2)[0], t


def test_dds_type_names_and_stamps():
    assert m.dds_type_name('nav_msgs/msg/OccupancyGrid') == 'nav_msgs::msg::dds_::OccupancyGrid_'
    assert m.stamp_from_seconds(12.000000001) == m.Time(12, 1)
    assert m.stamp_from_seconds(1.5) == m.Time(1, 500_000_000)
    with pytest.raises(InputError, match='ROS time must be >= 0 s'):
        m.stamp_from_seconds(-0.5)


def test_serialize_errors():
    with pytest.raises(InputError, match='expected a message of one of'):
        m.serialize(object())
    with pytest.raises(InputError, match='is not a valid uint32'):
        m.serialize(m.Time(0, -1))
    with pytest.raises(InputError, match='OccupancyGrid.data holds values that are not int8'):
        m.serialize(m.OccupancyGrid(data=[0, 100, 128]))


GRID = GridSpec(0.1, -2.0, 1.0, 30, 20)


def test_occupancy_grid_from_the_costmap():
    cost = SocialCostmap()([Person(0.0, 2.0, action='jump', prob=0.9)], GRID)
    cost[0, 0] = 255
    g = occupancy_grid(cost, GRID, stamp=3.25, frame_id='odom')
    back = TS.deserialize_cdr(m.serialize(g), 'nav_msgs/msg/OccupancyGrid')
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (3, 250_000_000)
    assert back.header.frame_id == 'odom'
    assert (back.info.width, back.info.height) == (30, 20)
    assert back.info.resolution == pytest.approx(0.1)
    assert (back.info.origin.position.x, back.info.origin.position.y) == (-2.0, 1.0)
    assert back.info.origin.orientation.w == 1.0
    occ = back.data.reshape(20, 30)
    assert np.array_equal(occ, cost_to_occupancy(cost))
    assert occ[0, 0] == -1 and occ.max() == 100       # unknown, and the lethal core
    # row 0 is the lowest y: the person at y = 2.0 sits on row (2.0 - 1.0) / 0.1 = 10
    assert occ[10, 20] == 100
    with pytest.raises(InputError, match='does not match the grid'):
        occupancy_grid(cost[1:], GRID)


def _apply_update(grid, upd):
    """nav2 StaticLayer::incomingUpdate, cell by cell."""
    out = grid.copy()
    di = 0
    for y in range(upd.y, upd.y + upd.height):
        for x in range(upd.x, upd.x + upd.width):
            out[y, x] = upd.data[di]
            di += 1
    return out


def test_grid_update_window():
    rng = np.random.default_rng(2)
    prev = rng.integers(-1, 101, size=(20, 30)).astype(np.int8)
    cur = prev.copy()
    cur[4, 7] = 55 if prev[4, 7] != 55 else 56
    cur[11, 2] = -1 if prev[11, 2] != -1 else 0
    upd = grid_update(prev, cur, stamp=1.0, frame_id='map')
    assert (upd.x, upd.y, upd.width, upd.height) == (2, 4, 6, 8)
    assert np.array_equal(_apply_update(prev, upd), cur)
    back = TS.deserialize_cdr(m.serialize(upd), 'map_msgs/msg/OccupancyGridUpdate')
    assert (back.x, back.y, back.width, back.height) == (2, 4, 6, 8)
    assert np.array_equal(back.data, upd.data)
    assert grid_update(prev, prev.copy()) is None
    with pytest.raises(InputError, match='send a full grid instead'):
        grid_update(prev, cur[:, 1:])


def test_people_markers_and_deletes():
    skel = np.full((17, 3), np.nan)
    skel[[5, 6, 7]] = [[1, 0, 1.4], [1, 0.4, 1.4], [1, -0.1, 1.1]]  # bones 5-6 and 5-7 known
    people = [TrackedPerson(3, 1.0, 2.0, math.pi / 2, 1.0, 'jump', 0.876, skel),
              TrackedPerson(8, -1.0, 0.5)]
    arr, shown = people_markers(people, stamp=2.0, frame_id='map')
    by = {(mk.ns, mk.id): mk for mk in arr.markers}
    assert set(by) == shown == {('person', 3), ('heading', 3), ('action', 3), ('skeleton', 3),
                                ('person', 8), ('heading', 8), ('action', 8)}
    assert by[('action', 3)].text == 'jump 0.88' and by[('action', 8)].text == 'unknown'
    arrow = by[('heading', 3)]
    assert arrow.type == m.Marker.ARROW and arrow.scale.x == pytest.approx(0.8)
    assert (arrow.pose.orientation.z, arrow.pose.orientation.w) == \
        pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    lines = by[('skeleton', 3)]
    assert lines.type == m.Marker.LINE_LIST
    assert [(p.x, p.y, p.z) for p in lines.points] == [(1, 0, 1.4), (1, 0.4, 1.4),
                                                       (1, 0, 1.4), (1, -0.1, 1.1)]
    assert m.serialize(arr) == rosbags_cdr(arr)
    # person 3 leaves, person 8 loses nothing: 3's four markers are deleted
    arr2, shown2 = people_markers([people[1]], stamp=2.1, previous=shown)
    deletes = {(mk.ns, mk.id) for mk in arr2.markers if mk.action == m.Marker.DELETE}
    assert deletes == {('person', 3), ('heading', 3), ('action', 3), ('skeleton', 3)}
    assert shown2 == {('person', 8), ('heading', 8), ('action', 8)}


def test_coco_bones_are_the_toy_worlds_skeleton():
    from lowlight_mm.datasets.toy import COCO_SKELETON
    assert [tuple(b) for b in COCO_BONES] == [(a - 1, b - 1) for a, b in COCO_SKELETON]


def test_idl_types_decode_our_bytes():
    g = m.OccupancyGrid(header=m.Header(m.Time(9, 10), 'map'),
                        info=m.MapMetaData(m.Time(9, 10), 0.05, 2, 2, m.Pose(m.Point(1, 2, 0))),
                        data=np.array([0, -1, 100, 7], np.int8))
    idl = m.idl_type('nav_msgs/msg/OccupancyGrid')
    back = idl.deserialize(m.serialize(g))   # Cyclone DDS's own CDR reader
    assert list(back.data) == [0, -1, 100, 7]
    assert back.info.origin.position.y == 2.0 and back.header.frame_id == 'map'
    assert idl.__idl_typename__.replace('.', '::') == 'nav_msgs::msg::dds_::OccupancyGrid_'


def test_social_import_pulls_no_optional_package():
    code = ('import sys, lowlight_mm.social; print(sorted(m for m in sys.modules if '
            "m.split('.')[0] in ('cyclonedds', 'mcap', 'mcap_ros2', 'rosbags')))")
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == '[]', out.stdout + out.stderr


def test_missing_optional_packages_are_named(monkeypatch, tmp_path):
    from lowlight_mm.social.bag import BagWriter
    from lowlight_mm.social.dds import DdsPublisher
    monkeypatch.setitem(sys.modules, 'mcap', None)
    monkeypatch.setitem(sys.modules, 'mcap.writer', None)
    with pytest.raises(InputError, match=r'^rosbag2 recording needs the mcap package'):
        BagWriter(str(tmp_path / 'a.mcap'))
    monkeypatch.setitem(sys.modules, 'cyclonedds', None)
    monkeypatch.setitem(sys.modules, 'cyclonedds.core', None)
    with pytest.raises(InputError, match=r'^live ROS 2 publishing needs the cyclonedds package'):
        DdsPublisher({'nav_msgs/msg/OccupancyGrid': '/x'}, loopback=True)
