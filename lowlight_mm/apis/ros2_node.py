"""The ROS 2 social node without ROS: camera images in, people, actions and the costmap out.

:class:`SocialNode` ties an :class:`~.stream.ActionStream` session to a
:class:`lowlight_mm.social.Ros2Sink`. Each camera image (CDR bytes of
``sensor_msgs/msg/Image`` or ``CompressedImage``) is decoded
(:mod:`lowlight_mm.social.images`), run through the stream, and its event
goes to

* the events JSONL, one line a frame, with ``stamp`` (``{'sec', 'nanosec'}``,
  the image's header stamp) beside the stream's ``frame`` and ``time``;
* the sink: ``nav_msgs/OccupancyGrid`` (+ updates), the people as
  ``people_msgs/People`` and as markers, every ``every`` frames, each message
  stamped with its image's stamp (tf and the planner align on it, not on the
  wall clock), into a new rosbag2 and/or live on DDS.

The stream's ``time`` is the image stamp minus the first image's, so the
floor velocities follow the camera's clock.

Two drivers:

* :func:`run_bag`: every frame of a topic in a bag, in stamp order
  (:func:`lowlight_mm.social.bag_reader.stamp_ordered`; the count of
  non-monotonic stamps is reported), CameraInfo from the bag when it has
  the topic (the newest one stamped at or before each image);
* :func:`run_live`: frames from an :class:`lowlight_mm.social.subscriber.ImageSubscriber`,
  the newest one each time (drops counted), a warning every ``warn_every_s``
  seconds naming the topic while no frame comes, and frames stamped before
  the last one processed skipped and counted.

It composes the stream (``apis``) and ``social``, so it lives here, above
both; ``tools/ros2/social_node.py`` is its command line.
"""
import bisect
import json
import os.path as osp
import time
from typing import Callable, Dict, List, Optional, Tuple

from ..social.bag_reader import BagReader, StampOrder, stamp_ordered
from ..social.camera import GroundCamera
from ..social.costmap import GridSpec
from ..social.images import decode_image_bytes, intrinsics_from_camera_info
from ..social.ros2 import Ros2Sink
from ..social.ros2_msgs import (CAMERA_INFO_TYPE, COMPRESSED_TYPE, DEFAULT_GRID_TOPIC,
                                DEFAULT_PEOPLE_TOPIC, GRID_TYPE, IMAGE_TYPE, stamp_ns)
from ..social.subscriber import SENSOR_QOS_TEXT
from ..utils.cli import InputError
from .inference import Frame

__all__ = ['SocialNode', 'run_bag', 'run_live', 'output_qos_text', 'describe_inputs_live']

IMAGE_TYPES = (IMAGE_TYPE, COMPRESSED_TYPE)


def output_qos_text(typename: str) -> str:
    """The QoS the sink offers a type (:mod:`lowlight_mm.social.dds`), in words."""
    if typename == GRID_TYPE:
        return 'reliable, transient local, keep last 1 (latched, as map_server)'
    return 'reliable, volatile, keep last 10 (rclcpp default)'


