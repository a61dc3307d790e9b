"""Benchmark: the costmap as ROS 2 messages: serialise, publish on loopback DDS, record MCAP.

Figures (one line each, ``name: ours X unit, peer Y unit, ratio Z``):

* ``ros2_grid_400x400_serialise``: a 20 m x 20 m costmap at 5 cm (400 x 400
  cells, 3 people) -> ``nav_msgs/OccupancyGrid`` CDR bytes: ours
  (:func:`occupancy_grid` + :func:`ros2_msgs.serialize`); peer: the same
  message built as a rosbags object and serialised by rosbags'
  ``serialize_cdr``. Bytes checked equal first.
* ``ros2_grid_400x400_serialise_publish``: the same plus the DDS write to one
  matched subscriber (a second process) on loopback; peer: rosbags' bytes
  through the same write. Goal: ours <= 2 ms.
* ``ros2_10hz_loopback``: the stream's costmap (3 people walking, the layer
  recomputed every frame) sent by :class:`Ros2Sink` at 10 Hz for
  ``--duration`` s (default 60): full grid every 10th map, the changed
  window between, the people's markers every map. A subscriber process
  counts what arrives. Goal: sustained 10 Hz, none lost; peer: the goal.
* ``mcap_write_400x400``: :class:`BagWriter` writing ``--bag-maps`` maps
  (grid + markers each, CDR ready) to a ``.mcap``, in MB of CDR per second;
  peer: rosbags' rosbag2 Writer (MCAP storage) on the same bytes. Both
  uncompressed; ours with zstd (rosbag2's MCAP default) in brackets.

All DDS traffic stays on 127.0.0.1 (:func:`loopback_config`: multicast off,
peers at 127.0.0.1), in domain ``--domain``.

Protocol (``benchmarks/protocol.py``): one warm-up call each, then
``--rounds`` interleaved rounds; the median over all rounds with its
min-max. The 10 Hz run is one run of ``--duration`` s.

Usage::

    python benchmarks/bench_ros2.py
    python benchmarks/bench_ros2.py --duration 5 --rounds 50 --bag-maps 20   # quick
"""
import argparse
import math
import os
import os.path as osp
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
import uuid

import numpy as np

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
sys.path.insert(0, ROOT)
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

from lowlight_mm.social.dds import loopback_config  # noqa: E402

os.environ['CYCLONEDDS_URI'] = loopback_config()  # before any participant exists

from protocol import interleaved, load_average  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from lowlight_mm.social import ros2_msgs  # noqa: E402
from lowlight_mm.social.bag import BagWriter  # noqa: E402
from lowlight_mm.social.costmap import GridSpec, Person, SocialCostmap  # noqa: E402
from lowlight_mm.social.nav2 import cost_to_occupancy  # noqa: E402
from lowlight_mm.social.ros2 import (GRID_TYPE, MARKERS_TYPE, UPDATE_TYPE, Ros2Sink,  # noqa
                                     TrackedPerson, occupancy_grid, people_markers)

GRID = GridSpec(0.05, -10.0, -10.0, 400, 400)
LAYER = SocialCostmap(speed_threshold=0.1)
TS = get_typestore(Stores.ROS2_HUMBLE)


def people_at(t):
    """Three people: two walking (1.2 and 0.6 m/s), one standing; tracks 1..3."""
    out = []
    for pid, (x0, y0, vx, vy, action) in enumerate(
            [(-8.0, -2.0, 1.2, 0.0, 'pickup'), (3.0, 6.0, 0.0, -0.6, None),
             (0.0, 0.0, 0.0, 0.0, 'drink')], start=1):
        x, y = x0 + vx * (t % 12.0), y0 + vy * (t % 12.0)
        speed = math.hypot(vx, vy)
        out.append(TrackedPerson(pid, x, y, math.atan2(vy, vx) if speed else 0.0, speed,
                                 action, 0.8 if action else None))
    return out


def cost_of(people):
    return LAYER([Person(p.x, p.y, p.heading, p.speed, p.action, p.prob) for p in people], GRID)


def rosbags_grid(cost, stamp):
    """The peer's message: rosbags classes, the same fields as ours."""
    T = TS.types
    t = T['builtin_interfaces/msg/Time'](sec=stamp.sec, nanosec=stamp.nanosec)
    pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=GRID.origin_x, y=GRID.origin_y, z=0.0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
    info = T['nav_msgs/msg/MapMetaData'](map_load_time=t, resolution=GRID.resolution,
                                         width=GRID.width, height=GRID.height, origin=pose)
    return T['nav_msgs/msg/OccupancyGrid'](
        header=T['std_msgs/msg/Header'](stamp=t, frame_id='map'), info=info,
        data=cost_to_occupancy(cost).reshape(-1))


