"""Benchmark: the ROS 2 social node live on loopback DDS: a 640x480 camera at 30 Hz in.

A camera process publishes ``sensor_msgs/msg/Image`` (rgb8, 640 x 480) at
``--fps`` Hz: rosbags' CDR of each frame, sent through its own Cyclone DDS
writer with its own IDL type (not the node's code), with the sensor-data QoS
a camera driver offers, each frame stamped with the wall clock just before
it is written. The node process (``apis.ros2_node.run_live`` with the
subscriber, the stream and the sink of ``tools/ros2/social_node.py``)
takes the newest frame each time, runs the zoo's models on it (the rendered
people's boxes, since the zoo has no detector; the toy FastPose-r18
128x96 and the toy ST-GCN) and publishes the costmap and People for every
frame it processes.

Figures (one line each):

* ``ros2_node_latency``: image stamp -> costmap sent (the wall clock when
  the sink has written the frame's grid and People), p50 and p95, against
  the processing time of one frame (subscriber hand-over to the sink's
  write: decode, pose, tracking, recognition, costmap, messages), p50.
  Goal: latency p50 <= 1.5 x processing p50. Both are measured in the same
  runs, on the same frames; the first ``--warmup-frames`` processed frames
  of each run (at most a quarter of them) are left out of both.
* ``ros2_node_frames``: frames the camera sent, the node received (best
  effort: the rest were lost on the wire), dropped (replaced by a newer
  frame before it was processed) and processed.
* ``ros2_node_memory``: peak RSS of the node process (``ru_maxrss``) over a
  run of ``--short`` and of ``--long`` camera frames, and the RSS growth
  from the end of the warm-up to the end of the run. Goal: the long run's
  peak within 10 % of the short run's.

Protocol: ``--rounds`` rounds; in each, one short and one long run, in an
order rotated from round to round, each in fresh processes; the figures are
medians over the runs with their min-max. All DDS traffic stays on
127.0.0.1 (:func:`loopback_config`), in domain ``--domain``. Timings on
this machine are shared with other jobs: the load average is printed.

Usage::

    python benchmarks/bench_ros2_node.py                        # 300 and 3000 frames, 2 rounds
    python benchmarks/bench_ros2_node.py --short 90 --long 300 --rounds 1   # quick
"""
import argparse
import json
import os
import os.path as osp
import resource
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = osp.abspath(osp.join(osp.dirname(__file__), '..'))
sys.path.insert(0, ROOT)
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

from lowlight_mm.social.dds import loopback_config  # noqa: E402

os.environ['CYCLONEDDS_URI'] = loopback_config()  # before any participant exists

from protocol import load_average  # noqa: E402

H, W = 480, 640
K = (640.0, 640.0, 320.0, 240.0)   # the toy camera of 320x240 (f 320 px) at twice the size
CLIP = 60                           # distinct frames; the camera loops them
POSE_CFG = 'configs/pose/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py'
POSE_CKPT = 'checkpoints/sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96_20261221-f5aba87f.pth'
ACT_CFG = 'configs/action/stgcn_toy5-lit-keypoint-2d.py'
ACT_CKPT = 'checkpoints/stgcn_toy5-lit-keypoint-2d_20261223-7c719443.pth'


def clip():
    from lowlight_mm.testing.videos import ToyActor, render_toy_frames
    return render_toy_frames([ToyActor('jump', (0.3, 0.6)),
                              ToyActor('drink', (0.75, 0.7), height=0.5)], CLIP,
                             img_shape=(H, W), seed=3)


def rss_kb():
    with open('/proc/self/status') as f:
        for ln in f:
            if ln.startswith('VmRSS:'):
                return int(ln.split()[1])
    return -1


# --- the camera: rosbags' CDR, its own IDL type, no lowlight_mm code on the wire ---------

