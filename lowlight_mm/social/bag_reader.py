"""rosbag2 reading, no ROS install: MCAP and sqlite3 storage, and camera frames in stamp order.

:class:`BagReader` opens what ``ros2 bag`` writes:

* one ``x.mcap`` file (rosbag2_storage_mcap; read with the ``mcap`` package);
* one ``x.db3`` file (rosbag2_storage_default, sqlite3: the ``topics`` and
  ``messages`` tables, read with Python's ``sqlite3``);
* a bag folder: its ``metadata.yaml`` names the storage and the files
  (without one, the folder's ``*.mcap`` or ``*.db3`` files in name order).

A bag whose files were compressed whole (``compression_mode: file``) is
refused by name: ``ros2 bag decompress`` undoes it. MCAP's own chunk
compression (zstd, lz4) is read as is.

:func:`stamp_ordered` gives a topic's messages in header-stamp order (every
message, none dropped: the offline replay of a night run). It reads the bag
twice: first only each message's stamp (the ``std_msgs/Header`` that Image,
CompressedImage and CameraInfo begin with, 8 bytes after the CDR header),
then the messages, holding back only those that arrive before an earlier
stamp is due, so memory grows with how far a message is out of order, not
with the bag's length. The messages whose stamp is below one already seen
are counted (:attr:`StampOrder.out_of_order`).
"""
import dataclasses
import glob
import os.path as osp
import sqlite3
import struct
from typing import Dict, Iterator, List, Optional, Tuple

import numpy as np

from ..utils.cli import InputError

__all__ = ['BagReader', 'StampOrder', 'header_stamp_ns', 'stamp_ordered']


class BagReader:
    """Topics and raw CDR messages of a rosbag2 (module doc).

    Args:
        path (str): an ``.mcap`` or ``.db3`` file, or a rosbag2 folder.

    Attributes:
        storage (str): ``'mcap'`` or ``'sqlite3'``.
        files (list[str]): the storage files, in order.
    """

    def __init__(self, path: str):
        self.path = path
        if osp.isdir(path):
            self.storage, self.files = _folder_files(path)
        elif osp.isfile(path):
            ext = osp.splitext(path)[1]
            if ext not in ('.mcap', '.db3'):
                raise InputError(f'{path}: a rosbag2 is an .mcap or .db3 file or a bag folder, '
                                 f'got a {ext or "extensionless"} file')
            self.storage, self.files = ('mcap' if ext == '.mcap' else 'sqlite3'), [path]
        else:
            raise InputError(f'{path}: no such bag (file or folder)')
        self._topics = None

    def topics(self) -> Dict[str, str]:
        """Topic name -> ROS type name, over all files."""
        if self._topics is None:
            topics = {}
            for f in self.files:
                topics.update(_mcap_topics(f) if self.storage == 'mcap' else _sqlite_topics(f))
            self._topics = topics
        return dict(self._topics)

    def topic_type(self, topic: str, expected=None) -> str:
        """The type of ``topic``; an error listing the bag's topics when it has none.

        Args:
            topic (str): the topic name.
            expected (sequence of str, optional): the types accepted.
        """
        topics = self.topics()
        if topic not in topics:
            listed = ', '.join(f'{t} ({ty})' for t, ty in sorted(topics.items())) or 'none'
            raise InputError(f'{self.path}: no topic {topic} in the bag; its topics: {listed}')
        if expected and topics[topic] not in expected:
            raise InputError(f'{self.path}: topic {topic} is {topics[topic]}, expected one of '
                             f'{", ".join(expected)}')
        return topics[topic]

    def messages(self, topic: str) -> Iterator[Tuple[int, bytes]]:
        """``(log time ns, CDR bytes)`` of a topic's messages, in storage order."""
        self.topic_type(topic)
        for f in self.files:
            if self.storage == 'mcap':
                yield from _mcap_messages(f, topic)
            else:
                yield from _sqlite_messages(f, topic)

    def count(self, topic: str) -> int:
        """Number of messages on ``topic`` (a pass over the bag)."""
        return sum(1 for _ in self.messages(topic))


def _folder_files(folder):
    meta = osp.join(folder, 'metadata.yaml')
    if osp.isfile(meta):
        import yaml
        try:
            with open(meta, encoding='utf-8') as f:
                info = yaml.safe_load(f)['rosbag2_bagfile_information']
        except (OSError, yaml.YAMLError, KeyError, TypeError) as e:
            raise InputError(f'{meta}: not a rosbag2 metadata.yaml ({e})') from None
        storage = str(info.get('storage_identifier', ''))
        if storage not in ('mcap', 'sqlite3'):
            raise InputError(f'{meta}: storage {storage!r} is not readable here; expected mcap '
                             'or sqlite3')
        if info.get('compression_format') and info.get('compression_mode') == 'FILE':
            raise InputError(f'{folder}: its files are compressed whole '
                             f'({info["compression_format"]}); run `ros2 bag decompress` first')
        files = [osp.join(folder, p) for p in info.get('relative_file_paths') or []]
        missing = [p for p in files if not osp.isfile(p)]
        if missing or not files:
            raise InputError(f'{meta}: the bag file(s) {missing or "(none listed)"} are missing')
        return storage, files
    for ext, storage in (('mcap', 'mcap'), ('db3', 'sqlite3')):
        files = sorted(glob.glob(osp.join(folder, f'*.{ext}')))
        if files:
            return storage, files
    raise InputError(f'{folder}: not a rosbag2 folder (no metadata.yaml, .mcap or .db3 file)')


