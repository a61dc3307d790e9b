"""Live ROS 2 topics on the DDS wire with Cyclone DDS, no ROS install.

What rmw_cyclonedds does for a ROS 2 publisher, done here:

* the DDS topic of ROS topic ``/name`` is ``rt/name``;
* the DDS type name of ``nav_msgs/msg/OccupancyGrid`` is
  ``nav_msgs::msg::dds_::OccupancyGrid_`` (:func:`.ros2_msgs.dds_type_name`),
  described by the :func:`.ros2_msgs.idl_type` struct;
* data representation XCDR1 (plain CDR), which rmw_cyclonedds requests;
* the sample is the CDR of :func:`.ros2_msgs.serialize`, padded to a
  multiple of 4 bytes with the pad count in the options' low bits (XTypes
  7.6.3.1.2): those bytes go on the wire as they are, so what is verified
  against ``rosbags`` is what a ROS node receives;
* QoS: the grid reliable, transient local, keep last 1 (as nav2's
  map_server publishes a map, so a late planner gets the last grid); the
  updates and markers reliable, volatile, keep last 10 (rclcpp's default).

The DDS domain is ``domain_id`` (ROS_DOMAIN_ID). Cyclone DDS reads its
configuration from ``CYCLONEDDS_URI``; without one it discovers peers by
multicast on the machine's network interface. ``loopback=True`` (and
:func:`loopback_config` for the environment of other processes) keeps every
packet on 127.0.0.1: multicast off, unicast discovery of peers at
127.0.0.1 only. Tests and CI use it.

Needs the ``cyclonedds`` package (imported when a publisher is made).
:mod:`.listen` (``python -m lowlight_mm.social.listen``) is the command-line
subscriber of the tests and benchmarks; :mod:`.subscriber` takes camera images
with the sensor-data QoS.
"""
import threading
import time
from typing import Dict, List, Tuple

from ..utils.cli import InputError
from .ros2_msgs import idl_type

__all__ = ['DdsPublisher', 'DdsReceiver', 'loopback_config', 'dds_topic_name', 'ros_qos',
           'with_padding']

LATCHED_TYPES = ('nav_msgs/msg/OccupancyGrid',)


def loopback_config(max_participants: int = 32) -> str:
    """A Cyclone DDS configuration (for ``CYCLONEDDS_URI`` or a Domain) that keeps
    all traffic on the loopback interface: no multicast, peers at 127.0.0.1.

    Args:
        max_participants (int): participants per domain on this machine
            (each takes a port pair; unicast discovery probes that many).
    """
    return ('<CycloneDDS><Domain Id="any"><General><Interfaces>'
            '<NetworkInterface address="127.0.0.1"/></Interfaces>'
            '<AllowMulticast>false</AllowMulticast></General>'
            '<Discovery><ParticipantIndex>auto</ParticipantIndex>'
            f'<MaxAutoParticipantIndex>{int(max_participants) - 1}</MaxAutoParticipantIndex>'
            '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>')


def dds_topic_name(topic: str) -> str:
    """ROS topic ``/a/b`` -> DDS topic ``rt/a/b`` (rmw_cyclonedds)."""
    if not topic.startswith('/') or len(topic) < 2:
        raise InputError(f'ROS topic must be an absolute name like /social_costmap, got '
                         f'{topic!r}')
    return 'rt' + topic


def dds_modules():
    try:
        import cyclonedds.core  # noqa: F401
    except ImportError:
        raise InputError('live ROS 2 publishing needs the cyclonedds package '
                         '(pip install cyclonedds; see requirements/optional.txt)') from None
    from cyclonedds import core, domain, pub, sub, topic, util
    return core, domain, pub, sub, topic, util


def ros_qos(typename: str):
    """The Cyclone DDS QoS rmw_cyclonedds gives a ROS publisher of this type (module doc)."""
    core = dds_modules()[0]
    P = core.Policy
    latched = typename in LATCHED_TYPES
    return core.Qos(P.Reliability.Reliable(max_blocking_time=100_000_000),
                    P.Durability.TransientLocal if latched else P.Durability.Volatile,
                    P.History.KeepLast(1 if latched else 10),
                    P.DataRepresentation(use_cdrv0_representation=True),
                    P.WriterDataLifecycle(autodispose=False))


def with_padding(data: bytes) -> bytes:
    """CDR bytes padded to a multiple of 4, the pad count in the options' low bits."""
    pad = -len(data) % 4
    if not pad:
        return data
    return data[:3] + bytes([data[3] | pad]) + data[4:] + b'\x00' * pad


class SharedParticipant:
    """A participant in ``domain_id``, in a loopback-only domain when asked.

    Cyclone DDS takes one explicit configuration per domain id in a process
    (a second ``Domain(id, config)`` fails with PRECONDITION_NOT_MET), so the
    loopback domain of an id is shared by every participant of this process
    that asks for it (a sink and an image subscriber in one node), counted,
    and deleted with the last of them.
    """

    _shared: Dict[int, list] = {}   # domain id -> [Domain, users]
    _lock = threading.Lock()

    def __init__(self, domain_id, loopback):
        core, domain, _, _, _, _ = dds_modules()
        if not 0 <= int(domain_id) <= 232:
            raise InputError(f'DDS domain id must be 0..232 (ROS_DOMAIN_ID), got {domain_id}')
        self.id, self.domain = int(domain_id), None
        if loopback:
            with SharedParticipant._lock:
                entry = SharedParticipant._shared.get(self.id)
                if entry is None:
                    entry = SharedParticipant._shared[self.id] = [
                        domain.Domain(self.id, loopback_config()), 0]
                entry[1] += 1
                self.domain = entry[0]
        try:
            self.participant = domain.DomainParticipant(self.id)
        except BaseException:
            self.participant = None
            self._release()
            raise

    def _release(self):
        if self.domain is None:
            return
        with SharedParticipant._lock:
            entry = SharedParticipant._shared.get(self.id)
            if entry is not None and entry[0] is self.domain:
                entry[1] -= 1
                if entry[1] <= 0:
                    del SharedParticipant._shared[self.id]
                    self.domain.__del__()
        self.domain = None

    def close(self):
        # cyclonedds-python deletes an entity when it is garbage collected;
        # delete now, so that the domain's sockets close at close()
        if self.participant is not None:
            self.participant.__del__()
        self.participant = None
        self._release()


