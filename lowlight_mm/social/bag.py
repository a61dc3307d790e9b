"""rosbag2 recording in MCAP storage, from ready CDR bytes.

The file is laid out as rosbag2's MCAP storage plugin (``rosbag2_storage_mcap``)
writes it: profile ``ros2``; one schema per type, named ``pkg/msg/Type``, with
encoding ``ros2msg`` and the :func:`.ros2_msgs.msgdef` text; one channel per
topic with message encoding ``cdr`` and the publisher's QoS under
``offered_qos_profiles`` (what ``ros2 bag play`` re-offers: the grid stays
transient local); log and publish time the header stamp; and at the end a
``rosbag2`` metadata record holding the bag's ``serialized_metadata`` YAML.

Two outputs:

* ``x.mcap``: that one file (``ros2 bag play x.mcap`` from Iron on,
  Foxglove, ``rosbags``);
* any other path: a rosbag2 folder ``x/`` with ``x_0.mcap`` and
  ``metadata.yaml`` (what Humble's ``ros2 bag play x`` reads).

The file is written under a temporary name and renamed into place by
:meth:`BagWriter.close`, so a bag path never holds half a bag. Needs the
``mcap`` package (imported when a writer is made).
"""
import os
import os.path as osp
import shutil
import time
from typing import Dict, Optional

from ..fileio import atomic_write_text, owned_temp
from ..utils.cli import InputError
from .ros2_msgs import msgdef

__all__ = ['BagWriter', 'qos_yaml']

# rmw enum values (rmw/types.h): history 1 keep last; reliability 1 reliable,
# 2 best effort; durability 1 transient local, 2 volatile; liveliness 1 automatic.
_LATCHED = dict(history=1, depth=1, reliability=1, durability=1)
_VOLATILE = dict(history=1, depth=10, reliability=1, durability=2)


def qos_yaml(history=1, depth=1, reliability=1, durability=1) -> str:
    """One QoS profile in rosbag2's ``offered_qos_profiles`` YAML (durations 0: default)."""
    zero = '\n    sec: 0\n    nsec: 0'
    return (f'- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n'
            f'  durability: {durability}\n  deadline:{zero}\n  lifespan:{zero}\n'
            f'  liveliness: 1\n  liveliness_lease_duration:{zero}\n'
            '  avoid_ros_namespace_conventions: false')


def _escape(text):
    # a YAML double-quoted scalar: newlines as \n (a raw newline would fold to a space)
    return text.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n')


