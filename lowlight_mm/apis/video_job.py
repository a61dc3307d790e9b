"""The online demo's run: a source through an ActionStream into its staged outputs.

``tools/demo/video_actions.py`` is argparse over :func:`run_video_actions`;
``args`` here is its namespace (the model options of :mod:`.stream_setup`,
and ``source``, ``fps``, ``max_frames``, ``print_every``, the outputs
``out_jsonl``, ``out_video``, ``costmap`` (+ ``costmap_every``, ``camera``,
``grid``) and the ROS 2 ones ``ros2_bag``, ``ros2_publish``, ``ros2_topic``,
``ros2_domain``, ``ros2_loopback``, ``ros2_frame_id``).

* :func:`check_args`, :func:`check_outputs`: every input and output location
  checked before any model is loaded (one :class:`CLIError` line).
* :class:`SourceFrames`: the source's frames, the last one kept for the outputs.
* :func:`costmap_writer`, :class:`Ros2Output`: the ``--costmap`` and ROS 2
  sinks of :class:`~.outputs.EventOutputs`, which stages every output under
  a temporary name and moves it into place when the run ends.
* :func:`stream_events`: the loop, with live FPS lines; :class:`StopSignals`
  makes Ctrl-C and SIGTERM a clean stop between two whole events.
"""
import contextlib
import os.path as osp
import signal
import sys
import threading
import time

from ..fileio import check_output_location
from ..social.camera import GroundCamera
from ..social.costmap import GridSpec
from ..social.ros2 import Ros2Sink
from ..social.stream import CostmapWriter
from ..utils.cli import CLIError
from .inference import iter_frames
from .outputs import EventOutputs, source_rate
from .stream import STAGES
from .stream_setup import build_stream, check_model_options

__all__ = ['check_args', 'check_outputs', 'wants_ros2', 'SourceFrames', 'costmap_writer',
           'Ros2Output', 'names_note', 'stream_events', 'StopSignals', 'run_video_actions']


def wants_ros2(args) -> bool:
    """Whether the run records or publishes ROS 2 messages."""
    return bool(args.ros2_bag or args.ros2_publish)


def check_args(args):
    """Refuse contradictory or missing inputs before any model is built; the source
    (a camera index as an int, else the path)."""
    check_model_options(args)
    if args.thresholds is not None and args.action_config is None:
        raise CLIError('--thresholds filters the recogniser\'s keypoints: give '
                       '--action-config/--action-checkpoint too')
    if (args.costmap or wants_ros2(args)) and args.camera is None:
        raise CLIError(f'{"--costmap" if args.costmap else "--ros2-bag/--ros2-publish"} needs '
                       '--camera FX FY CX CY HEIGHT PITCH: floor positions from an assumed '
                       'camera would be wrong without saying so')
    source = int(args.source) if args.source.isdigit() else args.source
    if not isinstance(source, int) and not osp.exists(source):
        raise CLIError(f'{source}: no such video, folder or camera index')
    if args.threads < 1:
        raise CLIError(f'--threads must be >= 1, got {args.threads}')
    return source


def check_outputs(args) -> None:
    """Refuse an output location that cannot be written, before any model is loaded."""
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


class SourceFrames:
    """The source's frames, each kept for the outputs (the stream yields events only).

    A video file or folder decodes up to ``prefetch`` frames ahead in a background
    thread (:func:`~.inference.iter_frames`: the same frames and times) while the
    stream runs its models on the current one.
    """

    def __init__(self, source, fps=None, prefetch: int = 2):
        self.it = iter_frames(source, on_bad='skip', fps=fps, prefetch=prefetch)
        self.last = {}

    def __iter__(self):
        for fr in self.it:
            self.last = {fr.index: fr.image}
            yield fr


def _camera_and_grid(args):
    return GroundCamera.from_intrinsics(*args.camera), GridSpec.from_extent(*args.grid)


def costmap_writer(args, out_dir: str) -> CostmapWriter:
    """The CostmapWriter of ``--costmap``, writing into ``out_dir`` (a staged folder)."""
    camera, grid = _camera_and_grid(args)
    return CostmapWriter(out_dir, camera, grid, every=args.costmap_every)