class DdsPublisher:
    """Publish ready CDR messages on ROS 2 topics (module doc).

    Args:
        topics (dict): ROS type name -> ROS topic name, e.g.
            ``{'nav_msgs/msg/OccupancyGrid': '/social_costmap'}``.
        domain_id (int): the DDS domain (ROS_DOMAIN_ID), 0..232.
        loopback (bool): traffic on 127.0.0.1 only (:func:`loopback_config`).
    """

    def __init__(self, topics: Dict[str, str], domain_id: int = 0, loopback: bool = False):
        _, _, pub, _, topic_mod, _ = dds_modules()
        from cyclonedds._clayer import ddspy_write  # the raw write behind DataWriter.write
        self._raw_write = ddspy_write
        self._dom = SharedParticipant(domain_id, loopback)
        self.writers = {}
        try:
            for typename, name in topics.items():
                qos = ros_qos(typename)
                tp = topic_mod.Topic(self._dom.participant, dds_topic_name(name),
                                     idl_type(typename), qos=qos)
                self.writers[name] = pub.DataWriter(self._dom.participant, tp, qos=qos)
        except BaseException:
            self._dom.close()
            raise
        self.sent = {name: 0 for name in topics.values()}

    def write(self, topic: str, data: bytes):
        """Publish one message's CDR bytes (:func:`.ros2_msgs.serialize`) on ``topic``."""
        w = self.writers.get(topic)
        if w is None:
            raise InputError(f'DDS topic {topic} is not one of {sorted(self.writers)}')
        ret = self._raw_write(w._ref, with_padding(data))
        if ret < 0:
            raise InputError(f'DDS write on {topic} failed (Cyclone DDS return code {ret})')
        self.sent[topic] += 1

    def matched(self) -> Dict[str, int]:
        """ROS topic -> number of matched subscribers now."""
        return {name: len(w.get_matched_subscriptions()) for name, w in self.writers.items()}

    def wait_for_subscribers(self, count: int = 1, timeout_s: float = 5.0) -> bool:
        """Wait (bounded) until every topic has ``count`` matched subscribers."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if min(self.matched().values()) >= count:
                return True
            time.sleep(0.01)
        return min(self.matched().values()) >= count

    def close(self, ack_timeout_s: float = 1.0):
        """Wait (bounded) for reliable subscribers to acknowledge, then leave the domain."""
        if self._dom.participant is None:
            return
        util = dds_modules()[5]
        for w in self.writers.values():
            w.wait_for_acks(util.duration(seconds=ack_timeout_s))
        self.writers = {}
        self._dom.close()


class DdsReceiver:
    """Subscribe to ROS 2 topics and take their raw CDR samples (tests, benchmarks, checks).

    Args:
        topics (dict): ROS type name -> ROS topic name.
        domain_id (int): the DDS domain.
        loopback (bool): traffic on 127.0.0.1 only.
    """

    def __init__(self, topics: Dict[str, str], domain_id: int = 0, loopback: bool = False):
        core, _, _, sub, topic_mod, _ = dds_modules()
        from cyclonedds._clayer import ddspy_take  # raw samples: the bytes on the wire
        self._take, self._core = ddspy_take, core
        self._dom = SharedParticipant(domain_id, loopback)
        self.readers = {}
        self._ws = core.WaitSet(self._dom.participant)
        mask = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._mask = mask
        for typename, name in topics.items():
            qos = ros_qos(typename)
            tp = topic_mod.Topic(self._dom.participant, dds_topic_name(name),
                                 idl_type(typename), qos=qos)
            # keep every sample until taken: a count of what arrived must not
            # lose any to a shallow reader history (history is not matched
            # against the writer's, so this still matches a ROS publisher)
            rqos = core.Qos(*[p for p in qos if p.__scope__ != 'History'],
                            core.Policy.History.KeepAll)
            r = sub.DataReader(self._dom.participant, tp, qos=rqos)
            self.readers[name] = r
            self._ws.attach(core.ReadCondition(r, mask))

    def receive(self, count: int, timeout_s: float) -> List[Tuple[str, bytes]]:
        """Take samples until ``count`` arrived or ``timeout_s`` passed.

        Returns:
            list: ``(ROS topic, CDR bytes)`` in arrival order (per topic).
        """
        got = []
        deadline = time.monotonic() + timeout_s
        while len(got) < count:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._ws.wait(int(min(left, 0.1) * 1e9))
            for name, r in self.readers.items():
                ret = self._take(r._ref, self._mask, 64)
                if isinstance(ret, int):
                    raise InputError(f'DDS take on {name} failed (Cyclone DDS return code {ret})')
                got += [(name, bytes(data)) for data, info in ret if info.valid_data]
        return got

    def publications(self) -> List[Tuple[str, str]]:
        """``(DDS topic, DDS type name)`` of every matched writer, as discovery announced them."""
        out = []
        for r in self.readers.values():
            for h in r.get_matched_publications():
                ep = r.get_matched_publication_data(h)
                if ep is not None:
                    out.append((ep.topic_name, ep.type_name))
        return sorted(set(out))

    def close(self):
        if self._dom.participant is not None:
            self._dom.close()
