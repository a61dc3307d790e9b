"""ROS 2 messages without a ROS install: definitions, CDR bytes, rosbag2 schemas.

Each message type is its ROS 2 ``.msg`` definition (Humble and later; the
text of the ROS packages, comments left out), and that one text gives

* a Python dataclass per type (:data:`MSG`, e.g. ``MSG['nav_msgs/msg/OccupancyGrid']``,
  or the names below), its fields named and defaulted as in ROS;
* :func:`serialize`: ROS 2's CDR bytes (what rmw puts on the wire and rosbag2
  stores): the 4-byte encapsulation header ``00 01 00 00`` (plain CDR,
  little-endian), then the fields in order, each primitive aligned to its own
  size counted from after the header (8-byte types to 8: XCDR1, as ROS 2
  uses), strings as ``uint32`` length with the NUL + bytes + NUL, sequences as
  ``uint32`` count + elements;
* :func:`msgdef`: the ``ros2msg`` schema text rosbag2 writes into MCAP (the
  type's text, then each dependency under a ``MSG: pkg/Type`` line);
* :func:`idl_type`: a Cyclone DDS ``IdlStruct`` named as rmw_cyclonedds names
  it (``nav_msgs::msg::dds_::OccupancyGrid_``), imported only when asked for.

* :func:`deserialize`: those bytes back to a message (the node's input:
  camera images from DDS and bags), primitive sequences as read-only numpy
  views of the bytes.

Types: ``builtin_interfaces`` Time, Duration; ``std_msgs`` Header, ColorRGBA;
``geometry_msgs`` Point, Quaternion, Pose, Vector3; ``nav_msgs`` MapMetaData,
OccupancyGrid; ``map_msgs`` OccupancyGridUpdate; ``sensor_msgs`` Image,
CompressedImage, RegionOfInterest, CameraInfo; ``visualization_msgs``
UVCoordinate, MeshFile (parts of Marker since Humble), Marker, MarkerArray;
``people_msgs`` Person, People (wg-perception/people, ROS 2 branch: what
social_navigation_layers' ProxemicLayer and nav2_social_costmap_plugin read).

The topic names the node and :class:`.ros2.Ros2Sink` use, and the suffixes of
a grid topic's updates and markers, are defined here once (:data:`GRID_TYPE`
and the rest below), beside the types.

Sequence fields take a list, or for primitive element types any array-like
(numpy arrays are written with one copy, which keeps a 400x400 grid well
under a millisecond). Pure stdlib + numpy.
"""
import dataclasses
import struct
from typing import Dict, List, Tuple

import numpy as np

from ..utils.cli import InputError

__all__ = ['MSG', 'serialize', 'deserialize', 'msgdef', 'idl_type', 'dds_type_name',
           'ros_type_name',
           'stamp_from_seconds', 'stamp_from_ns', 'stamp_ns', 'Time', 'Duration', 'Header', 'ColorRGBA', 'Point',
           'Quaternion', 'Pose', 'Vector3', 'MapMetaData', 'OccupancyGrid',
           'OccupancyGridUpdate', 'Image', 'CompressedImage', 'RegionOfInterest', 'CameraInfo',
           'UVCoordinate', 'MeshFile', 'Marker', 'MarkerArray', 'Person', 'People', 'GRID_TYPE',
           'UPDATE_TYPE', 'MARKERS_TYPE', 'PEOPLE_TYPE', 'IMAGE_TYPE', 'COMPRESSED_TYPE',
           'CAMERA_INFO_TYPE', 'UPDATES_SUFFIX', 'PEOPLE_SUFFIX', 'DEFAULT_GRID_TOPIC',
           'DEFAULT_PEOPLE_TOPIC', 'sink_topics']

