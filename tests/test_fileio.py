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


# -- owned temporaries (a rerun sweeps a dead writer's) and output checks before the work --
def _dead_pid():
    import subprocess
    import sys
    p = subprocess.Popen([sys.executable, '-c', 'pass'])
    p.wait()
    return p.pid


def test_owned_temp_names_its_writer_and_sweeps_only_dead_ones(tmp_path):
    import socket
    host = socket.gethostname().replace('~', '_')
    stale_file = tmp_path / f'.tmp-{_dead_pid()}@{host}~a.avi'
    stale_dir = tmp_path / f'.tmp-{_dead_pid()}@{host}~b'
    live = tmp_path / f'.tmp-1@{host}~c.avi'  # pid 1 always runs
    foreign = tmp_path / f'.tmp-{_dead_pid()}@another-host~d.avi'
    below = tmp_path / 'sub' / f'.tmp-{_dead_pid()}@{host}~e.avi'  # not this folder's
    for p in (stale_file, live, foreign):
        p.write_bytes(b'x')
    stale_dir.mkdir()
    (stale_dir / 'costmap_000000.yaml').write_text('x')
    below.parent.mkdir()
    below.write_bytes(b'x')
    tmp = fileio.owned_temp(str(tmp_path), suffix='.avi')
    name = os.path.basename(tmp)
    assert name.startswith(f'.tmp-{os.getpid()}@{host}~') and name.endswith('.avi')
    assert os.path.getsize(tmp) == 0
    assert not stale_file.exists() and not stale_dir.exists()
    assert live.exists() and foreign.exists() and below.exists()
    mode = os.stat(tmp).st_mode & 0o777
    assert mode == 0o666 & ~fileio._UMASK  # what a plain open() gives, not mkstemp's 0600
    d = fileio.owned_temp(str(tmp_path / 'new'), directory=True)
    assert os.path.isdir(d) and os.path.basename(d).startswith(fileio.owned_prefix())


def test_a_killed_writer_leaves_a_temporary_that_the_rerun_sweeps(tmp_path):
    # a real kill -9 in the middle of a write, not a planted name
    import signal
    import subprocess
    import sys
    code = ('import sys, time; from lowlight_mm.fileio import owned_temp; '
            't = owned_temp(sys.argv[1], suffix=".mcap"); open(t, "wb").write(b"half"); '
            'print(t, flush=True); time.sleep(60)')
    p = subprocess.Popen([sys.executable, '-c', code, str(tmp_path)], stdout=subprocess.PIPE,
                         text=True)
    left = p.stdout.readline().strip()
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert os.path.exists(left)
    fileio.owned_temp(str(tmp_path), suffix='.mcap')
    assert not os.path.exists(left)


@pytest.mark.parametrize('case', ['proc', 'under_a_file', 'a_folder', 'file_as_folder'])
def test_check_output_location_refuses_in_one_line(tmp_path, case):
    from lowlight_mm.utils.cli import InputError
    (tmp_path / 'afile').write_text('x')
    path, folder = {'proc': ('/proc/x.json', False),
                    'under_a_file': (str(tmp_path / 'afile' / 'sub' / 'x.json'), False),
                    'a_folder': (str(tmp_path), False),
                    'file_as_folder': (str(tmp_path / 'afile'), True)}[case]
    with pytest.raises(InputError) as e:
        fileio.check_output_location(path, '--out', folder=folder)
    msg = str(e.value)
    assert msg.startswith(f'--out {path}: cannot write there: ') and '\n' not in msg


def test_check_output_location_accepts_a_folder_to_be_made_and_makes_nothing(tmp_path):
    target = tmp_path / 'missing' / 'sub' / 'e.jsonl'
    fileio.check_output_location(str(target), '--out-jsonl')
    fileio.check_output_location(str(tmp_path / 'cm'), '--costmap', folder=True)
    assert os.listdir(tmp_path) == []  # the probe is gone, nothing made
