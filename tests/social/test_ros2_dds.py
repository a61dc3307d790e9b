"""Live DDS publishing on the loopback interface only, received by a separate Cyclone DDS process.

Every participant here is configured loopback-only (``CYCLONEDDS_URI`` set to
:func:`loopback_config`, by tests/conftest.py for this process and here for the
subscriber's, and ``loopback=True``): no multicast, peers at 127.0.0.1, nothing leaves the
machine. Receive loops are bounded in count and time.
"""
import os
import pickle
import subprocess
import sys
import time
import uuid
import os.path as osp

import numpy as np
import pytest

from helpers import ros2_typestore
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap
from lowlight_mm.social.dds import DdsPublisher, loopback_config, with_padding
from lowlight_mm.social.nav2 import cost_to_occupancy
from lowlight_mm.social.ros2 import Ros2Sink, TrackedPerson
from lowlight_mm.utils.cli import InputError

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
GRID = GridSpec(0.1, -1.0, -3.0, 60, 40)
LAYER = SocialCostmap(speed_threshold=0.1)
# a domain id away from ROS's default 0 and from the usual small ones, per process
DOMAIN = 150 + os.getpid() % 80
TS = ros2_typestore()   # with map_msgs (tests/helpers.py)


def _listen(topic, count, timeout, out):
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(), OMP_NUM_THREADS='1')
    return subprocess.Popen(
        [sys.executable, '-m', 'lowlight_mm.social.listen', topic, '--domain', str(DOMAIN),
         '--loopback', '--count', str(count), '--timeout', str(timeout), '--out', out],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _people(k):
    return [TrackedPerson(1, 0.5 + 0.3 * k, -1.0, 0.0, 0.8, 'jump', 0.9)]


def _cost(people):
    return LAYER([Person(p.x, p.y, p.heading, p.speed, p.action, p.prob) for p in people], GRID)


def test_late_subscriber_gets_the_last_grid_then_every_message(tmp_path):
    topic = f'/lowlight_test_{os.getpid()}_{uuid.uuid4().hex[:6]}'
    out = str(tmp_path / 'rx.pkl')
    with Ros2Sink(GRID, publish=True, domain_id=DOMAIN, topic=topic, loopback=True,
                  full_every=2, stamp_origin=100.0) as sink:
        sink.write(_cost(_people(0)), _people(0), 0.0)    # full grid
        sink.write(_cost(_people(1)), _people(1), 0.1)    # update
        sink.write(_cost(_people(2)), _people(2), 0.2)    # full grid: the last one
        # joins late: gets grid 2 (transient local), then 2 updates + 1 grid + 3 markers
        proc = _listen(topic, 1 + 3 + 3, 15, out)
        assert sink.publisher.wait_for_subscribers(1, timeout_s=15), proc.communicate()
        for k in (3, 4, 5):
            time.sleep(0.02)
            sink.write(_cost(_people(k)), _people(k), 0.1 * k)
        stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    got = pickle.load(open(out, 'rb'))
    assert ('rt' + topic, 'nav_msgs::msg::dds_::OccupancyGrid_') in got['publications']
    assert ('rt' + topic + '_updates', 'map_msgs::msg::dds_::OccupancyGridUpdate_') in \
        got['publications']
    assert ('rt' + topic + '_people', 'visualization_msgs::msg::dds_::MarkerArray_') in \
        got['publications']
    samples = got['samples']
    assert len(samples) == 7, stdout
    assert all(len(raw) % 4 == 0 and raw[:2] == b'\x00\x01' for _, raw in samples)
    grid_msgs = [TS.deserialize_cdr(raw, 'nav_msgs/msg/OccupancyGrid')
                 for t, raw in samples if t == topic]
    updates = [TS.deserialize_cdr(raw, 'map_msgs/msg/OccupancyGridUpdate')
               for t, raw in samples if t == topic + '_updates']
    markers = [TS.deserialize_cdr(raw, 'visualization_msgs/msg/MarkerArray')
               for t, raw in samples if t == topic + '_people']
    assert (len(grid_msgs), len(updates), len(markers)) == (2, 2, 3)
    first = grid_msgs[0]
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (100, 200_000_000)
    assert (first.info.width, first.info.height) == (60, 40)
    assert first.info.resolution == pytest.approx(0.1)
    assert np.array_equal(first.data.reshape(GRID.shape), cost_to_occupancy(_cost(_people(2))))
    # StaticLayer's view: grid 2, update 3, grid 4, update 5
    cur = first.data.reshape(GRID.shape).copy()
    upd3 = updates[0]
    cur[upd3.y:upd3.y + upd3.height, upd3.x:upd3.x + upd3.width] = \
        upd3.data.reshape(upd3.height, upd3.width)
    assert np.array_equal(cur, cost_to_occupancy(_cost(_people(3))))
    assert np.array_equal(grid_msgs[1].data.reshape(GRID.shape),
                          cost_to_occupancy(_cost(_people(4))))
    assert [mk.markers[0].header.stamp.nanosec for mk in markers] == \
        [300_000_000, 400_000_000, 500_000_000]
    assert {mk.text for mk in markers[0].markers if mk.ns == 'action'} == {'jump 0.90'}


def test_loopback_config_and_errors():
    cfg = loopback_config()
    assert '<AllowMulticast>false</AllowMulticast>' in cfg
    assert '<NetworkInterface address="127.0.0.1"/>' in cfg
    assert '<Peers><Peer address="127.0.0.1"/></Peers>' in cfg
    with pytest.raises(InputError, match=r'domain id must be 0\.\.232'):
        DdsPublisher({'nav_msgs/msg/OccupancyGrid': '/x'}, domain_id=300, loopback=True)
    with pytest.raises(InputError, match='absolute name like /social_costmap'):
        DdsPublisher({'nav_msgs/msg/OccupancyGrid': 'x'}, domain_id=DOMAIN, loopback=True)
    # padding to 4 bytes: the count in the options' low bits (XTypes 7.6.3.1.2)
    assert with_padding(b'\x00\x01\x00\x00abcde') == b'\x00\x01\x00\x03abcde\x00\x00\x00'
    assert with_padding(b'\x00\x01\x00\x00abcd') == b'\x00\x01\x00\x00abcd'