# The .msg texts of the ROS 2 packages (Humble..Jazzy), without comments.
DEFINITIONS: Dict[str, str] = {
    'builtin_interfaces/msg/Time': 'int32 sec\nuint32 nanosec\n',
    'builtin_interfaces/msg/Duration': 'int32 sec\nuint32 nanosec\n',
    'std_msgs/msg/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    'std_msgs/msg/ColorRGBA': 'float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n',
    'geometry_msgs/msg/Point': 'float64 x\nfloat64 y\nfloat64 z\n',
    'geometry_msgs/msg/Quaternion': 'float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n',
    'geometry_msgs/msg/Pose': 'Point position\nQuaternion orientation\n',
    'geometry_msgs/msg/Vector3': 'float64 x\nfloat64 y\nfloat64 z\n',
    'nav_msgs/msg/MapMetaData': ('builtin_interfaces/Time map_load_time\nfloat32 resolution\n'
                                 'uint32 width\nuint32 height\ngeometry_msgs/Pose origin\n'),
    'nav_msgs/msg/OccupancyGrid': 'std_msgs/Header header\nMapMetaData info\nint8[] data\n',
    'map_msgs/msg/OccupancyGridUpdate': ('std_msgs/Header header\nint32 x\nint32 y\n'
                                         'uint32 width\nuint32 height\nint8[] data\n'),
    'sensor_msgs/msg/Image': ('std_msgs/Header header\nuint32 height\nuint32 width\n'
                              'string encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n'),
    'sensor_msgs/msg/CompressedImage': 'std_msgs/Header header\nstring format\nuint8[] data\n',
    'sensor_msgs/msg/RegionOfInterest': ('uint32 x_offset\nuint32 y_offset\nuint32 height\n'
                                         'uint32 width\nbool do_rectify\n'),
    'sensor_msgs/msg/CameraInfo': ('std_msgs/Header header\nuint32 height\nuint32 width\n'
                                   'string distortion_model\nfloat64[] d\nfloat64[9] k\n'
                                   'float64[9] r\nfloat64[12] p\nuint32 binning_x\n'
                                   'uint32 binning_y\nRegionOfInterest roi\n'),
    'visualization_msgs/msg/UVCoordinate': 'float32 u\nfloat32 v\n',
    'visualization_msgs/msg/MeshFile': 'string filename\nuint8[] data\n',
    'visualization_msgs/msg/Marker': (
        'int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n'
        'int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n'
        'int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n'
        'int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n'
        'std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n'
        'geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n'
        'builtin_interfaces/Duration lifetime\nbool frame_locked\n'
        'geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n'
        'string texture_resource\nsensor_msgs/CompressedImage texture\n'
        'UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n'
        'MeshFile mesh_file\nbool mesh_use_embedded_materials\n'),
    'visualization_msgs/msg/MarkerArray': 'Marker[] markers\n',
    # wg-perception/people, branch ros2: people_msgs/msg/Person.msg and People.msg
    'people_msgs/msg/Person': ('string name\ngeometry_msgs/Point position\n'
                               'geometry_msgs/Point velocity\nfloat64 reliability\n'
                               'string[] tagnames\nstring[] tags\n'),
    'people_msgs/msg/People': 'std_msgs/Header header\npeople_msgs/Person[] people\n',
}

GRID_TYPE = 'nav_msgs/msg/OccupancyGrid'
UPDATE_TYPE = 'map_msgs/msg/OccupancyGridUpdate'
MARKERS_TYPE = 'visualization_msgs/msg/MarkerArray'
PEOPLE_TYPE = 'people_msgs/msg/People'
IMAGE_TYPE = 'sensor_msgs/msg/Image'
COMPRESSED_TYPE = 'sensor_msgs/msg/CompressedImage'
CAMERA_INFO_TYPE = 'sensor_msgs/msg/CameraInfo'
# a grid topic T has its updates on T + UPDATES_SUFFIX (nav2's StaticLayer
# name for them) and its markers on T + PEOPLE_SUFFIX
UPDATES_SUFFIX = '_updates'
PEOPLE_SUFFIX = '_people'
DEFAULT_GRID_TOPIC = '/social_costmap'
# social_navigation_layers' ProxemicLayer subscribes to /people
DEFAULT_PEOPLE_TOPIC = '/people'


