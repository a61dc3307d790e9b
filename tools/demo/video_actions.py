"""Online demo: people, poses and actions from a video, a camera or a folder of frames.

Writes the ActionStream events as JSONL (one event a line, flushed as it
goes), optionally an annotated video (skeletons, track ids, action labels, a
confidence bar), nav2 costmaps (``--costmap``, through
``lowlight_mm.social.stream.CostmapWriter``) and ROS 2 messages, recorded
(``--ros2-bag``) or live (``--ros2-publish``, through
``lowlight_mm.social.Ros2Sink``), and prints live FPS and the
per-stage latency. Every output location is checked before any model is
loaded (exit 2), and every output is written under a temporary name and moved
into place when the run ends: a failed run leaves the previous files as they
were, and a run stopped by Ctrl-C or SIGTERM keeps what it wrote (every line
a whole event). The defaults are the fast online ones: the
detector every 5th frame (boxes follow the tracks in between), no flip test,
2 threads, the lean numpy path on ONNX Runtime when it is installed; the
first lines printed say which of each is in force, and which keypoint
threshold. The logic lives in ``lowlight_mm.apis`` (``stream``, ``outputs``).
Example::

    python tools/demo/video_actions.py clip.mp4 \\
        --det-config mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py --det-checkpoint det.pth \\
        --pose-config configs/pose/sikr_fastpose-r18_toy-128x96.py --pose-checkpoint pose.pth \\
        --action-config configs/action/stgcn_toy5-keypoint-2d.py --action-checkpoint act.pth \\
        --labels toy --thresholds thresholds.json --out-jsonl events.jsonl --out-video out.mp4

``SOURCE`` is a video file, a folder of frames, or a camera index (``0``).
Exit codes: 0 done (or interrupted cleanly), 2 bad input.
"""
import argparse
import contextlib
import os.path as osp
import signal
import sys
import threading
import time

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.apis.backends import BACKENDS  # noqa: E402
from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402

TOY_NAMES = ('drink', 'jump', 'pickup', 'sit down', 'stand up')


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('source', help='video file, folder of frames, or camera index')
    p.add_argument('--det-config', help='mmdet config')
    p.add_argument('--det-checkpoint', help='mmdet checkpoint')
    p.add_argument('--det-score-thr', type=float, default=0.5)
    p.add_argument('--boxes', help='precomputed boxes JSON instead of a detector, used on '
                   'every frame (docs/extract_poses.md; the video id is --video-id)')
    p.add_argument('--video-id', help='id of SOURCE in --boxes (default: its file stem)')
    p.add_argument('--pose-config', required=True)
    p.add_argument('--pose-checkpoint', required=True)
    p.add_argument('--action-config', help='MMAction2 skeleton recogniser config')
    p.add_argument('--action-checkpoint')
    p.add_argument('--thresholds', help='keypoint score threshold: a number or a '
                   'fit_threshold.py JSON')
    p.add_argument('--labels', help="class names: a file (one a line), 'toy', or 'arid5' "
                   '(NTU-60 model restricted to the ARID-5 classes); default: the names '
                   "the action checkpoint carries (meta['dataset_meta']['classes'])")
    p.add_argument('--det-every', type=int, default=5,
                   help='detect every k-th frame (and after a track is lost); boxes follow '
                        'the tracks in between (default 5, as mmdeploy\'s PoseTracker)')
    p.add_argument('--backend', choices=('auto', ) + BACKENDS, default='auto',
                   help='network back-end of the detector and pose model (auto: onnxruntime '
                        'when installed; onnxruntime-int8: statically quantised graphs, '
                        'export_onnx.py --int8)')
    p.add_argument('--det-backend', choices=('auto', ) + BACKENDS,
                   help="the detector's own back-end (default: --backend's); e.g. "
                        '--backend onnxruntime-int8 --det-backend onnxruntime, where INT8 '
                        'slows the detector (docs/benchmarks.md)')
    p.add_argument('--det-onnx', help='exported detector network (export_onnx.py); default: '
                   'exported at start-up')
    p.add_argument('--pose-onnx', help='exported pose network; default: exported at start-up')
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--flip-test', action='store_true',
                   help='average each pose with its mirror image (off online: it doubles the '
                        'pose cost; docs/video_actions.md has what it changes)')
    p.add_argument('--fps', type=float, help='frame rate of a folder of frames (default 30) '
                   'or to override the container\'s')
    p.add_argument('--window', type=int, default=48, help='frames per action window')
    p.add_argument('--stride', type=int, default=8, help='classify every s-th frame')
    p.add_argument('--smoothing', type=float, default=0.5)
    p.add_argument('--max-frames', type=int, help='stop after this many frames')
    p.add_argument('--out-jsonl', help='events, one JSON object a line')
    p.add_argument('--out-video', help='annotated video (.mp4 or .avi)')
    p.add_argument('--costmap', help='folder for nav2 costmaps (lowlight_mm.social)')
    p.add_argument('--costmap-every', type=int, default=10)
    p.add_argument('--camera', type=float, nargs=6,
                   metavar=('FX', 'FY', 'CX', 'CY', 'HEIGHT', 'PITCH'),
                   help='camera for --costmap (required with it): intrinsics in pixels, '
                        'height above the floor (m), downward pitch (rad)')
    p.add_argument('--grid', type=float, nargs=5, default=(0.0, -4.0, 8.0, 8.0, 0.05),
                   metavar=('X0', 'Y0', 'SX', 'SY', 'RES'), help='costmap extent (m)')
    ros = p.add_argument_group('ROS 2 (docs/social.md; needs --camera, like --costmap)')
    ros.add_argument('--ros2-bag', help='record the costmap, its updates and the people '
                     'markers as a rosbag2 (x.mcap: one MCAP file; else a bag folder)')
    ros.add_argument('--ros2-publish', action='store_true',
                     help='publish them live on ROS 2\'s DDS wire (Cyclone DDS)')
    ros.add_argument('--ros2-topic', default='/social_costmap',
                     help='grid topic; <topic>_updates and <topic>_people beside it')
    ros.add_argument('--ros2-domain', type=int, default=0, help='DDS domain (ROS_DOMAIN_ID)')
    ros.add_argument('--ros2-loopback', action='store_true',
                     help='keep DDS traffic on this machine (127.0.0.1, no multicast)')
    ros.add_argument('--ros2-frame-id', default='map', help='frame_id of the messages')
    p.add_argument('--print-every', type=int, default=30, help='frames between FPS lines')
    p.add_argument('--device', default='cpu')
    return p.parse_args(argv)


