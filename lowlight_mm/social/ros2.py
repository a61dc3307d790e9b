"""The costmap and the people as ROS 2 messages, and a sink that records and publishes them.

Builders (pure numpy, messages of :mod:`.ros2_msgs`):

* :func:`occupancy_grid`: a ``(H, W)`` uint8 nav2 costmap -> ``nav_msgs/OccupancyGrid``,
  values through :func:`.nav2.cost_to_occupancy`, ``info`` from the
  :class:`.costmap.GridSpec` (row 0 = lowest y: ``OccupancyGrid.data`` order);
* :func:`grid_update`: two occupancy grids -> the ``map_msgs/OccupancyGridUpdate``
  of the window that changed (what nav2's StaticLayer applies with
  ``subscribe_to_updates: true``), None when nothing changed;
* :func:`people_message`: people on the floor -> ``people_msgs/People`` (what
  social_navigation_layers' ProxemicLayer and nav2_social_costmap_plugin
  read): ``name`` the track id, ``position`` and ``velocity`` on the floor
  (``z`` 0), ``reliability`` the track's score, and ``tagnames``/``tags``
  ``action`` and ``action_prob`` when the track has an action (the way
  spencer_people_tracking's bridge to people_msgs carries extra fields);
* :func:`people_markers`: people on the floor -> ``visualization_msgs/MarkerArray``.
  Per track id, one marker in each namespace: ``person`` (a cylinder at the
  position), ``heading`` (an arrow along the heading, longer when faster),
  ``action`` (the action and its probability as text) and ``skeleton`` (a
  line list of the COCO bones whose two keypoints are known). Markers of
  people who left, and skeletons that are gone, are sent as ``DELETE``.

The skeleton of :meth:`Ros2Sink.update` needs the person's floor point: the
image skeleton is stood up there, in the vertical plane across the camera's
line of sight, at the scale (metres per pixel) the camera model gives the
floor at the foot point. That is exact for a person upright and facing the
camera at the foot's depth, and an approximation otherwise (one camera gives
no depth per keypoint).

:class:`Ros2Sink` takes ActionStream events (:meth:`Ros2Sink.update`, floor
tracking and costmap as :class:`.stream.CostmapWriter` does them) or ready
costmaps and people (:meth:`Ros2Sink.write`), and sends each map to a rosbag2
MCAP file (:mod:`.bag`) and/or live on Cyclone DDS (:mod:`.dds`):

* ``<topic>`` ``nav_msgs/msg/OccupancyGrid``: the full grid, on the first map
  and every ``full_every``-th map after (reliable, transient local: a late
  planner gets the last full grid);
* ``<topic>_updates`` ``map_msgs/msg/OccupancyGridUpdate``: the changed window
  on the maps between (nav2's update topic name for ``map_topic``);
* ``<topic>_people`` ``visualization_msgs/msg/MarkerArray``;
* ``people_topic`` (when given; ProxemicLayer reads ``/people``)
  ``people_msgs/msg/People``, one per map.

Header stamps: an event that carries its image's ``stamp`` (``{'sec',
'nanosec'}``, as the ROS 2 node adds it) is stamped with exactly that;
otherwise ``stamp_origin + event time``, by default ``stamp_origin`` the wall
clock at the first map minus that frame's time, so stamps are ROS (epoch)
times that advance with the video. The topic names and types are those of
:mod:`.ros2_msgs` (:func:`.ros2_msgs.sink_topics`).
"""
import dataclasses
import math
import time as _time
from typing import Iterable, Optional

import numpy as np

from ..utils.cli import InputError
from ..utils.coco_skeleton import COCO_BONES
from .camera import FloorTracks, GroundCamera, foot_point
from .costmap import GridSpec, SocialCostmap
from .costmap import Person as FloorPerson
from .nav2 import cost_to_occupancy
from .ros2_msgs import (DEFAULT_GRID_TOPIC, GRID_TYPE, MARKERS_TYPE, PEOPLE_TYPE, UPDATE_TYPE,
                        ColorRGBA, Header, MapMetaData, Marker, MarkerArray, OccupancyGrid,
                        OccupancyGridUpdate, People, Person, Point, Pose, Quaternion, Time,
                        Vector3, serialize, sink_topics, stamp_from_seconds, stamp_ns)

__all__ = ['occupancy_grid', 'grid_update', 'people_markers', 'people_message', 'TrackedPerson',
           'Ros2Sink', 'COCO_BONES']