def sink_topics(grid_topic: str, people_topic=None) -> Dict[str, str]:
    """ROS type -> topic of what a sink on ``grid_topic`` sends (the People topic
    only when ``people_topic`` is given)."""
    topics = {GRID_TYPE: grid_topic, UPDATE_TYPE: grid_topic + UPDATES_SUFFIX,
              MARKERS_TYPE: grid_topic + PEOPLE_SUFFIX}
    if people_topic:
        topics[PEOPLE_TYPE] = people_topic
    return topics

# name: (struct format, size); alignment = size (CDR)
_PRIMITIVES = {'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'int8': ('b', 1),
               'uint8': ('B', 1), 'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4),
               'uint32': ('I', 4), 'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4),
               'float64': ('d', 8)}
_DTYPES = {'bool': '?', 'byte': 'u1', 'char': 'u1', 'int8': 'i1', 'uint8': 'u1', 'int16': '<i2',
           'uint16': '<u2', 'int32': '<i4', 'uint32': '<u4', 'int64': '<i8', 'uint64': '<u8',
           'float32': '<f4', 'float64': '<f8'}


@dataclasses.dataclass(frozen=True)
class _Field:
    name: str
    base: str        # primitive name, 'string', or a full type name 'pkg/msg/Type'
    sequence: bool   # T[] or T[N]
    default: object  # a .msg default value (primitives only), else None
    length: int = None  # N of a fixed-size array T[N] (no count on the wire), else None


def _parse(typename: str, text: str) -> Tuple[List[_Field], Dict[str, object]]:
    """A .msg text -> (fields, constants); type names resolved to 'pkg/msg/Type'."""
    pkg = typename.split('/')[0]
    fields, consts = [], {}
    for line in text.splitlines():
        line = line.split('#')[0].strip()
        if not line:
            continue
        ftype, rest = line.split(None, 1)
        if '=' in rest:
            name, value = (s.strip() for s in rest.split('=', 1))
            consts[name] = float(value) if 'float' in ftype else int(value)
            continue
        parts = rest.split()
        base, length = _array(ftype)
        seq = base != ftype
        if '[' in base or '<' in base:
            raise InputError(f'{typename}: field type {ftype!r} is not supported (expected T, '
                             'T[] or T[N])')
        if base not in _PRIMITIVES and base != 'string':
            p, t = base.split('/') if '/' in base else (pkg, base)
            base = f'{p}/msg/{t}'
        default = None
        if len(parts) > 1:
            default = float(parts[1]) if 'float' in base else int(parts[1])
        fields.append(_Field(parts[0], base, seq, default, length))
    return fields, consts


def _array(ftype):
    """'T[]' -> ('T', None); 'T[9]' -> ('T', 9); 'T' -> ('T', None)."""
    if ftype.endswith(']') and '[' in ftype:
        base, n = ftype[:-1].split('[', 1)
        if n == '':
            return base, None
        if n.isdigit():
            return base, int(n)
    return ftype, None


FIELDS: Dict[str, List[_Field]] = {}
MSG: Dict[str, type] = {}


def _make_class(typename: str):
    fields, consts = _parse(typename, DEFINITIONS[typename])
    FIELDS[typename] = fields
    specs = []
    for f in fields:
        if f.length is not None:
            zero = 0.0 if 'float' in f.base else 0
            d = dataclasses.field(default_factory=lambda n=f.length, z=zero: [z] * n)
        elif f.sequence:
            d = dataclasses.field(default_factory=list)
        elif f.base in _PRIMITIVES:
            zero = False if f.base == 'bool' else (0.0 if 'float' in f.base else 0)
            d = dataclasses.field(default=zero if f.default is None else f.default)
        elif f.base == 'string':
            d = dataclasses.field(default='')
        else:
            d = dataclasses.field(default_factory=MSG[f.base])
        specs.append((f.name, object, d))
    cls = dataclasses.make_dataclass(typename.rsplit('/', 1)[1], specs,
                                     namespace=dict(consts, __msgtype__=typename))
    cls.__module__ = __name__
    cls.__doc__ = f'ROS 2 ``{typename}``::\n\n    ' + DEFINITIONS[typename].replace('\n', '\n    ')
    MSG[typename] = cls


for _t in DEFINITIONS:  # dependencies come first in DEFINITIONS
    _make_class(_t)