def _labels(spec, num_outputs):
    """Class names and the class subset for ``--labels``, given the recogniser's outputs."""
    from lowlight_mm.datasets.arid import ARID5_NAMES, ARID5_NTU60
    if spec is None:
        return None, None
    if spec == 'toy':
        return list(TOY_NAMES), None
    if spec == 'arid5':
        if num_outputs == len(ARID5_NAMES):  # a head cut to ARID-5 (the ARID-5 config)
            return list(ARID5_NAMES), None
        if num_outputs == 60:
            return list(ARID5_NAMES), list(ARID5_NTU60)
        raise CLIError(f'--labels arid5 needs a 60-way NTU-60 head (the ARID-5 classes are '
                       f'picked from it) or a 5-way ARID-5 head; this one gives {num_outputs}')
    try:
        with open(spec, encoding='utf-8') as f:
            names = [ln.strip() for ln in f if ln.strip()]
    except OSError as e:
        raise CLIError(f'--labels {spec}: cannot read: {e}') from None
    return names, None


class _Ros2(object):
    """The Ros2Sink as an EventOutputs sink (it needs no frame)."""

    def __init__(self, args):
        from lowlight_mm.social import Ros2Sink
        from lowlight_mm.social.camera import GroundCamera
        from lowlight_mm.social.costmap import GridSpec
        self.sink = Ros2Sink(GridSpec.from_extent(*args.grid),
                             GroundCamera.from_intrinsics(*args.camera), bag=args.ros2_bag,
                             publish=args.ros2_publish, topic=args.ros2_topic,
                             domain_id=args.ros2_domain, loopback=args.ros2_loopback,
                             frame_id=args.ros2_frame_id, every=args.costmap_every)

    def update(self, event, frame):
        self.sink.update(event)

    def close(self, discard=False):
        if discard and self.sink.bag is not None:
            self.sink.bag.abort()  # a failed run leaves no bag (nor the previous one touched)
        self.sink.close()


def _costmap_writer(args, out_dir):
    """The CostmapWriter of ``--costmap``, writing into ``out_dir`` (a staged folder)."""
    from lowlight_mm.social.camera import GroundCamera
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.stream import CostmapWriter
    camera = GroundCamera.from_intrinsics(*args.camera)
    grid = GridSpec.from_extent(*args.grid)
    return CostmapWriter(out_dir, camera, grid, every=args.costmap_every)


class _Frames:
    """The source's frames, each kept for the outputs (the stream yields events only)."""

    def __init__(self, source, fps=None):
        from lowlight_mm.apis.inference import iter_frames
        self.it = iter_frames(source, on_bad='skip', fps=fps)
        self.last = {}

    def __iter__(self):
        for fr in self.it:
            self.last = {fr.index: fr.image}
            yield fr


def _backend(name):
    if name != 'auto':
        return name
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return 'torch'
    return 'onnxruntime'


