"""``python -m lowlight_mm.social.listen TOPIC``: a bounded DDS subscriber to a sink's topics.

Listens to ``TOPIC`` (OccupancyGrid), ``TOPIC_updates`` (OccupancyGridUpdate),
``TOPIC_people`` (MarkerArray) and, with ``--people``, a ``people_msgs/People``
topic, until ``--count`` samples arrived or ``--timeout`` seconds passed, and
saves the raw CDR samples and the matched writers' (DDS topic, DDS type) to a
pickle. The tests' and the benchmarks' subscriber, in its own process;
:class:`.dds.DdsReceiver` does the work.
"""
import argparse

from ..fileio import atomic_dump_pickle
from .dds import DdsReceiver
from .ros2_msgs import sink_topics

__all__ = ['main']


def main(argv=None):
    """Listen to a sink's topics and save what arrives (module doc)."""
    p = argparse.ArgumentParser(prog='python -m lowlight_mm.social.listen',
                                description=__doc__.splitlines()[0])
    p.add_argument('topic', help='the grid topic, e.g. /social_costmap')
    p.add_argument('--people', help='also a people_msgs/People topic, e.g. /people')
    p.add_argument('--domain', type=int, default=0)
    p.add_argument('--loopback', action='store_true', help='traffic on 127.0.0.1 only')
    p.add_argument('--count', type=int, required=True, help='stop after this many samples')
    p.add_argument('--timeout', type=float, required=True, help='stop after this many seconds')
    p.add_argument('--out', help="pickle of {'samples': [(topic, bytes)], 'publications': "
                                 "[(DDS topic, DDS type)]}")
    p.add_argument('--ready', help='file to create once subscribed')
    a = p.parse_args(argv)
    topics = sink_topics(a.topic, a.people)
    rx = DdsReceiver(topics, a.domain, a.loopback)
    try:
        if a.ready:
            open(a.ready, 'w').close()
        got = rx.receive(a.count, a.timeout)
        pubs = rx.publications()
    finally:
        rx.close()
    if a.out:
        atomic_dump_pickle({'samples': got, 'publications': pubs}, a.out)
    counts = {t: sum(1 for n, _ in got if n == t) for t in topics.values()}
    print(' '.join(f'{t}={c}' for t, c in counts.items()), f'total={len(got)}', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