Time = MSG['builtin_interfaces/msg/Time']
Duration = MSG['builtin_interfaces/msg/Duration']
Header = MSG['std_msgs/msg/Header']
ColorRGBA = MSG['std_msgs/msg/ColorRGBA']
Point = MSG['geometry_msgs/msg/Point']
Quaternion = MSG['geometry_msgs/msg/Quaternion']
Pose = MSG['geometry_msgs/msg/Pose']
Vector3 = MSG['geometry_msgs/msg/Vector3']
MapMetaData = MSG['nav_msgs/msg/MapMetaData']
OccupancyGrid = MSG['nav_msgs/msg/OccupancyGrid']
OccupancyGridUpdate = MSG['map_msgs/msg/OccupancyGridUpdate']
Image = MSG['sensor_msgs/msg/Image']
CompressedImage = MSG['sensor_msgs/msg/CompressedImage']
RegionOfInterest = MSG['sensor_msgs/msg/RegionOfInterest']
CameraInfo = MSG['sensor_msgs/msg/CameraInfo']
UVCoordinate = MSG['visualization_msgs/msg/UVCoordinate']
MeshFile = MSG['visualization_msgs/msg/MeshFile']
Marker = MSG['visualization_msgs/msg/Marker']
MarkerArray = MSG['visualization_msgs/msg/MarkerArray']
Person = MSG['people_msgs/msg/Person']
People = MSG['people_msgs/msg/People']


# ----------------------------------------------------------------------------
# CDR
# ----------------------------------------------------------------------------
class _Writer:
    """Little-endian CDR as a list of pieces; ``pos`` counts from after the header.

    Pieces joined once at the end: growing one bytearray by a 160 kB grid
    costs a reallocation and copy that is 60x the join.
    """

    __slots__ = ('parts', 'pos')

    def __init__(self):
        self.parts = [b'\x00\x01\x00\x00']  # CDR_LE, options 0
        self.pos = 0

    def align(self, n):
        pad = -self.pos % n
        if pad:
            self.parts.append(b'\x00' * pad)
            self.pos += pad

    def raw(self, b):
        self.parts.append(b)
        self.pos += len(b)

    def prim(self, kind, v):
        fmt, size = _PRIMITIVES[kind]
        self.align(size)
        try:
            self.raw(struct.pack('<' + fmt, v))
        except struct.error as e:
            raise InputError(f'CDR: {v!r} is not a valid {kind} ({e})') from None

    def string(self, s):
        b = s.encode('utf-8')
        self.prim('uint32', len(b) + 1)
        self.raw(b + b'\x00')


def _write(w: _Writer, typename: str, msg):
    for f in FIELDS[typename]:
        v = getattr(msg, f.name)
        if not f.sequence:
            if f.base in _PRIMITIVES:
                w.prim(f.base, v)
            elif f.base == 'string':
                w.string(v)
            else:
                _write(w, f.base, v)
        elif f.base in _PRIMITIVES:
            src = np.asarray(v)
            a = np.ascontiguousarray(src, dtype=_DTYPES[f.base]).reshape(-1)
            if src.dtype != a.dtype and a.size and not np.array_equal(a, src.reshape(-1)):
                raise InputError(f'CDR: {typename}.{f.name} holds values that are not '
                                 f'{f.base}')
            if f.length is None:
                w.prim('uint32', a.size)
            elif a.size != f.length:
                raise InputError(f'CDR: {typename}.{f.name} is {f.base}[{f.length}], got '
                                 f'{a.size} values')
            if a.size:
                w.align(a.itemsize)
                w.raw(a.data.cast('B'))
        else:
            if f.length is None:
                w.prim('uint32', len(v))
            elif len(v) != f.length:
                raise InputError(f'CDR: {typename}.{f.name} is {f.base}[{f.length}], got '
                                 f'{len(v)} values')
            for item in v:
                if f.base == 'string':
                    w.string(item)
                else:
                    _write(w, f.base, item)