class Ros2Output:
    """The ``--ros2-bag`` / ``--ros2-publish`` Ros2Sink as an EventOutputs sink (it needs no
    frame)."""

    def __init__(self, args):
        camera, grid = _camera_and_grid(args)
        self.sink = Ros2Sink(grid, camera, bag=args.ros2_bag, publish=args.ros2_publish,
                             topic=args.ros2_topic, domain_id=args.ros2_domain,
                             loopback=args.ros2_loopback, frame_id=args.ros2_frame_id,
                             every=args.costmap_every)

    def update(self, event, frame):
        self.sink.update(event)

    def close(self, discard=False):
        # a failed run leaves no bag (nor the previous one touched)
        self.sink.abort() if discard else self.sink.close()


def names_note(stream) -> str:
    """Which class names the events carry, and where they come from."""
    if stream.labels is None:
        return "none ('class <i>'): the checkpoint carries no meta['dataset_meta']['classes'] " \
               '(publish_model.py --classes writes them), and no --labels was given'
    src = {'given': '--labels', 'the checkpoint': "the checkpoint's meta['dataset_meta']"}
    return f'{", ".join(stream.labels)} ({src.get(stream.labels_from, stream.labels_from)})'


def stream_events(args, stream, frames, outs, stop=None):
    """Stream the frames into the outputs; (frames done, interrupted, first label, seconds).

    ``first label`` is ``(frame, seconds after start)`` of the first event with
    an action, or None. ``stop`` (a :class:`StopSignals`) holds Ctrl-C and
    SIGTERM back while one event is written to every output and while the
    outputs are moved into place, so a stopped run's events file, video and
    costmaps end on the same whole event.
    """
    hold = stop.hold if stop is not None else (lambda then_stop=True: contextlib.nullcontext())
    t0 = time.perf_counter()
    n, interrupted, first_label = 0, False, None
    ok = False  # a failed run discards its outputs; a stopped one keeps them
    try:
        for event in stream(frames):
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


class StopSignals:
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


def _open_outputs(args, rate) -> EventOutputs:
    """The run's outputs, every one staged until the run ends (EventOutputs.close)."""
    outs = EventOutputs(args.out_jsonl, args.out_video, rate)
    try:
        if args.costmap:
            outs.sinks.append(costmap_writer(args, outs.stage_dir(args.costmap)))
        if wants_ros2(args):
            outs.sinks.append(Ros2Output(args))
    except BaseException:
        outs.close(discard=True)
        raise
    return outs


def run_video_actions(args, build=build_stream) -> int:
    """The whole ``video_actions.py`` run of its parsed ``args``; the exit code (0).

    ``build``: what makes ``(stream, detector, pose, action model)`` of the
    options (:func:`~.stream_setup.build_stream`'s signature), called once
    every input and output location has been checked. With ``--boxes`` the
    video id is ``--video-id``, else SOURCE's stem (:func:`~.stream_setup.video_id_of`).
    """
    source = check_args(args)
    check_outputs(args)
    stream, det, pose, action = build(args, source=args.source, fps=args.fps)
    rate, rate_from = source_rate(source, args.fps)
    print(f'video_actions: detector {det.path if det is not None else "--boxes"}; pose '
          f'{pose.path}; threads {args.threads}; det_every '
          f'{"1 (--boxes: every frame)" if args.boxes else args.det_every}; window '
          f'{args.window}, stride {args.stride}; output video {rate:g} fps ({rate_from})',
          flush=True)
    if action is not None:
        print(f'video_actions: {action.filter_note}', flush=True)
        print(f'video_actions: class names {names_note(stream)}', flush=True)
    frames = SourceFrames(source, args.fps)
    outs = _open_outputs(args, rate)
    with StopSignals().installed() as stop:
        n, interrupted, first_label, dt = stream_events(args, stream, frames, outs, stop)
    st = stream.stats
    means = ', '.join(f'{k} {stream.timing_total[k] / max(n, 1):.1f}' for k in STAGES)
    print(f'video_actions: {n} frames in {dt:.1f} s ({n / max(dt, 1e-9):.1f} FPS); mean ms: '
          f'{means}; {st["detections"]} detector runs; {st["missing_frames"]} '
          f'missing/corrupt frame(s) skipped; {st["invalid_keypoints"]} invalid keypoint(s) '
          'zeroed' + ('; interrupted' if interrupted else ''))
    if first_label is not None:
        print(f'first action label at frame {first_label[0]}, {first_label[1]:.2f} s after start')
    if isinstance(source, int) and not interrupted and not args.max_frames:
        print(f'video_actions: camera {source} stopped giving frames', file=sys.stderr)
    return 0