def listener(topic, domain, count, timeout, out):
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(), OMP_NUM_THREADS='1')
    return subprocess.Popen(
        [sys.executable, '-m', 'lowlight_mm.social.listen', topic, '--domain', str(domain),
         '--loopback', '--count', str(count), '--timeout', str(timeout), '--out', out],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def ms(t):
    return t.fmt(1e3, 'ms', '.3g')


def bench_serialise_publish(args, tmp):
    cost = cost_of(people_at(0.0))
    stamp = ros2_msgs.Time(1_700_000_000, 5)
    ours_bytes = ros2_msgs.serialize(occupancy_grid(cost, GRID, stamp))
    peer_bytes = bytes(TS.serialize_cdr(rosbags_grid(cost, stamp), GRID_TYPE))
    assert ours_bytes == peer_bytes, 'ours and rosbags disagree'
    r = interleaved({
        'ours': lambda: ros2_msgs.serialize(occupancy_grid(cost, GRID, stamp)),
        'peer': lambda: TS.serialize_cdr(rosbags_grid(cost, stamp), GRID_TYPE)}, args.rounds)
    print(f'ros2_grid_400x400_serialise: ours {ms(r["ours"])}, peer (rosbags serialize_cdr) '
          f'{ms(r["peer"])}, ratio {r["peer"].median / r["ours"].median:.2f}x '
          f'[{len(ours_bytes)} B]', flush=True)

    topic = f'/bench_grid_{os.getpid()}_{uuid.uuid4().hex[:6]}'
    n_msgs = 2 * (args.rounds + 1)
    proc = listener(topic, args.domain, n_msgs, 60 + args.rounds, osp.join(tmp, 'rx1.pkl'))
    sink = Ros2Sink(GRID, publish=True, domain_id=args.domain, topic=topic, loopback=True)
    pub = sink.publisher
    try:
        if not pub.wait_for_subscribers(1, timeout_s=30):
            raise SystemExit('bench_ros2: the subscriber process did not match in 30 s')
        r = interleaved({
            'ours': lambda: pub.write(topic, ros2_msgs.serialize(
                occupancy_grid(cost, GRID, stamp))),
            'peer': lambda: pub.write(topic, bytes(TS.serialize_cdr(
                rosbags_grid(cost, stamp), GRID_TYPE)))}, args.rounds)
        out, _ = proc.communicate(timeout=120)
    finally:
        sink.close()
        if proc.poll() is None:
            proc.kill()
    goal = 'met' if r['ours'].median <= 2e-3 else 'not met'
    print(f'ros2_grid_400x400_serialise_publish: ours {ms(r["ours"])} (goal <= 2 ms: {goal}), '
          f'peer (rosbags serialize_cdr + the same write) {ms(r["peer"])}, ratio '
          f'{r["peer"].median / r["ours"].median:.2f}x [subscriber got {out.strip()}; '
          f'sent {n_msgs}]', flush=True)


def bench_10hz(args, tmp):
    topic = f'/bench_10hz_{os.getpid()}_{uuid.uuid4().hex[:6]}'
    n = int(round(args.duration * 10))
    # what the sink sends: grids on maps 0, 10, ...; an update on the others
    # (every map changes: people walk); a marker array on every map
    expect = n + n
    proc = listener(topic, args.domain, expect, args.duration + 60, osp.join(tmp, 'rx2.pkl'))
    work = []
    with Ros2Sink(GRID, publish=True, domain_id=args.domain, topic=topic, loopback=True,
                  full_every=10) as sink:
        if not sink.publisher.wait_for_subscribers(1, timeout_s=30):
            raise SystemExit('bench_ros2: the subscriber process did not match in 30 s')
        t_start = time.monotonic()
        late = 0
        for k in range(n):
            due = t_start + k / 10.0
            now = time.monotonic()
            if now < due:
                time.sleep(due - now)
            elif now - due > 0.1:
                late += 1
            t0 = time.perf_counter()
            people = people_at(k / 10.0)
            sink.write(cost_of(people), people, k / 10.0)
            work.append(time.perf_counter() - t0)
        elapsed = time.monotonic() - t_start
        sent = dict(sink.sent)
        out, err = proc.communicate(timeout=args.duration + 90)
    got = pickle.load(open(osp.join(tmp, 'rx2.pkl'), 'rb'))['samples']
    recv = {t: sum(1 for name, _ in got if name == sink.topics[t]) for t in sink.topics}
    lost = {t: sent[t] - recv[t] for t in sent}
    rate = (n - 1) / elapsed if n > 1 else float('nan')
    work = np.array(work)
    print(f'ros2_10hz_loopback_{args.duration:g}s: ours {rate:.2f} Hz over {elapsed:.1f} s, '
          f'{sum(recv.values())}/{sum(sent.values())} messages received, '
          f'{sum(lost.values())} lost, peer (goal) 10 Hz 0 lost, ratio {rate / 10:.3f} '
          f'[grids {recv[GRID_TYPE]}/{sent[GRID_TYPE]}, updates '
          f'{recv[UPDATE_TYPE]}/{sent[UPDATE_TYPE]}, markers '
          f'{recv[MARKERS_TYPE]}/{sent[MARKERS_TYPE]}; costmap + messages + write per map '
          f'{np.median(work) * 1e3:.2f} ms median, {work.max() * 1e3:.1f} ms max; '
          f'{late} maps > 100 ms late]', flush=True)
    goal = 'met' if sum(lost.values()) == 0 and late == 0 and rate >= 9.95 else 'not met'
    print(f'# 10 Hz goal (sustained, none lost): {goal}', flush=True)


def bench_mcap(args, tmp):
    maps = []
    for k in range(args.bag_maps):
        people = people_at(k / 10.0)
        stamp = ros2_msgs.Time(1_700_000_000 + k // 10, (k % 10) * 100_000_000)
        grid = ros2_msgs.serialize(occupancy_grid(cost_of(people), GRID, stamp))
        marks = ros2_msgs.serialize(people_markers(people, stamp)[0])
        maps.append((stamp.sec * 10**9 + stamp.nanosec, grid, marks))
    total = sum(len(g) + len(m) for _, g, m in maps)
    counter = iter(range(10**9))

    def ours(compression):
        path = osp.join(tmp, f'ours_{next(counter)}.mcap')
        w = BagWriter(path, compression=compression)
        w.add_topic('/social_costmap', GRID_TYPE)
        w.add_topic('/social_costmap_people', MARKERS_TYPE)
        for t, g, m in maps:
            w.write('/social_costmap', g, t)
            w.write('/social_costmap_people', m, t)
        w.close()
        size = os.path.getsize(path)
        os.remove(path)
        return size

    def peer():
        path = osp.join(tmp, f'peer_{next(counter)}')
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            cg = w.add_connection('/social_costmap', GRID_TYPE, typestore=TS)
            cm = w.add_connection('/social_costmap_people', MARKERS_TYPE, typestore=TS)
            for t, g, m in maps:
                w.write(cg, t, g)
                w.write(cm, t, m)
        size = sum(os.path.getsize(osp.join(path, f)) for f in os.listdir(path))
        shutil.rmtree(path)
        return size

    r = interleaved({'ours': lambda: ours('none'), 'zstd': lambda: ours('zstd'), 'peer': peer},
                    max(3, args.rounds // 20))
    mbs = {k: total / 1e6 / np.array(v.times) for k, v in r.items()}

    def fmt(k):
        return (f'{np.median(mbs[k]):.0f} MB/s (min-max {mbs[k].min():.0f}-'
                f'{mbs[k].max():.0f}, n={len(mbs[k])})')
    print(f'mcap_write_400x400: ours {fmt("ours")}, peer (rosbags rosbag2 Writer, MCAP) '
          f'{fmt("peer")}, ratio {np.median(mbs["ours"]) / np.median(mbs["peer"]):.2f}x '
          f'[{args.bag_maps} maps, {total / 1e6:.1f} MB CDR, files {r["ours"].result / 1e6:.1f} '
          f'and {r["peer"].result / 1e6:.1f} MB; ours zstd {fmt("zstd")}, file '
          f'{r["zstd"].result / 1e6:.2f} MB]', flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=200, help='timed rounds per contender')
    ap.add_argument('--duration', type=float, default=60.0, help='seconds of the 10 Hz run')
    ap.add_argument('--bag-maps', type=int, default=100, help='maps per MCAP write')
    ap.add_argument('--domain', type=int, default=150 + os.getpid() % 80,
                    help='DDS domain id (loopback only)')
    ap.add_argument('--skip-10hz', action='store_true')
    args = ap.parse_args(argv)
    print(f'# {GRID.width}x{GRID.height} grid at {GRID.resolution} m, 3 people; rounds '
          f'{args.rounds} after 1 warm-up; 10 Hz run {args.duration:g} s; MCAP {args.bag_maps} '
          f'maps; DDS domain {args.domain}, loopback only; {load_average()}', flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_ros2_')
    try:
        bench_serialise_publish(args, tmp)
        bench_mcap(args, tmp)
        if not args.skip_10hz:
            bench_10hz(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f'# {load_average()}')


if __name__ == '__main__':
    main()