NAMESPACES = ('person', 'heading', 'action', 'skeleton')
_COLOURS = {'person': ColorRGBA(0.2, 0.6, 1.0, 0.8), 'heading': ColorRGBA(1.0, 0.5, 0.0, 1.0),
            'action': ColorRGBA(1.0, 1.0, 1.0, 1.0), 'skeleton': ColorRGBA(0.3, 1.0, 0.3, 1.0)}


def _header(stamp, frame_id):
    t = stamp if not isinstance(stamp, (int, float, np.floating, np.integer)) \
        else stamp_from_seconds(stamp)
    return Header(stamp=t, frame_id=str(frame_id))


def occupancy_grid(cost: np.ndarray, grid: GridSpec, stamp=0.0,
                   frame_id: str = 'map') -> 'OccupancyGrid':
    """A nav2 costmap as ``nav_msgs/OccupancyGrid``.

    Args:
        cost (np.ndarray): ``(height, width)`` uint8 nav2 costs on ``grid``.
        grid (GridSpec): resolution, size and origin (yaw 0).
        stamp (float or Time): header stamp (and ``info.map_load_time``), s.
        frame_id (str): the grid's frame.

    Returns:
        OccupancyGrid: ``data`` is the ``(height * width,)`` int8 occupancy.
    """
    cost = np.asarray(cost)
    if cost.shape != grid.shape:
        raise InputError(f'costmap of shape {cost.shape} does not match the grid {grid.shape} '
                         '(height, width)')
    header = _header(stamp, frame_id)
    info = MapMetaData(map_load_time=header.stamp, resolution=float(grid.resolution),
                       width=int(grid.width), height=int(grid.height),
                       origin=Pose(position=Point(float(grid.origin_x), float(grid.origin_y), 0.0)))
    return OccupancyGrid(header=header, info=info, data=cost_to_occupancy(cost).reshape(-1))


def grid_update(previous: np.ndarray, current: np.ndarray, stamp=0.0,
                frame_id: str = 'map') -> Optional['OccupancyGridUpdate']:
    """The window where two occupancy grids differ, as ``map_msgs/OccupancyGridUpdate``.

    Args:
        previous, current (np.ndarray): ``(height, width)`` int8 occupancy
            (e.g. ``OccupancyGrid.data`` reshaped), same shape.
        stamp (float or Time): header stamp, s.
        frame_id (str): the grid's frame.

    Returns:
        OccupancyGridUpdate or None: ``x, y`` the window's lowest column and
        row, ``data`` its ``(height * width,)`` cells of ``current``; None when
        the grids are equal.
    """
    prev, cur = np.asarray(previous), np.asarray(current)
    if prev.shape != cur.shape or cur.ndim != 2:
        raise InputError(f'grid update needs two (height, width) grids of one shape, got '
                         f'{prev.shape} and {cur.shape}; send a full grid instead')
    changed = prev != cur
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    if rows.size == 0:
        return None
    y0, y1, x0, x1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    return OccupancyGridUpdate(header=_header(stamp, frame_id), x=x0, y=y0, width=x1 - x0,
                               height=y1 - y0,
                               data=np.ascontiguousarray(cur[y0:y1, x0:x1]).reshape(-1))


@dataclasses.dataclass
class TrackedPerson:
    """A person on the floor with a track id, for :func:`people_markers`.

    Args:
        id (int): track id (the marker id in every namespace).
        x, y (float): floor position, metres.
        heading (float): radians from +x.
        speed (float): m/s.
        action (str, optional), prob (float, optional): the recognised action.
        skeleton (np.ndarray, optional): ``(17, 3)`` COCO keypoints in the
            floor frame, metres (``z`` up; NaN rows: unknown keypoints).
        vx, vy (float, optional): floor velocity, m/s (default: ``speed``
            along ``heading``).
        score (float): the track's score, 0..1 (People ``reliability``).
    """

    id: int
    x: float
    y: float
    heading: float = 0.0
    speed: float = 0.0
    action: Optional[str] = None
    prob: Optional[float] = None
    skeleton: Optional[np.ndarray] = None
    vx: Optional[float] = None
    vy: Optional[float] = None
    score: float = 1.0

    def velocity(self):
        """``(vx, vy)`` in m/s."""
        if self.vx is not None and self.vy is not None:
            return float(self.vx), float(self.vy)
        return (float(self.speed) * math.cos(float(self.heading)),
                float(self.speed) * math.sin(float(self.heading)))


def _yaw(theta):
    return Quaternion(0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0))