def run_camera(a):
    from dataclasses import dataclass

    from cyclonedds._clayer import ddspy_write
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import int32, sequence, uint8, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from rosbags.typesys import Stores, get_typestore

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

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    raws = []
    for img in clip().frames:
        msg = T['sensor_msgs/msg/Image'](
            header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=0, nanosec=0), frame_id='camera'),
            height=H, width=W, encoding='rgb8', is_bigendian=0, step=3 * W,
            data=np.ascontiguousarray(img[:, :, ::-1]).reshape(-1))
        raw = bytes(ts.serialize_cdr(msg, 'sensor_msgs/msg/Image'))
        pad = -len(raw) % 4   # XTypes: padded to 4, the pad count in the options
        raws.append(bytearray(raw[:3] + bytes([raw[3] | pad]) + raw[4:] + b'\x00' * pad))
    qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
              Policy.History.KeepLast(1), Policy.DataRepresentation(use_cdrv0_representation=True))
    dp = DomainParticipant(a.domain)
    writer = DataWriter(dp, Topic(dp, 'rt' + a.topic, Image, qos=qos), qos=qos)
    deadline = time.monotonic() + 60
    while not writer.get_matched_subscriptions() and time.monotonic() < deadline:
        time.sleep(0.02)
    if not writer.get_matched_subscriptions():
        raise SystemExit('camera: no subscriber matched in 60 s')
    time.sleep(0.5)   # the reader's side of discovery, so the first frames are not lost
    t0 = time.monotonic()
    late = 0
    for k in range(a.frames):
        due = t0 + k / a.fps
        now = time.monotonic()
        if now < due:
            time.sleep(due - now)
        elif now - due > 1.0 / a.fps:
            late += 1
        raw = raws[k % len(raws)]
        ns = time.time_ns()
        struct.pack_into('<iI', raw, 4, ns // 10**9, ns % 10**9)   # header.stamp
        assert ddspy_write(writer._ref, bytes(raw)) >= 0
    elapsed = time.monotonic() - t0
    time.sleep(0.5)
    writer.__del__()
    dp.__del__()
    print(json.dumps(dict(sent=a.frames, late=late, rate=(a.frames - 1) / elapsed)), flush=True)


# --- the node: social_node.py's stream, SocialNode and run_live, instrumented ------------

def run_node(a):
    from lowlight_mm.apis.ros2_node import SocialNode, run_live
    from lowlight_mm.apis.social_node_job import build_node_stream
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.node_params import NODE_NAME, node_settings
    from lowlight_mm.social.subscriber import ImageSubscriber
    args = node_settings(a.params, NODE_NAME, {})   # social_node.py --params-file a.params
    stream = build_node_stream(args)
    lat, proc, marks = [], [], {}
    node = SocialNode(stream, GridSpec.from_extent(*args.grid), camera_height=args.camera_height,
                      camera_pitch=args.camera_pitch, intrinsics=args.camera_intrinsics,
                      publish=True, grid_topic=args.grid_topic, people_topic=args.people_topic,
                      domain_id=args.domain_id, loopback=True, every=1,
                      on_map=lambda ns, cost: lat.append(time.time_ns() - ns))
    sub = ImageSubscriber(args.image_topic, 'sensor_msgs/msg/Image', domain_id=args.domain_id,
                          loopback=True)
    got_at = [None]
    get, step = sub.get, node.step_image

    def timed_get(timeout_s):
        s = get(timeout_s)
        got_at[0] = time.perf_counter()
        return s

    def timed_step(index, stamp, image):
        ev = step(index, stamp, image)
        proc.append(time.perf_counter() - got_at[0])
        if len(proc) == 1:
            marks['rss_first_kb'] = rss_kb()
        if len(proc) == a.warmup_frames:
            marks['rss_warm_kb'] = rss_kb()
        return ev

    sub.get, node.step_image = timed_get, timed_step
    cam = subprocess.Popen([sys.executable, osp.abspath(__file__), '--role', 'camera',
                            '--frames', str(a.frames), '--fps', str(a.fps), '--topic',
                            args.image_topic, '--domain', str(args.domain_id)],
                           cwd=ROOT, stdout=subprocess.PIPE, text=True,
                           env=dict(os.environ, OMP_NUM_THREADS='1'))
    try:
        # the camera's frames take frames / fps s after it matched (a few s at most)
        res = run_live(node, sub, duration_s=a.frames / a.fps + 15.0, warn_every_s=3600.0,
                       log=lambda *x: None)
        out, _ = cam.communicate(timeout=120)
    finally:
        if cam.poll() is None:
            cam.kill()
        sub.close()
        node.close()
    cam_res = json.loads(out.strip().splitlines()[-1])
    w = min(a.warmup_frames, len(proc) // 4)   # a starved run keeps 3/4 of its frames
    print(json.dumps(dict(warmup=w, 
        frames=a.frames, camera=cam_res, node=res, maps=node.stats['maps'],
        latency_ms=[x / 1e6 for x in lat[w:]], proc_ms=[x * 1e3 for x in proc[w:]],
        maxrss_kb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        rss_end_kb=rss_kb(), **marks)), flush=True)


# --- the rounds ---------------------------------------------------------------------------

def params_file(tmp, a, topic):
    import yaml

    from lowlight_mm.testing.videos import boxes_records
    vid = clip()
    # boxes by arrival number: the camera loops the clip, so frame k shows clip frame k % 60
    # (a sample lost on the wire would shift them; the node's counts say if one was)
    n = 2 * max(a.short, a.long)
    loop = np.concatenate([vid.boxes] * (n // CLIP + 1), axis=1)[:, :n]
    with open(osp.join(tmp, 'boxes.json'), 'w') as f:
        json.dump(boxes_records('cam', loop), f)
    p = dict(image_topic=topic, image_type='raw', publish=True, loopback=True,
             domain_id=a.domain, grid_topic=f'/bench_social_{os.getpid()}',
             people_topic=f'/bench_people_{os.getpid()}', camera_intrinsics=list(K),
             camera_height=1.2, camera_pitch=0.3, grid=[0.0, -4.0, 8.0, 8.0, 0.05],
             boxes=osp.join(tmp, 'boxes.json'), video_id='cam',
             pose_config=osp.join(ROOT, POSE_CFG), pose_checkpoint=osp.join(ROOT, POSE_CKPT),
             action_config=osp.join(ROOT, ACT_CFG), action_checkpoint=osp.join(ROOT, ACT_CKPT),
             labels='toy', window=48, stride=8, threads=a.threads, backend='torch',
             flip_test=a.flip_test)
    path = osp.join(tmp, 'params.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump({'social_node': {'ros__parameters': p}}, f)
    return path, p


def one_run(a, params, frames):
    cmd = [sys.executable, osp.abspath(__file__), '--role', 'node', '--params', params,
           '--frames', str(frames), '--fps', str(a.fps), '--warmup-frames',
           str(a.warmup_frames)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                       timeout=frames / a.fps + 300, env=dict(os.environ, OMP_NUM_THREADS='1'))
    if r.returncode != 0:
        raise SystemExit(f'bench_ros2_node: node run failed ({r.returncode}):\n'
                         f'{r.stderr[-3000:]}')
    return json.loads(r.stdout.strip().splitlines()[-1])


def mm(values, fmt='.1f'):
    v = np.asarray(values, float)
    return f'{np.median(v):{fmt}} (min-max {v.min():{fmt}}-{v.max():{fmt}}, n={len(v)})'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--role', choices=['bench', 'node', 'camera'], default='bench')
    ap.add_argument('--short', type=int, default=300, help='camera frames of the short run')
    ap.add_argument('--long', type=int, default=3000, help='camera frames of the long run')
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--fps', type=float, default=30.0)
    ap.add_argument('--threads', type=int, default=1, help='torch threads of the node')
    ap.add_argument('--flip-test', action='store_true', help='pose flip test (the node: off)')
    ap.add_argument('--warmup-frames', type=int, default=30,
                    help='processed frames of each run left out of the timings')
    ap.add_argument('--domain', type=int, default=100 + os.getpid() % 20,
                    help='DDS domain id (loopback only)')
    ap.add_argument('--params'), ap.add_argument('--frames', type=int)
    ap.add_argument('--topic')
    a = ap.parse_args(argv)
    if a.role == 'camera':
        return run_camera(a)
    if a.role == 'node':
        return run_node(a)
    print(f'# camera {W}x{H} rgb8 at {a.fps:g} Hz (rosbags CDR, its own DDS writer, best '
          f'effort keep last 1); node: boxes + {osp.basename(POSE_CKPT)} + '
          f'{osp.basename(ACT_CKPT)}, flip test {"on" if a.flip_test else "off"}, window 48 '
          f'stride 8, torch {a.threads} thread(s), a '
          f'costmap (160x160 at 0.05 m) and People every frame; runs of {a.short} and '
          f'{a.long} camera frames, {a.rounds} round(s) rotated, each in fresh processes; '
          f'first {a.warmup_frames} processed frames of a run left out of the timings; DDS '
          f'domain {a.domain}, loopback only; OMP_NUM_THREADS=1; {load_average()}', flush=True)
    runs = {a.short: [], a.long: []}
    with tempfile.TemporaryDirectory(prefix='bench_ros2_node_') as tmp:
        params, _ = params_file(tmp, a, f'/bench_cam_{os.getpid()}/image_raw')
        order = [a.short, a.long]
        for r in range(a.rounds):
            for n in order[r % 2:] + order[:r % 2]:
                res = one_run(a, params, n)
                runs[n].append(res)
                print(f'# run {n} frames: camera {res["camera"]["rate"]:.2f} Hz '
                      f'({res["camera"]["late"]} late), node processed '
                      f'{res["node"]["frames"]} ({res["warmup"]} left out as warm-up), '
                      f'received {res["node"]["received"]}, dropped {res["node"]["dropped"]}; '
                      f'latency p50 '
                      f'{np.median(res["latency_ms"]):.1f} ms, processing p50 '
                      f'{np.median(res["proc_ms"]):.1f} ms; peak RSS '
                      f'{res["maxrss_kb"] / 1024:.0f} MB; {load_average()}', flush=True)
    every = runs[a.short] + runs[a.long]
    lat = np.concatenate([r['latency_ms'] for r in every])
    proc = np.concatenate([r['proc_ms'] for r in every])
    p50s = [np.median(r['latency_ms']) for r in every]
    p95s = [np.percentile(r['latency_ms'], 95) for r in every]
    pr50 = [np.median(r['proc_ms']) for r in every]
    ratio = [x / y for x, y in zip(p50s, pr50)]
    goal = 'met' if np.median(ratio) <= 1.5 else 'not met'
    print(f'ros2_node_latency: ours p50 {mm(p50s)} ms, p95 {mm(p95s)} ms; peer (processing '
          f'one frame) p50 {mm(pr50)} ms; ratio {mm(ratio, ".2f")} (goal <= 1.5: {goal}) '
          f'[pooled over {len(lat)} frames: latency p50 {np.median(lat):.1f} p95 '
          f'{np.percentile(lat, 95):.1f} ms, processing p50 {np.median(proc):.1f} p95 '
          f'{np.percentile(proc, 95):.1f} ms]', flush=True)
    for n in (a.short, a.long):
        rs = runs[n]
        print(f'ros2_node_frames_{n}: camera sent {mm([r["camera"]["sent"] for r in rs], ".0f")}'
              f', node received {mm([r["node"]["received"] for r in rs], ".0f")} (the rest '
              f'lost on the wire: best effort, a starved reader\'s socket buffer overflows), '
              f'dropped '
              f'{mm([r["node"]["dropped"] for r in rs], ".0f")}, processed '
              f'{mm([r["node"]["frames"] for r in rs], ".0f")} (dropped / processed '
              f'{mm([r["node"]["dropped"] / max(r["node"]["frames"], 1) for r in rs], ".2f")})',
              flush=True)
    peak = {n: [r['maxrss_kb'] / 1024 for r in runs[n]] for n in runs}
    grow = {n: [(r['rss_end_kb'] - r.get('rss_warm_kb', r['rss_first_kb'])) / 1024
                for r in runs[n]] for n in runs}
    rel = np.median(peak[a.long]) / np.median(peak[a.short])
    goal = 'met' if rel <= 1.10 else 'not met'
    print(f'ros2_node_memory: peak RSS {a.long} frames {mm(peak[a.long])} MB, {a.short} frames '
          f'{mm(peak[a.short])} MB, ratio {rel:.3f} (goal <= 1.10: {goal}) [RSS growth after '
          f'the warm-up: {mm(grow[a.long])} MB and {mm(grow[a.short])} MB]', flush=True)
    print(f'# {load_average()}', flush=True)


if __name__ == '__main__':
    main()
