"""The resumable-job pieces (lowlight_mm.jobs) behind extract_poses.py and coco_to_night.py."""
import json
import os
import socket
import subprocess
import sys

import pytest

from lowlight_mm.utils.cli import InputError
from lowlight_mm.jobs import (Journal, check_shard, first_difference, load_record,
                                    note, open_work_dir, parse_shard, progress_bar,
                                    read_journal, select_shard)


class ShardError(InputError):
    pass


def test_parse_and_check_shard():
    assert parse_shard('0/1') == (0, 1) and parse_shard('3/4') == (3, 4)
    assert check_shard((1, 2)) == (1, 2)
    for bad in ('4/4', '-1/2', '0/0', '1', 'a/b', '1/2/3', ''):
        with pytest.raises(ShardError, match=r'--shard .*: expected'):
            parse_shard(bad, ShardError)
    with pytest.raises(ShardError, match='shard 2/2: expected I/N with N >= 1'):
        check_shard((2, 2), ShardError, option='shard')
    with pytest.raises(InputError, match='--shard None'):
        parse_shard(None)


def test_select_shard_in_order_or_by_key():
    items = ['e', 'a', 'd', 'b', 'c']
    # in the given order: positions 0, 2, 4 and 1, 3
    assert select_shard(items, 0, 2) == ['e', 'd', 'c']
    assert select_shard(items, 1, 2) == ['a', 'b']
    # by key: a b c d e, then every second
    assert select_shard(items, 0, 2, key=str) == ['a', 'c', 'e']
    assert select_shard(items, 1, 2, key=str) == ['b', 'd']
    assert select_shard(items, 0, 1) == items and select_shard([], 0, 3) == []


def test_open_work_dir_removes_only_dead_writers_temporaries(tmp_path):
    dead = subprocess.Popen([sys.executable, '-c', 'pass'])
    dead.wait()
    host = socket.gethostname()
    work = tmp_path / 'work'
    assert open_work_dir(str(work), '.x-') == 0 and work.is_dir()
    (work / 'sub').mkdir()
    stale = work / 'sub' / f'.x-{dead.pid}@{host}~a.json'
    mine = work / f'.x-{os.getpid()}@{host}~b.json'
    other_prefix = work / f'.y-{dead.pid}@{host}~c.json'
    other_host = work / f'.x-{dead.pid}@elsewhere~d.json'
    for p in (stale, mine, other_prefix, other_host):
        p.write_text('x')
    assert open_work_dir(str(work), '.x-') == 1
    assert not stale.exists()
    assert mine.exists() and other_prefix.exists() and other_host.exists()


def test_first_difference_and_load_record(tmp_path):
    assert first_difference(dict(a=1, b=2), dict(a=1, b=2)) is None
    assert first_difference(dict(a=1, b=2, c=3), dict(a=1, b=5, c=4)) == 'b'
    assert first_difference(dict(a=1), dict(a=1, z=None)) is None  # a missing key is None
    assert first_difference(dict(a=1), dict(a=1, m=0)) == 'm'
    p = tmp_path / 'r.json'
    assert load_record(str(p)) is None
    p.write_text('{"seed": 7}')
    assert load_record(str(p)) == {'seed': 7}
    for text in ('{"seed": ', '[1]', ''):
        p.write_text(text)
        assert load_record(str(p)) is None


def test_journal_appends_reads_and_ignores_a_torn_line(tmp_path):
    j = Journal(str(tmp_path / 'journal.jsonl'))
    assert j.read() == {}
    with j.appending() as write:
        write(dict(image_id=1, status='failed'))
        write(dict(image_id='b', status='ok'))
        # on disk before the block ends
        assert len(open(j.path).read().splitlines()) == 2
        write(dict(image_id=1, status='ok'))
        write(dict(other=3))
    with open(j.path, 'a') as f:
        f.write('{"image_id": 9, "sta')  # a kill -9 in mid-line
    assert j.read() == {'1': dict(image_id=1, status='ok'),
                        '"b"': dict(image_id='b', status='ok')}
    assert read_journal(j.path, key='other') == {'3': dict(other=3)}
    assert json.loads(open(j.path).readline()) == dict(image_id=1, status='failed')
    j.reset()
    assert not os.path.exists(j.path) and j.read() == {}
    j.reset()  # nothing to remove


def test_no_bar_when_disabled_and_notes_go_to_the_file(capsys):
    assert progress_bar(3, 'item', 'test', enabled=False) is None
    note(None, 'to stdout')
    note(None, 'to stderr', file=sys.stderr)
    out = capsys.readouterr()
    assert out.out == 'to stdout\n' and out.err == 'to stderr\n'