def _bones(skeleton):
    if skeleton is None:
        return []
    s = np.asarray(skeleton, dtype=np.float64)
    pts = []
    for a, b in COCO_BONES:
        if max(a, b) < len(s) and np.isfinite(s[[a, b]]).all():
            pts += [Point(*(float(v) for v in s[a, :3])), Point(*(float(v) for v in s[b, :3]))]
    return pts


def people_message(people: Iterable[TrackedPerson], stamp=0.0, frame_id: str = 'map'
                   ) -> 'People':
    """People as ``people_msgs/People`` (module doc for the fields).

    Args:
        people (iterable of TrackedPerson): the people now.
        stamp (float or Time): header stamp, s.
        frame_id (str): the floor frame.
    """
    out = []
    for p in people:
        vx, vy = p.velocity()
        names, tags = [], []
        if p.action is not None:
            names.append('action')
            tags.append(str(p.action))
            if p.prob is not None:
                names.append('action_prob')
                tags.append(format(float(p.prob), '.6g'))
        out.append(Person(name=str(int(p.id)), position=Point(float(p.x), float(p.y), 0.0),
                          velocity=Point(vx, vy, 0.0), reliability=float(p.score),
                          tagnames=names, tags=tags))
    return People(header=_header(stamp, frame_id), people=out)


def people_markers(people: Iterable[TrackedPerson], stamp=0.0, frame_id: str = 'map',
                   previous: Iterable = ()):
    """People as a ``visualization_msgs/MarkerArray`` (module doc for the markers).

    Args:
        people (iterable of TrackedPerson): the people now.
        stamp (float or Time): header stamp, s.
        frame_id (str): the floor frame.
        previous (iterable): the ``(ns, id)`` keys returned by the last call;
            those not drawn now are sent as DELETE.

    Returns:
        (MarkerArray, set): the markers, and the ``(ns, id)`` keys now shown.
    """
    header = _header(stamp, frame_id)
    markers, shown = [], set()

    def add(ns, pid, **kw):
        markers.append(Marker(header=header, ns=ns, id=pid, action=Marker.ADD,
                              color=_COLOURS[ns], **kw))
        shown.add((ns, pid))

    for p in people:
        pid, x, y = int(p.id), float(p.x), float(p.y)
        add('person', pid, type=Marker.CYLINDER, pose=Pose(Point(x, y, 0.85)),
            scale=Vector3(0.4, 0.4, 1.7))
        add('heading', pid, type=Marker.ARROW,
            pose=Pose(Point(x, y, 0.05), _yaw(float(p.heading))),
            scale=Vector3(0.3 + 0.5 * float(p.speed), 0.08, 0.08))
        text = 'unknown' if p.action is None else (
            p.action if p.prob is None else f'{p.action} {float(p.prob):.2f}')
        add('action', pid, type=Marker.TEXT_VIEW_FACING, pose=Pose(Point(x, y, 2.0)),
            scale=Vector3(0.0, 0.0, 0.25), text=text)
        bones = _bones(p.skeleton)
        if bones:
            add('skeleton', pid, type=Marker.LINE_LIST, scale=Vector3(0.03, 0.0, 0.0),
                points=bones)
    for ns, pid in sorted(set(previous) - shown):
        markers.append(Marker(header=header, ns=ns, id=pid, action=Marker.DELETE))
    return MarkerArray(markers=markers), shown


def _costmap_person(p):
    return FloorPerson(p.x, p.y, p.heading, p.speed, p.action, p.prob)


def _event_stamp(event):
    """The exact ``Time`` of an event that carries its image's ``stamp``, else None."""
    st = event.get('stamp')
    if st is None:
        return None
    try:
        return Time(sec=int(st['sec']), nanosec=int(st['nanosec']))
    except (KeyError, TypeError, ValueError):
        raise InputError(f"Ros2Sink: event stamp must be {{'sec': int, 'nanosec': int}}, got "
                         f'{st!r}') from None