def serialize(msg, typename: str = None) -> bytes:
    """ROS 2 CDR bytes of a message (header included), as rmw and rosbag2 hold them.

    Args:
        msg: an instance of one of this module's message classes.
        typename (str, optional): its ROS type name; default ``msg.__msgtype__``.

    Returns:
        bytes: encapsulation header + little-endian CDR body.
    """
    typename = typename or getattr(msg, '__msgtype__', None)
    if typename not in FIELDS:
        raise InputError(f'CDR: expected a message of one of {sorted(FIELDS)}, got '
                         f'{type(msg).__name__}')
    w = _Writer()
    _write(w, typename, msg)
    return b''.join(w.parts)


class _Reader:
    """Little-endian CDR reader; ``pos`` counts from after the 4-byte header."""

    __slots__ = ('buf', 'pos', 'typename')

    def __init__(self, data, typename):
        self.buf, self.pos, self.typename = memoryview(data)[4:], 0, typename

    def need(self, n, what):
        if self.pos + n > len(self.buf):
            raise InputError(f'CDR: {self.typename} message is truncated ({len(self.buf) + 4} '
                             f'bytes; {what} needs {n} bytes at offset {self.pos + 4})')

    def align(self, n):
        self.pos += -self.pos % n

    def prim(self, kind):
        fmt, size = _PRIMITIVES[kind]
        self.align(size)
        self.need(size, kind)
        v = struct.unpack_from('<' + fmt, self.buf, self.pos)[0]
        self.pos += size
        return v

    def string(self):
        n = self.prim('uint32')
        self.need(n, 'a string')
        b = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        try:
            return b[:-1].decode('utf-8') if n else ''
        except UnicodeDecodeError:
            raise InputError(f'CDR: {self.typename} holds a string that is not UTF-8') from None

    def array(self, kind, n):
        dt = np.dtype(_DTYPES[kind])
        if n:
            self.align(dt.itemsize)
        self.need(n * dt.itemsize, f'{n} x {kind}')
        a = np.frombuffer(self.buf, dt, n, self.pos)
        self.pos += n * dt.itemsize
        return a


def _read(r: _Reader, typename: str):
    values = {}
    for f in FIELDS[typename]:
        if not f.sequence:
            if f.base in _PRIMITIVES:
                v = r.prim(f.base)
            elif f.base == 'string':
                v = r.string()
            else:
                v = _read(r, f.base)
        else:
            n = r.prim('uint32') if f.length is None else f.length
            if f.base in _PRIMITIVES:
                v = r.array(f.base, n)
            elif f.base == 'string':
                v = [r.string() for _ in range(n)]
            else:
                v = [_read(r, f.base) for _ in range(n)]
        values[f.name] = v
    return MSG[typename](**values)


def deserialize(data: bytes, typename: str):
    """A message from its ROS 2 CDR bytes (little-endian plain CDR, as rmw sends them).

    Args:
        data (bytes): encapsulation header + CDR body (trailing padding allowed).
        typename (str): its ROS type name, e.g. ``'sensor_msgs/msg/Image'``.

    Returns:
        An instance of ``MSG[typename]``; primitive sequences are read-only
        ``(n,)`` numpy views of ``data`` (an image's pixels are not copied).
    """
    if typename not in FIELDS:
        raise InputError(f'CDR: no message definition for {typename!r}; expected one of '
                         f'{sorted(FIELDS)}')
    if len(data) < 4:
        raise InputError(f'CDR: a {typename} message needs at least 4 bytes, got {len(data)}')
    head = bytes(data[:2])
    if head != b'\x00\x01':
        kind = {b'\x00\x00': 'big-endian CDR', b'\x00\x03': 'little-endian PL_CDR',
                b'\x00\x07': 'XCDR2'}.get(head, 'an unknown encapsulation')
        raise InputError(f'CDR: {typename} message is {kind} (header {head.hex()}); expected '
                         'little-endian plain CDR (00 01), what rmw sends on x86 and ARM')
    return _read(_Reader(data, typename), typename)


# ----------------------------------------------------------------------------
# rosbag2 schema text, DDS type names and IDL types
# ----------------------------------------------------------------------------
def _dependencies(typename, seen):
    for f in FIELDS[typename]:
        if f.base in FIELDS and f.base not in seen:
            seen.append(f.base)
            _dependencies(f.base, seen)
    return seen


