"""lowlight_mm.fileio: the one file hasher (streamed, memoised on the file's stat)."""
import hashlib
import os

import pytest

from lowlight_mm import checkpoint, fileio
from lowlight_mm.evaluation import sweep


@pytest.mark.parametrize('algorithm', ['sha256', 'sha1'])
def test_file_digest_streams_and_caches(tmp_path, monkeypatch, algorithm):
    p = tmp_path / 'big.bin'
    data = os.urandom(3 * fileio._CHUNK + 17)  # several chunks and a tail
    p.write_bytes(data)
    # independent of file_digest: one read, no chunks, no cache
    assert fileio.file_digest(str(p), algorithm) == hashlib.new(algorithm, data).hexdigest()
    reads = []
    real_open = open
    monkeypatch.setattr('builtins.open', lambda *a, **k: reads.append(a[0]) or real_open(*a, **k))
    fileio.file_digest(str(p), algorithm)
    assert reads == []  # same (path, size, mtime): not read again
    monkeypatch.undo()
    p.write_bytes(b'changed')
    assert fileio.file_digest(str(p), algorithm) == hashlib.new(algorithm, b'changed').hexdigest()


def test_a_rewrite_with_its_mtime_put_back_is_hashed_again(tmp_path):
    # cp -p / rsync / shutil.copy2 onto a file of the same size keep size and mtime
    import time
    p = tmp_path / 'ann.json'
    p.write_bytes(b'{"a": 1}')
    before = os.stat(p)
    assert fileio.file_sha256(str(p)) == hashlib.sha256(b'{"a": 1}').hexdigest()
    time.sleep(0.05)  # past the file system's timestamp tick
    with open(p, 'r+b') as f:  # in place: the same inode
        f.write(b'{"a": 2}')
    os.utime(p, ns=(before.st_atime_ns, before.st_mtime_ns))
    after = os.stat(p)
    assert (after.st_ino, after.st_size, after.st_mtime_ns) == \
        (before.st_ino, before.st_size, before.st_mtime_ns)
    assert fileio.file_sha256(str(p)) == hashlib.sha256(b'{"a": 2}').hexdigest()


def test_one_hasher_behind_every_name(tmp_path):
    p = tmp_path / 'x.bin'
    p.write_bytes(b'abc')
    assert fileio.file_sha256(str(p)) == hashlib.sha256(b'abc').hexdigest()
    assert checkpoint.file_sha256 is fileio.file_sha256
    assert sweep.file_sha256 is fileio.file_sha256