class SocialNode:
    """ActionStream + Ros2Sink over stamped camera images (module doc).

    Args:
        stream (ActionStream): the models; one session is started here.
        grid (GridSpec): the costmap grid, in ``frame_id``.
        camera_height (float), camera_pitch (float): metres above the floor,
            downward pitch in radians (not in CameraInfo).
        intrinsics (tuple, optional): ``(fx, fy, cx, cy)``; default: from
            CameraInfo (:meth:`set_camera_info`). Frames before either have
            events but no costmap (counted in ``stats['no_camera']``).
        out_bag (str, optional): a new rosbag2 for the outputs (``x.mcap`` or
            a folder); it must not exist.
        publish (bool): publish live on DDS.
        grid_topic, people_topic (str): the grid's topic (``_updates`` and
            ``_people`` beside it) and the People topic (None: none).
        domain_id (int), loopback (bool): DDS domain; keep traffic on 127.0.0.1.
        frame_id (str): frame of the outputs.
        every (int): a costmap every this many frames; full_every: a full
            grid every this many maps (updates between).
        jsonl (str, optional): the events, one JSON object a line.
        static_map (np.ndarray, optional): ``(height, width)`` uint8 costs.
        on_map (callable, optional): ``on_map(stamp_ns, cost)`` after each map
            is sent (the benchmark's latency probe).
    """

    def __init__(self, stream, grid: GridSpec, *, camera_height: float, camera_pitch: float,
                 intrinsics: Optional[Tuple[float, float, float, float]] = None,
                 out_bag: Optional[str] = None, publish: bool = False,
                 grid_topic: str = DEFAULT_GRID_TOPIC,
                 people_topic: Optional[str] = DEFAULT_PEOPLE_TOPIC, domain_id: int = 0,
                 loopback: bool = False, frame_id: str = 'map', every: int = 1,
                 full_every: int = 10, jsonl: Optional[str] = None, static_map=None,
                 on_map: Optional[Callable] = None):
        if out_bag is None and not publish:
            raise InputError('the node needs an output: an output bag, publishing, or both')
        if out_bag is not None and osp.exists(out_bag):
            raise InputError(f'{out_bag}: the output bag exists already; give a new path '
                             '(ros2 bag record refuses it too)')
        self.height, self.pitch = float(camera_height), float(camera_pitch)
        self.fixed_intrinsics = intrinsics is not None
        self.intrinsics = None if intrinsics is None else tuple(float(v) for v in intrinsics)
        camera = None if intrinsics is None else GroundCamera.from_intrinsics(
            *self.intrinsics, self.height, self.pitch)
        self.session = stream.session()
        self.on_map = on_map
        self.jsonl = None
        self.sink = Ros2Sink(grid, camera, bag=out_bag, publish=publish, topic=grid_topic,
                             people_topic=people_topic, domain_id=domain_id, loopback=loopback,
                             frame_id=frame_id, every=every, full_every=full_every,
                             static_map=static_map)
        try:
            self.jsonl = open(jsonl, 'w', encoding='utf-8') if jsonl else None
        except OSError as e:
            self.sink.close()
            raise InputError(f'{jsonl}: cannot write the events: {e}') from None
        self.stats = dict(frames=0, maps=0, no_camera=0, dropped=0, out_of_order=0, stale=0)
        self._t0 = None

    def output_topics(self) -> List[Tuple[str, str, str]]:
        """``(topic, type, QoS in words)`` of every output."""
        return [(name, ty, output_qos_text(ty)) for ty, name in self.sink.topics.items()]

    def set_camera_info(self, info) -> bool:
        """Take the intrinsics from a CameraInfo (message or CDR bytes), unless fixed by
        ``intrinsics``; True when the camera changed."""
        if self.fixed_intrinsics or info is None:
            return False
        k = intrinsics_from_camera_info(info)
        if k == self.intrinsics:
            return False
        self.intrinsics = k
        self.sink.camera = GroundCamera.from_intrinsics(*k, self.height, self.pitch)
        return True

    def step(self, index: int, data: bytes, typename: str) -> dict:
        """One camera message (CDR bytes) through the stream and the sink; its event."""
        header, image = decode_image_bytes(data, typename)
        return self.step_image(index, header.stamp, image)

    def step_image(self, index: int, stamp, image) -> dict:
        """One decoded ``(H, W, 3)`` BGR image stamped ``stamp`` (a ``Time``); its event."""
        ns = stamp_ns(stamp)
        if self._t0 is None:
            self._t0 = ns
        event = self.session.step(Frame(int(index), (ns - self._t0) / 1e9, image))
        event['stamp'] = {'sec': int(stamp.sec), 'nanosec': int(stamp.nanosec)}
        if self.jsonl is not None:
            # one write per whole line: an interrupt falls between lines, never in one
            self.jsonl.write(json.dumps(event) + '\n')
            self.jsonl.flush()
        self.stats['frames'] += 1
        if self.sink.camera is None:
            self.stats['no_camera'] += 1
            return event
        cost = self.sink.update(event)
        if cost is not None:
            self.stats['maps'] += 1
            if self.on_map is not None:
                self.on_map(ns, cost)
        return event

    def close(self, abort: bool = False):
        """Close the JSONL, finish the bag (``abort``: discard it, after a failure) and
        leave the DDS domain. Safe to call twice."""
        try:
            if self.jsonl is not None:
                self.jsonl.close()
                self.jsonl = None
        finally:
            self.sink.abort() if abort else self.sink.close()


def _infos(reader: BagReader, topic: Optional[str]):
    """Sorted ``(stamps, CDR bytes)`` of a bag's CameraInfo topic (a few small messages)."""
    if not topic:
        return [], []
    reader.topic_type(topic, (CAMERA_INFO_TYPE,))
    pairs = list(stamp_ordered(reader, topic))
    return [s for s, _ in pairs], [d for _, d in pairs]