class Ros2Sink:
    """Send the costmap and the people to a rosbag2 file and/or live on DDS (module doc).

    Args:
        grid (GridSpec): the costmap grid, in ``frame_id``.
        camera (GroundCamera, optional): image -> floor; needed by :meth:`update`.
        bag (str, optional): rosbag2 output: ``x.mcap`` (one file) or a folder
            (rosbag2's layout with ``metadata.yaml``); see :class:`.bag.BagWriter`.
        publish (bool): publish live with Cyclone DDS (:class:`.dds.DdsPublisher`).
        topic (str): the grid's topic; updates and markers go on
            ``<topic>_updates`` and ``<topic>_people``.
        people_topic (str, optional): also send ``people_msgs/People`` here
            (ProxemicLayer's default is ``/people``).
        domain_id (int): the DDS domain (ROS_DOMAIN_ID).
        loopback (bool): keep the DDS traffic on this machine (:func:`.dds.loopback_config`).
        frame_id (str): frame of the grid and the markers.
        layer (SocialCostmap, optional): the cost layer of :meth:`update`
            (default as CostmapWriter's: 0.1 m/s still-threshold).
        static_map (np.ndarray, optional): ``(height, width)`` uint8 costs.
        every (int): :meth:`update` makes a map when at least this many frames
            passed since the last one (1: every event).
        full_every (int): a full grid every this many maps, updates between
            (1: full grids only).
        stamp_origin (float, optional): seconds added to the event time for
            the stamps; default: wall clock at the first map minus its time.
        ankle_thr, kp_thr (float): ankle score for the foot point, keypoint
            score for a skeleton bone.
        velocity_window_s, forget_s (float): as in CostmapWriter.
    """

    def __init__(self, grid: GridSpec, camera: Optional[GroundCamera] = None, *,
                 bag: Optional[str] = None, publish: bool = False,
                 topic: str = DEFAULT_GRID_TOPIC, people_topic: Optional[str] = None,
                 domain_id: int = 0, loopback: bool = False,
                 frame_id: str = 'map', layer: Optional[SocialCostmap] = None, static_map=None,
                 every: int = 1, full_every: int = 10, stamp_origin: Optional[float] = None,
                 ankle_thr: float = 0.3, kp_thr: float = 0.3, velocity_window_s: float = 1.0,
                 forget_s: float = 2.0):
        if bag is None and not publish:
            raise InputError('Ros2Sink: expected a bag path, publish=True, or both')
        if int(every) < 1 or int(full_every) < 1:
            raise InputError(f'Ros2Sink: every and full_every must be >= 1, got {every}, '
                             f'{full_every}')
        if not topic.startswith('/'):
            topic = '/' + topic
        if people_topic and not people_topic.startswith('/'):
            people_topic = '/' + people_topic
        self.grid, self.camera, self.frame_id = grid, camera, frame_id
        self.layer = layer if layer is not None else SocialCostmap(speed_threshold=0.1)
        self.static_map, self.every, self.full_every = static_map, int(every), int(full_every)
        self.stamp_origin = stamp_origin
        self.ankle_thr, self.kp_thr = ankle_thr, kp_thr
        self.topics = sink_topics(topic, people_topic)
        self.floor = FloorTracks(velocity_window_s, forget_s, self.layer.speed_threshold)
        self.sent = {t: 0 for t in self.topics}   # messages sent, per type
        self.people = []                          # TrackedPerson of the last event
        self._occ = None
        self._maps = 0
        self._shown = set()
        self._last_map = None
        self.bag = self.publisher = None
        try:
            if bag is not None:
                from .bag import BagWriter
                self.bag = BagWriter(bag)
                for typename, name in self.topics.items():
                    self.bag.add_topic(name, typename)
            if publish:
                from .dds import DdsPublisher
                self.publisher = DdsPublisher(self.topics, domain_id=domain_id,
                                              loopback=loopback)
        except BaseException:
            if self.bag is not None:
                self.bag.abort()
            self.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _send(self, typename, msg, t_ns):
        data = serialize(msg, typename)
        if self.bag is not None:
            self.bag.write(self.topics[typename], data, t_ns)
        if self.publisher is not None:
            self.publisher.write(self.topics[typename], data)
        self.sent[typename] += 1

    def write(self, cost: np.ndarray, people: Iterable[TrackedPerson] = (), t: float = 0.0,
              stamp: Optional['Time'] = None):
        """Send one map: the grid (full or its changed window), the people's markers and
        (with ``people_topic``) the People.

        Args:
            cost (np.ndarray): ``(height, width)`` uint8 nav2 costs on the grid.
            people (iterable of TrackedPerson): the people on the floor.
            t (float): the frame's time, s (stamp = ``stamp_origin + t``).
            stamp (Time, optional): the exact stamp instead (the image's).
        """
        people = list(people)
        if stamp is None:
            if self.stamp_origin is None:
                self.stamp_origin = _time.time() - float(t)
            stamp = stamp_from_seconds(self.stamp_origin + float(t))
        t_ns = stamp_ns(stamp)
        msg = occupancy_grid(cost, self.grid, stamp, self.frame_id)
        occ = msg.data.reshape(self.grid.shape)
        if self._occ is None or self._maps % self.full_every == 0:
            self._send(GRID_TYPE, msg, t_ns)
        else:
            upd = grid_update(self._occ, occ, stamp, self.frame_id)
            if upd is not None:
                self._send(UPDATE_TYPE, upd, t_ns)
        self._occ, self._maps = occ, self._maps + 1
        markers, self._shown = people_markers(people, stamp, self.frame_id, self._shown)
        if markers.markers:
            self._send(MARKERS_TYPE, markers, t_ns)
        if PEOPLE_TYPE in self.topics:
            # sent with every map, empty too: ProxemicLayer clears people who left
            self._send(PEOPLE_TYPE, people_message(people, stamp, self.frame_id), t_ns)

    def _track(self, event):
        try:
            frame, t = int(event['frame']), float(event['time'])
            tracks = event['tracks']
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f'Ros2Sink: event needs frame (int), time (s) and tracks ({e})') \
                from None
        people = []
        for tr in tracks:
            try:
                tid = int(tr['id'])
                kp, sc = tr.get('keypoints'), tr.get('scores')
                uv = foot_point(tr['bbox'], kp, sc, self.ankle_thr)
            except (KeyError, TypeError, ValueError) as e:
                raise InputError(f'Ros2Sink: frame {frame}: track needs id and bbox ({e})') \
                    from None
            xy = self.camera.image_to_ground(uv)
            if not np.isfinite(xy).all():
                continue
            v, heading = self.floor.step(tid, t, xy)
            skeleton = None if kp is None or sc is None else self._stand_up(uv, xy, kp, sc)
            # the track's score: its pose's mean keypoint score (mmpose's
            # instance score; the event carries no box score)
            score = float(np.mean(sc)) if sc is not None and len(sc) else 1.0
            people.append(TrackedPerson(tid, float(xy[0]), float(xy[1]), heading,
                                        float(math.hypot(v[0], v[1])), tr.get('action'),
                                        tr.get('action_prob'), skeleton, float(v[0]),
                                        float(v[1]), score))
        self.floor.forget(t)
        return frame, t, people

    def _stand_up(self, uv, xy, keypoints, scores):
        """``(17, 2)`` image keypoints -> ``(17, 3)`` floor-frame points (module doc), or None."""
        kp = np.asarray(keypoints, np.float64)[:, :2]
        # one image pixel to the right of the foot point, on the floor: the
        # direction across the line of sight and the metres per pixel there
        across = self.camera.image_to_ground(np.asarray(uv, np.float64) + (1.0, 0.0)) - xy
        scale = float(np.hypot(*across))
        if not np.isfinite(scale) or scale == 0.0:
            return None
        pts = np.empty((len(kp), 3))
        pts[:, :2] = xy + np.outer(kp[:, 0] - uv[0], across)
        pts[:, 2] = (uv[1] - kp[:, 1]) * scale
        pts[np.asarray(scores, np.float64).reshape(-1)[:len(kp)] < self.kp_thr] = np.nan
        return pts

    def update(self, event: dict) -> Optional[np.ndarray]:
        """Consume one ActionStream event; send a map every ``every`` frames.

        Returns:
            np.ndarray or None: the ``(height, width)`` uint8 costmap sent, if any.
        """
        if self.camera is None:
            raise InputError('Ros2Sink.update needs a camera (GroundCamera) for floor positions')
        frame, t, people = self._track(event)
        self.people = people
        if self._last_map is not None and frame - self._last_map < self.every:
            return None
        self._last_map = frame
        cost = self.layer([_costmap_person(p) for p in people], self.grid, self.static_map)
        self.write(cost, people, t, _event_stamp(event))
        return cost

    def close(self):
        """Finish the bag (rename it into place) and leave the DDS domain. Safe to call twice."""
        self._finish(abort=False)

    def abort(self):
        """Discard the bag (no file at its path) and leave the DDS domain: a run that
        failed leaves no bag that looks finished. Safe to call twice, and after close()."""
        self._finish(abort=True)

    def _finish(self, abort):
        bag, pub, self.bag, self.publisher = self.bag, self.publisher, None, None
        try:
            if bag is not None:
                bag.abort() if abort else bag.close()
        finally:
            if pub is not None:
                pub.close()