def _text(typename):
    # the .msg lines, each type reference written out as 'pkg/Type' (rosbag2's
    # schemas, Foxglove and rosbags all resolve that form)
    pkg = typename.split('/')[0]
    lines = []
    for line in DEFINITIONS[typename].splitlines():
        ftype, rest = line.split(None, 1)
        base = _array(ftype)[0]
        if base not in _PRIMITIVES and base != 'string' and '/' not in base:
            ftype = f'{pkg}/{ftype}'
        lines.append(f'{ftype} {rest}')
    return '\n'.join(lines) + '\n'


def msgdef(typename: str) -> str:
    """The ``ros2msg`` schema text of a type: its fields, then every dependency's
    under a line of 80 ``=`` and ``MSG: pkg/Type``, as rosbag2's MCAP storage writes it."""
    if typename not in FIELDS:
        raise InputError(f'no message definition for {typename!r}; expected one of '
                         f'{sorted(FIELDS)}')
    parts = [_text(typename)]
    for dep in _dependencies(typename, []):
        parts.append('=' * 80 + '\nMSG: ' + dep.replace('/msg/', '/') + '\n' + _text(dep))
    return ''.join(parts)


def dds_type_name(typename: str) -> str:
    """The DDS type name rmw_cyclonedds gives a ROS type (``pkg::msg::dds_::Type_``)."""
    pkg, sub, name = typename.split('/')
    return f'{pkg}::{sub}::dds_::{name}_'


def ros_type_name(dds_name: str) -> str:
    """The ROS type of an rmw DDS type name (``pkg::msg::dds_::Type_`` -> ``pkg/msg/Type``);
    another name is returned as it is."""
    parts = dds_name.split('::')
    if len(parts) == 4 and parts[2] == 'dds_' and parts[3].endswith('_'):
        return f'{parts[0]}/{parts[1]}/{parts[3][:-1]}'
    return dds_name


_IDL: Dict[str, type] = {}


def idl_type(typename: str):
    """The Cyclone DDS ``IdlStruct`` of a type (XCDR1 layout equal to :func:`serialize`).

    Imports ``cyclonedds``; raises a one-line :class:`InputError` naming the
    package when it is missing.
    """
    if typename in _IDL:
        return _IDL[typename]
    try:
        from cyclonedds.idl import make_idl_struct, types
    except ImportError:
        raise InputError('live ROS 2 publishing needs the cyclonedds package '
                         '(pip install cyclonedds; see requirements/optional.txt)') from None
    prim = {'bool': bool, 'byte': types.uint8, 'char': types.uint8, 'int8': types.int8,
            'uint8': types.uint8, 'int16': types.int16, 'uint16': types.uint16,
            'int32': types.int32, 'uint32': types.uint32, 'int64': types.int64,
            'uint64': types.uint64, 'float32': types.float32, 'float64': types.float64,
            'string': str}
    fields = {}
    for f in FIELDS[typename]:
        t = prim[f.base] if f.base in prim else idl_type(f.base)
        if f.length is not None:
            t = types.array[t, f.length]
        elif f.sequence:
            t = types.sequence[t]
        fields[f.name] = t
    name = typename.replace('/', '_')
    _IDL[typename] = make_idl_struct(name, dds_type_name(typename), fields)
    return _IDL[typename]


def stamp_ns(stamp) -> int:
    """Nanoseconds since the epoch of a ``builtin_interfaces/Time`` (exact, an int)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_from_ns(ns: int) -> 'Time':
    """``builtin_interfaces/Time`` of ``ns`` nanoseconds since the epoch (exact)."""
    ns = int(ns)
    if ns < 0:
        raise InputError(f'ROS time must be >= 0 ns, got {ns}')
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_from_seconds(t: float) -> 'Time':
    """``builtin_interfaces/Time`` of ``t`` seconds (rounded to whole ns; negative is refused)."""
    ns = int(round(float(t) * 1e9))
    if ns < 0:
        raise InputError(f'ROS time must be >= 0 s, got {t}')
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