def run_bag(node: SocialNode, bag: str, topic: str, camera_info_topic: Optional[str] = None,
            max_frames: Optional[int] = None, log: Callable = print) -> Dict[str, object]:
    """Every frame of ``topic`` in ``bag``, in stamp order, through ``node`` (module doc).

    Returns:
        dict: ``frames``, ``out_of_order`` (stamps below an earlier one),
        ``max_held`` (most messages held back to reorder), ``interrupted``.
    """
    reader = BagReader(bag)
    typename = reader.topic_type(topic, IMAGE_TYPES)
    info_stamps, infos = _infos(reader, camera_info_topic)
    order = StampOrder()
    n, interrupted = 0, False
    try:
        for i, (ns, data) in enumerate(stamp_ordered(reader, topic, order)):
            if i == 0 and order.out_of_order:
                log(f'social_node: {bag}: {order.out_of_order} of {order.count} messages on '
                    f'{topic} have non-monotonic stamps; processing them in stamp order')
            if infos:
                k = bisect.bisect_right(info_stamps, ns) - 1
                node.set_camera_info(infos[max(k, 0)])
            try:
                node.step(i, data, typename)
            except InputError as e:
                raise InputError(f'{bag}: {topic} message {i} in stamp order (stamp {ns} ns): '
                                 f'{e}') from None
            n += 1
            if max_frames and n >= max_frames:
                break
    except KeyboardInterrupt:
        interrupted = True
    node.stats['out_of_order'] = order.out_of_order
    return dict(frames=n, messages=order.count, out_of_order=order.out_of_order,
                max_held=order.max_held, interrupted=interrupted)


def run_live(node: SocialNode, subscriber, max_frames: Optional[int] = None,
             duration_s: Optional[float] = None, warn_every_s: float = 5.0,
             log: Callable = print) -> Dict[str, object]:
    """Frames from ``subscriber`` through ``node`` until ``max_frames``, ``duration_s`` or
    Ctrl-C (module doc).

    Returns:
        dict: ``frames`` processed, ``received``, ``dropped`` (replaced by a
        newer frame before processing), ``stale`` (stamped before the last
        processed frame, skipped), ``warnings`` (no-frame warnings),
        ``interrupted``.
    """
    start = last_frame = last_warn = time.monotonic()
    n = warnings = stale = 0
    last_ns = None
    interrupted = False
    typename = subscriber.typename
    try:
        while True:
            now = time.monotonic()
            if (max_frames and n >= max_frames) or \
                    (duration_s is not None and now - start >= duration_s):
                break
            s = subscriber.get(0.2)
            now = time.monotonic()
            if s is None:
                if now - last_frame >= warn_every_s and now - last_warn >= warn_every_s:
                    pubs = subscriber.publishers()
                    other = [] if pubs else subscriber.other_types()
                    hint = '' if pubs else (
                        f"; it is published as {', '.join(other)}, which this node does not "
                        "subscribe to (image_type raw: sensor_msgs/msg/Image, compressed: "
                        "sensor_msgs/msg/CompressedImage)" if other else
                        ' (is the camera driver running, on this ROS_DOMAIN_ID?)')
                    log(f'social_node: warning: no frame on {subscriber.topic} ({typename}) '
                        f'for {now - last_frame:.0f} s; {pubs} publisher(s) matched{hint}')
                    last_warn, warnings = now, warnings + 1
                continue
            last_frame = now
            try:
                header, image = decode_image_bytes(s.data, typename)
            except InputError as e:
                raise InputError(f'{subscriber.topic}: message {s.seq} received: {e}') from None
            ns = stamp_ns(header.stamp)
            if last_ns is not None and ns < last_ns:
                stale += 1
                continue
            last_ns = ns
            node.set_camera_info(subscriber.camera_info())
            node.step_image(s.seq, header.stamp, image)
            n += 1
    except KeyboardInterrupt:
        interrupted = True
    node.stats.update(dropped=subscriber.dropped, stale=stale)
    return dict(frames=n, received=subscriber.received, dropped=subscriber.dropped,
                stale=stale, warnings=warnings, interrupted=interrupted,
                seconds=round(time.monotonic() - start, 3))


def describe_inputs_live(topic: str, typename: str, camera_info_topic: Optional[str]):
    """``(topic, type, QoS in words)`` of the live subscriptions."""
    out = [(topic, typename, SENSOR_QOS_TEXT)]
    if camera_info_topic:
        out.append((camera_info_topic, CAMERA_INFO_TYPE, SENSOR_QOS_TEXT))
    return out