def _check_args(args):
    """Refuse contradictory or missing inputs before any model is built; the source."""
    if (args.det_config is None) == (args.boxes is None):
        raise CLIError('give --det-config/--det-checkpoint or --boxes')
    if (args.action_config is None) != (args.action_checkpoint is None):
        raise CLIError('--action-config and --action-checkpoint go together')
    for name in ('pose_checkpoint', 'det_checkpoint', 'action_checkpoint', 'boxes'):
        v = getattr(args, name)
        if v and not osp.exists(v):
            raise CLIError(f'--{name.replace("_", "-")} {v}: no such file')
    if (args.costmap or _wants_ros2(args)) and args.camera is None:
        raise CLIError(f'{"--costmap" if args.costmap else "--ros2-bag/--ros2-publish"} needs '
                       '--camera FX FY CX CY HEIGHT PITCH: floor positions from an assumed '
                       'camera would be wrong without saying so')
    source = int(args.source) if args.source.isdigit() else args.source
    if not isinstance(source, int) and not osp.exists(source):
        raise CLIError(f'{source}: no such video, folder or camera index')
    if args.threads < 1:
        raise CLIError(f'--threads must be >= 1, got {args.threads}')
    return source


def _wants_ros2(args):
    return bool(args.ros2_bag or args.ros2_publish)


def _check_outputs(args):
    """Refuse an output location that cannot be written, before any model is loaded."""
    from lowlight_mm.fileio import check_output_location
    bag = args.ros2_bag
    if bag and not bag.endswith('.mcap') and osp.exists(bag):
        raise CLIError(f'--ros2-bag {bag}: a rosbag2 folder must not exist yet (ros2 bag '
                       'record refuses it too); give a new name, or x.mcap for one file')
    for option, path, folder in (('--out-jsonl', args.out_jsonl, False),
                                 ('--out-video', args.out_video, False),
                                 ('--costmap', args.costmap, True),
                                 ('--ros2-bag', bag, False)):
        if path:
            check_output_location(path, option, folder, error=CLIError)


def _names_note(rec):
    """Which class names the events carry, and where they come from."""
    if rec.labels is None:
        return "none ('class <i>'): the checkpoint carries no meta['dataset_meta']['classes'] " \
               '(publish_model.py --classes writes them), and no --labels was given'
    src = {'given': '--labels', 'the checkpoint': "the checkpoint's meta['dataset_meta']"}
    return f'{", ".join(rec.labels)} ({src.get(rec.labels_from, rec.labels_from)})'


def _box_hook(args, source):
    """The ``boxes_hook`` that serves ``--boxes`` for this video."""
    from lowlight_mm.apis.boxes import read_boxes
    table = read_boxes(args.boxes, score_thr=args.det_score_thr)
    vid = args.video_id or osp.splitext(osp.basename(str(source).rstrip('/')))[0]
    if table.key_of(vid) is None:
        raise CLIError(f'--boxes {args.boxes}: no boxes of video {vid!r} (--video-id)')

    def hook(index, _boxes):
        return table.boxes(vid, index)
    return hook


def _action_model(args):
    """The recogniser (or None) with the ``--thresholds`` override."""
    from lowlight_mm.apis.stream import ActionModel
    thr = args.thresholds
    if thr is not None and not osp.isfile(thr):
        try:
            thr = float(thr)
        except ValueError:
            raise CLIError(f'--thresholds {thr}: neither a number nor a file') from None
    if args.action_config is None:
        if thr is not None:
            raise CLIError('--thresholds filters the recogniser\'s keypoints: give '
                           '--action-config/--action-checkpoint too')
        return None
    return ActionModel((args.action_config, args.action_checkpoint), thr, device=args.device)


def _build_stream(args, source):
    """(ActionStream, detector or None, pose, action model or None) from the flags."""
    import torch
    from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector
    from lowlight_mm.apis.stream import ActionStream
    torch.set_num_threads(args.threads)
    backend = _backend(args.backend)
    det_backend = backend if args.det_backend is None else _backend(args.det_backend)
    det = hook = None
    if args.boxes:
        hook = _box_hook(args, source)
    else:
        det = PersonDetector(args.det_config, args.det_checkpoint, device=args.device,
                             score_thr=args.det_score_thr, backend=det_backend,
                             onnx_file=args.det_onnx, threads=args.threads)
    pose = BatchTopdownPose(args.pose_config, args.pose_checkpoint, device=args.device,
                            backend=backend, flip_test=args.flip_test,
                            onnx_file=args.pose_onnx, threads=args.threads)
    action = _action_model(args)
    labels, subset = _labels(args.labels, action.num_outputs if action else 0)
    schedule = dict(det_every=1, merge_iou=None) if args.boxes else \
        dict(det_every=args.det_every)
    rec = ActionStream(det, pose, action, labels=labels, class_subset=subset,
                       schedule=schedule, boxes_hook=hook, fps=args.fps,
                       recognition=dict(window=args.window, stride=args.stride,
                                        smoothing=args.smoothing),
                       build=dict(device=args.device))
    return rec, det, pose, action