def _mcap_reader(f):
    try:
        from mcap.reader import make_reader
    except ImportError:
        raise InputError('reading an MCAP bag needs the mcap package (pip install mcap; see '
                         'requirements/optional.txt)') from None
    return make_reader(f)


def _mcap_topics(path):
    from mcap.exceptions import McapError
    try:
        with open(path, 'rb') as f:
            r = _mcap_reader(f)
            summary = r.get_summary()
            if summary is None:  # no summary section (a bag cut short): scan it
                chans = {}
                for schema, ch, _ in r.iter_messages(log_time_order=False):
                    chans[ch.topic] = schema.name if schema else ''
                return chans
            return {ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id else ''
                    for ch in summary.channels.values()}
    except (McapError, struct.error, ValueError) as e:
        raise InputError(f'{path}: not a readable MCAP file ({type(e).__name__}: {e})') from None


def _mcap_messages(path, topic):
    from mcap.exceptions import McapError
    try:
        with open(path, 'rb') as f:
            for _, _, msg in _mcap_reader(f).iter_messages(topics=[topic], log_time_order=False):
                yield msg.log_time, msg.data
    except (McapError, struct.error, ValueError) as e:
        raise InputError(f'{path}: MCAP read failed ({type(e).__name__}: {e})') from None


def _sqlite(path):
    try:
        con = sqlite3.connect(f'file:{osp.abspath(path)}?mode=ro', uri=True)
        con.execute('SELECT id, name, type FROM topics LIMIT 1')
        return con
    except sqlite3.Error as e:
        raise InputError(f'{path}: not a rosbag2 sqlite3 file ({e})') from None


def _sqlite_topics(path):
    con = _sqlite(path)
    try:
        return {name: ty for name, ty in con.execute('SELECT name, type FROM topics')}
    finally:
        con.close()


def _sqlite_messages(path, topic):
    con = _sqlite(path)
    try:
        row = con.execute('SELECT id FROM topics WHERE name = ?', (topic,)).fetchone()
        if row is None:
            return
        for t, data in con.execute('SELECT timestamp, data FROM messages WHERE topic_id = ? '
                                   'ORDER BY id', (row[0],)):
            yield int(t), bytes(data)
    except sqlite3.Error as e:
        raise InputError(f'{path}: sqlite3 read failed ({e})') from None
    finally:
        con.close()


def header_stamp_ns(data: bytes, where: str = 'message') -> int:
    """The ``header.stamp`` (ns) of CDR bytes of a type that begins with ``std_msgs/Header``."""
    if len(data) < 12 or bytes(data[:2]) != b'\x00\x01':
        raise InputError(f'{where}: not little-endian CDR with a header ({len(data)} bytes, '
                         f'starting {bytes(data[:4]).hex()})')
    sec, nsec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nsec


@dataclasses.dataclass
class StampOrder:
    """What :func:`stamp_ordered` found: ``count`` messages, ``out_of_order`` of them
    stamped before an earlier message, ``max_held`` the most held back at once."""

    count: int = 0
    out_of_order: int = 0
    max_held: int = 0


def stamp_ordered(reader: BagReader, topic: str, order: Optional[StampOrder] = None
                  ) -> Iterator[Tuple[int, bytes]]:
    """``(stamp ns, CDR bytes)`` of every message on ``topic``, in header-stamp order.

    Equal stamps keep their storage order. ``order`` (a :class:`StampOrder`)
    is filled by the first pass, before the first message is yielded.
    """
    order = StampOrder() if order is None else order
    stamps: List[int] = []
    where = f'{reader.path}: {topic}'
    for _, data in reader.messages(topic):
        stamps.append(header_stamp_ns(data, f'{where} message {len(stamps)}'))
    st = np.asarray(stamps, np.int64)
    order.count = len(st)
    if len(st) > 1:
        order.out_of_order = int((st[1:] < np.maximum.accumulate(st)[:-1]).sum())
    rank = np.argsort(st, kind='stable')   # rank[k]: storage position of the k-th to yield
    held: Dict[int, bytes] = {}
    k = 0
    for pos, (_, data) in enumerate(reader.messages(topic)):
        if pos >= len(st):
            raise InputError(f'{where}: the bag changed while it was read')
        held[pos] = data
        order.max_held = max(order.max_held, len(held))
        while k < len(rank) and int(rank[k]) in held:
            p = int(rank[k])
            yield int(st[p]), held.pop(p)
            k += 1
    if k != len(rank):
        raise InputError(f'{where}: the bag changed while it was read')