class BagWriter:
    """Write CDR messages into a rosbag2 MCAP bag (module doc).

    Args:
        path (str): ``x.mcap`` for one file, else a rosbag2 folder to create.
        compression (str): MCAP chunk compression, ``'zstd'``, ``'lz4'`` or
            ``'none'`` (rosbag2's MCAP default is zstd).
        chunk_size (int): bytes per chunk.
    """

    def __init__(self, path: str, compression: str = 'zstd', chunk_size: int = 1 << 20):
        try:
            from mcap.writer import CompressionType, Writer
        except ImportError:
            raise InputError('rosbag2 recording needs the mcap package (pip install mcap; '
                             'see requirements/optional.txt)') from None
        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}
        if compression not in kinds:
            raise InputError(f"bag compression must be one of {sorted(kinds)}, got "
                             f'{compression!r}')
        self.path = path
        self.folder = None if path.endswith('.mcap') else path
        if self.folder is not None:
            if osp.exists(self.folder):
                raise InputError(f'{self.folder}: a rosbag2 folder must not exist yet '
                                 '(ros2 bag record refuses it too)')
            name = osp.basename(osp.normpath(self.folder))
            self.file = osp.join(self.folder, f'{name}_0.mcap')
            target_dir = osp.dirname(osp.abspath(self.folder))
        else:
            self.file = path
            target_dir = osp.dirname(osp.abspath(path))
        os.makedirs(target_dir, exist_ok=True)
        from lowlight_mm import __version__
        self._w = self._f = None
        # named for this process, so a rerun after kill -9 sweeps it (fileio.owned_temp)
        self._tmp = owned_temp(target_dir, suffix='.mcap')
        try:
            self._f = open(self._tmp, 'wb')
            w = Writer(self._f, chunk_size=chunk_size, compression=kinds[compression])
            w.start(profile='ros2', library=f'lowlight_mm {__version__}')
        except BaseException:
            # the owner never gets this object (so cannot abort() it): clean up here
            self._discard()
            raise
        self._w = w
        self.compression = compression
        self.topics: Dict[str, dict] = {}
        self.start_ns: Optional[int] = None
        self.end_ns = 0
        self.bytes = 0  # CDR bytes written

    def add_topic(self, topic: str, typename: str, qos: Optional[str] = None):
        """Declare a topic of a :mod:`.ros2_msgs` type (``qos``: offered-QoS YAML;
        default transient local for the grid type, volatile for the others)."""
        if topic in self.topics:
            raise InputError(f'bag topic {topic} is declared twice')
        if qos is None:
            qos = qos_yaml(**(_LATCHED if typename == 'nav_msgs/msg/OccupancyGrid'
                              else _VOLATILE))
        schemas = {t['type']: t['schema'] for t in self.topics.values()}
        schema = schemas.get(typename)
        if schema is None:
            schema = self._w.register_schema(typename, 'ros2msg', msgdef(typename).encode())
        channel = self._w.register_channel(topic, 'cdr', schema,
                                           metadata={'offered_qos_profiles': qos})
        self.topics[topic] = dict(type=typename, schema=schema, channel=channel, qos=qos,
                                  count=0)

    def write(self, topic: str, data: bytes, t_ns: Optional[int] = None):
        """Append one CDR message (``t_ns``: log time, ns since the epoch; default now)."""
        if self._w is None:
            raise InputError(f'{self.path}: the bag is closed')
        if topic not in self.topics:
            raise InputError(f'bag topic {topic} was not declared (add_topic first)')
        t_ns = time.time_ns() if t_ns is None else int(t_ns)
        tp = self.topics[topic]
        self._w.add_message(tp['channel'], log_time=t_ns, data=data, publish_time=t_ns,
                            sequence=tp['count'])
        tp['count'] += 1
        self.bytes += len(data)
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = max(self.end_ns, t_ns)

    def metadata_yaml(self) -> str:
        """rosbag2's ``metadata.yaml`` text (version 5, which Humble and later read)."""
        start = self.start_ns or 0
        duration = self.end_ns - start if self.start_ns is not None else 0
        count = sum(t['count'] for t in self.topics.values())
        topics = ''.join(
            f'    - topic_metadata:\n        name: {name}\n        type: {t["type"]}\n'
            f'        serialization_format: cdr\n'
            f'        offered_qos_profiles: "{_escape(t["qos"])}"\n'
            f'      message_count: {t["count"]}\n'
            for name, t in self.topics.items())
        fname = osp.basename(self.file)
        return ('rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n'
                f'  duration:\n    nanoseconds: {duration}\n'
                f'  starting_time:\n    nanoseconds_since_epoch: {start}\n'
                f'  message_count: {count}\n  topics_with_message_count:\n{topics}'
                '  compression_format: ""\n  compression_mode: ""\n'
                f'  relative_file_paths:\n    - {fname}\n'
                f'  files:\n    - path: {fname}\n      starting_time:\n'
                f'        nanoseconds_since_epoch: {start}\n'
                f'      duration:\n        nanoseconds: {duration}\n'
                f'      message_count: {count}\n')

    def close(self):
        """Write the summary and rename the bag into place. Safe to call twice."""
        if self._w is None:
            return
        w, self._w = self._w, None
        try:
            text = self.metadata_yaml()
            w.add_metadata('rosbag2', {'serialized_metadata': text})
            w.finish()
            self._f.close()
            if self.folder is None:
                os.chmod(self._tmp, 0o644)
                os.replace(self._tmp, self.file)
            else:
                # build the folder beside it, then rename it whole into place
                tmp_dir = owned_temp(osp.dirname(osp.abspath(self.folder)), directory=True)
                try:
                    os.replace(self._tmp, osp.join(tmp_dir, osp.basename(self.file)))
                    atomic_write_text(osp.join(tmp_dir, 'metadata.yaml'), text)
                    os.chmod(tmp_dir, 0o755)
                    os.rename(tmp_dir, self.folder)
                except BaseException:
                    shutil.rmtree(tmp_dir, ignore_errors=True)
                    raise
        except BaseException:
            self._discard()
            raise

    def _discard(self):
        # Close the file (a failing flush must not keep the temporary) and remove it.
        try:
            if self._f is not None:
                self._f.close()
        except OSError:
            pass
        finally:
            if osp.exists(self._tmp):
                os.remove(self._tmp)

    def abort(self):
        """Drop the bag: nothing is renamed into place. Safe after close()."""
        if self._w is None:
            return
        self._w = None
        try:
            self._f.close()
        finally:
            if osp.exists(self._tmp):
                os.remove(self._tmp)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:  # a failed recording leaves no half-finished bag behind
            self.abort()
        return False