def _run(args, rec, frames, outs, stop=None):
    """Stream the frames into the outputs; (frames done, interrupted, first label, seconds).

    ``stop`` (a :class:`_Stop`) holds Ctrl-C and SIGTERM back while one event is
    written to every output and while the outputs are moved into place, so a
    stopped run's events file, video and costmaps end on the same whole event.
    """
    from lowlight_mm.apis.stream import STAGES
    hold = stop.hold if stop is not None else (lambda then_stop=True: contextlib.nullcontext())
    t0 = time.perf_counter()
    n, interrupted, first_label = 0, False, None
    ok = False  # a failed run discards its outputs; a stopped one keeps them
    try:
        for event in rec(frames):
            with hold():
                outs.write(event, frames.last.get(event['frame']))
                n += 1
            if first_label is None and any(t['action'] for t in event['tracks']):
                first_label = (event['frame'], time.perf_counter() - t0)
            if args.print_every and n % args.print_every == 0:
                dt = time.perf_counter() - t0
                ms = ', '.join(f'{k} {event["timing"][k]:.0f}' for k in STAGES)
                print(f'frame {event["frame"]}: {n / dt:.1f} FPS; last frame ms: {ms}',
                      flush=True)
            if args.max_frames and n >= args.max_frames:
                break
        ok = True
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM, between two events
        interrupted = ok = True
    finally:
        with hold(then_stop=False):  # a second signal must not tear the move into place
            outs.close(discard=not ok)
    return n, interrupted, first_label, time.perf_counter() - t0


class _Stop:
    """Ctrl-C and SIGTERM as a clean stop: the run ends between two events.

    A signal outside :meth:`hold` raises ``KeyboardInterrupt`` at once (a read
    from a stalled camera is stopped too); one inside it is kept until the block
    ends, so no output is left one event behind the others.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.holding = self.pending = False

    def handler(self, signum, frame):
        if self.holding:
            self.pending = True
        else:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def hold(self, then_stop=True):
        """Defer a stop signal to the block's end (and then raise it, with ``then_stop``)."""
        was, self.holding = self.holding, True
        try:
            yield
        finally:
            self.holding = was
        if self.pending and then_stop and not was:
            self.pending = False
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def installed(self):
        """The handler set for SIGINT and SIGTERM (from the main thread only), then the old ones."""
        if threading.current_thread() is not threading.main_thread():
            yield None  # signal handlers can only be set from the main thread
            return
        previous = [(s, signal.signal(s, self.handler)) for s in self.SIGNALS]
        try:
            yield self
        finally:
            for s, h in previous:
                signal.signal(s, h)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    source = _check_args(args)
    _check_outputs(args)
    from lowlight_mm.apis.outputs import EventOutputs, source_rate
    from lowlight_mm.apis.stream import STAGES
    rec, det, pose, action = _build_stream(args, source)
    rate, rate_from = source_rate(source, args.fps)
    print(f'video_actions: detector {det.path if det is not None else "--boxes"}; pose '
          f'{pose.path}; threads {args.threads}; det_every '
          f'{"1 (--boxes: every frame)" if args.boxes else args.det_every}; window '
          f'{args.window}, stride {args.stride}; output video {rate:g} fps ({rate_from})',
          flush=True)
    if action is not None:
        print(f'video_actions: {action.filter_note}', flush=True)
        print(f'video_actions: class names {_names_note(rec)}', flush=True)
    frames = _Frames(source, args.fps)
    # every output goes to a temporary until the run ends (EventOutputs.close)
    outs = EventOutputs(args.out_jsonl, args.out_video, rate)
    try:
        if args.costmap:
            outs.sinks.append(_costmap_writer(args, outs.stage_dir(args.costmap)))
        if _wants_ros2(args):
            outs.sinks.append(_Ros2(args))
    except BaseException:
        outs.close(discard=True)
        raise
    with _Stop().installed() as stop:
        n, interrupted, first_label, dt = _run(args, rec, frames, outs, stop)
    st = rec.stats
    means = ', '.join(f'{k} {rec.timing_total[k] / max(n, 1):.1f}' for k in STAGES)
    print(f'video_actions: {n} frames in {dt:.1f} s ({n / max(dt, 1e-9):.1f} FPS); mean ms: '
          f'{means}; {st["detections"]} detector runs; {st["missing_frames"]} '
          f'missing/corrupt frame(s) skipped; {st["invalid_keypoints"]} invalid keypoint(s) '
          'zeroed' + ('; interrupted' if interrupted else ''))
    if first_label is not None:
        print(f'first action label at frame {first_label[0]}, {first_label[1]:.2f} s after start')
    if isinstance(source, int) and not interrupted and not args.max_frames:
        print(f'video_actions: camera {source} stopped giving frames', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
