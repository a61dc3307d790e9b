"""Camera images from a live ROS 2 topic on Cyclone DDS: the newest frame, drops counted.

:class:`ImageSubscriber` subscribes as rmw_cyclonedds does (DDS topic
``rt/<topic>``, type ``sensor_msgs::msg::dds_::Image_`` or
``CompressedImage_``, XCDR1) with the QoS of rclcpp's sensor-data profile, the
one camera drivers offer: best effort, volatile, keep last 1. A best-effort
reader also matches a reliable camera. ``camera_info`` (optional) is
subscribed the same way and only its newest message is kept.

A background thread takes every sample as it arrives and puts it in a
one-frame slot. When the consumer is slower than the camera, a new frame
replaces the one waiting there and that one is counted in :attr:`dropped`:
the consumer always gets the newest frame, and nothing queues without bound
(the reader's own history is one sample; a sample that history overwrote
before the thread took it is not seen, and so not counted).

Frames are numbered in order of arrival (:attr:`Sample.seq`), so a dropped
frame leaves a gap in the numbers a consumer sees.
"""
import dataclasses
import threading
import time
from typing import Dict, List, Optional

from ..utils.cli import InputError
from .dds import dds_modules, SharedParticipant, dds_topic_name
from .ros2_msgs import (CAMERA_INFO_TYPE, COMPRESSED_TYPE, IMAGE_TYPE, dds_type_name, idl_type,
                        ros_type_name)

__all__ = ['ImageSubscriber', 'Sample', 'sensor_qos', 'SENSOR_QOS_TEXT']

SENSOR_QOS_TEXT = 'best effort, volatile, keep last 1 (sensor data)'


def sensor_qos():
    """rclcpp's ``SensorDataQoS`` as a Cyclone DDS QoS (XCDR1, as rmw_cyclonedds asks)."""
    core = dds_modules()[0]
    P = core.Policy
    return core.Qos(P.Reliability.BestEffort, P.Durability.Volatile, P.History.KeepLast(1),
                    P.DataRepresentation(use_cdrv0_representation=True))


@dataclasses.dataclass
class Sample:
    """One camera message: ``seq`` its arrival number (0, 1, ...), ``data`` its CDR
    bytes, ``received`` the monotonic clock when it was taken (s)."""

    seq: int
    data: bytes
    received: float


class ImageSubscriber:
    """Subscribe to a camera topic; :meth:`get` the newest frame (module doc).

    Args:
        topic (str): the image topic, e.g. ``/camera/image_raw``.
        typename (str): ``sensor_msgs/msg/Image`` or ``sensor_msgs/msg/CompressedImage``.
        camera_info_topic (str, optional): a ``sensor_msgs/msg/CameraInfo`` topic.
        domain_id (int): the DDS domain (ROS_DOMAIN_ID).
        loopback (bool): traffic on 127.0.0.1 only (:func:`.dds.loopback_config`).
    """

    def __init__(self, topic: str, typename: str = IMAGE_TYPE,
                 camera_info_topic: Optional[str] = None, domain_id: int = 0,
                 loopback: bool = False):
        if typename not in (IMAGE_TYPE, COMPRESSED_TYPE):
            raise InputError(f'image topic type must be {IMAGE_TYPE} or {COMPRESSED_TYPE}, got '
                             f'{typename}')
        core, _, _, sub, topic_mod, _ = dds_modules()
        from cyclonedds._clayer import ddspy_take  # raw samples: the bytes on the wire
        self._take, self._core = ddspy_take, core
        self.topic, self.typename, self.info_topic = topic, typename, camera_info_topic
        self.topics: Dict[str, str] = {topic: typename}
        if camera_info_topic:
            self.topics[camera_info_topic] = CAMERA_INFO_TYPE
        self._dom = SharedParticipant(domain_id, loopback)
        self._readers = {}
        self._mask = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        try:
            self._ws = core.WaitSet(self._dom.participant)
            qos = sensor_qos()
            for name, ty in self.topics.items():
                tp = topic_mod.Topic(self._dom.participant, dds_topic_name(name), idl_type(ty),
                                     qos=qos)
                r = sub.DataReader(self._dom.participant, tp, qos=qos)
                self._readers[name] = r
                self._ws.attach(core.ReadCondition(r, self._mask))
            # discovery's writers, to name a camera on this topic with the other type
            from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
            self._pubs = BuiltinDataReader(self._dom.participant, BuiltinTopicDcpsPublication)
            self._alive = core.ReadCondition(
                self._pubs, core.SampleState.Any | core.ViewState.Any | core.InstanceState.Alive)
        except BaseException:
            self._dom.close()
            raise
        self._cv = threading.Condition()
        self._slot: Optional[Sample] = None
        self._info: Optional[bytes] = None
        self.received = 0    # image samples taken from DDS
        self.dropped = 0     # replaced in the slot before the consumer got them
        self.delivered = 0   # handed to the consumer
        self._error = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'images {topic}', daemon=True)
        self._thread.start()

    def _run(self):
        try:
            while not self._stop.is_set():
                self._ws.wait(50_000_000)  # 50 ms: the stop flag is seen that often
                for name, r in self._readers.items():
                    ret = self._take(r._ref, self._mask, 16)
                    if isinstance(ret, int):
                        raise InputError(f'DDS take on {name} failed (Cyclone DDS return code '
                                         f'{ret})')
                    got = [bytes(d) for d, info in ret if info.valid_data]
                    if not got:
                        continue
                    with self._cv:
                        if name != self.topic:
                            self._info = got[-1]
                            continue
                        now = time.monotonic()
                        for d in got:
                            if self._slot is not None:
                                self.dropped += 1
                            self._slot = Sample(self.received, d, now)
                            self.received += 1
                        self._cv.notify_all()
        except BaseException as e:  # handed to the consumer by get()
            with self._cv:
                self._error = e
                self._cv.notify_all()

    def get(self, timeout_s: float) -> Optional[Sample]:
        """The newest frame not yet returned, waiting up to ``timeout_s``; None if none came."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while self._slot is None and self._error is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)
            if self._error is not None:
                raise self._error
            s, self._slot = self._slot, None
            self.delivered += 1
            return s

    def camera_info(self) -> Optional[bytes]:
        """CDR bytes of the newest CameraInfo, or None."""
        with self._cv:
            return self._info

    def publishers(self) -> int:
        """Matched writers on the image topic now."""
        return len(self._readers[self.topic].get_matched_publications())

    def other_types(self) -> List[str]:
        """ROS types of the live writers on the image topic whose type is not ours (a raw
        camera on a topic subscribed as compressed, or the reverse): they never match."""
        want = dds_topic_name(self.topic)
        ours = dds_type_name(self.typename)
        found = set()
        for s in self._pubs.read(N=256, condition=self._alive):
            if s.topic_name == want and s.type_name != ours:
                found.add(ros_type_name(s.type_name))
        return sorted(found)

    def close(self):
        """Stop the thread and leave the domain. Safe to call twice."""
        if self._dom.participant is None:
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._readers = {}
        self._pubs = self._alive = None
        self._dom.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
