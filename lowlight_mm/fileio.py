"""Atomic file writes: nothing is ever half-written.

Every writer in lowlight_mm goes through :func:`atomic_path`: the data goes to
a temporary file in the destination's directory (same file system), which is
renamed onto the destination only when writing succeeded. A crash or kill
leaves the old file (or none), never a truncated one. Pure stdlib, so the
torch-free parts of the package (the bridge) can use it.

A temporary file's name says who writes it: ``<prefix><pid>@<host>~<random>``.
:func:`clean_stale_temps` removes only those whose writer is gone (this host,
a pid no longer running), so that a resumed job cleans up after a killed
run without deleting the in-flight file of another process working in the
same folder (concurrent shards on one work dir).
"""
import contextlib
import glob
import hashlib
import json
import os
import os.path as osp
import pickle
import re
import socket
import tempfile

__all__ = ['atomic_path', 'atomic_write_bytes', 'atomic_write_text', 'atomic_dump_json',
           'atomic_dump_pickle', 'owned_prefix', 'clean_stale_temps', 'file_digest',
           'file_sha256']

_UMASK = os.umask(0)
os.umask(_UMASK)
_HOST = socket.gethostname().replace('~', '_')
_DIGESTS = {}
_CHUNK = 1 << 20


def file_digest(path, algorithm='sha256'):
    """Hex digest of a file, streamed in 1 MiB chunks, memoised on its stat.

    The memo key is the real path, device, inode, size, mtime and ctime: an
    in-place rewrite of the same size whose mtime was put back (``cp -p``,
    rsync, ``shutil.copy2``) still changes the ctime, which no user can set.

    The one file hasher of the package: checkpoints, sweep caches, twin
    manifests and extraction fingerprints all use it.

    Args:
        path (str): the file.
        algorithm (str): a :mod:`hashlib` name (``'sha256'``, ``'sha1'``, ...).

    Returns:
        str: the lowercase hex digest.
    """
    st = os.stat(path)
    key = (osp.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns,
           st.st_ctime_ns, algorithm)
    digest = _DIGESTS.get(key)
    if digest is None:
        h = hashlib.new(algorithm)
        with open(path, 'rb') as f:
            for chunk in iter(lambda: f.read(_CHUNK), b''):
                h.update(chunk)
        digest = _DIGESTS[key] = h.hexdigest()
    return digest


def file_sha256(path):
    """sha256 of a file (:func:`file_digest`): the 64-character lowercase hex digest."""
    return file_digest(path, 'sha256')


def owned_prefix(prefix='.tmp-'):
    """``<prefix><pid>@<host>~``: a temporary-name prefix that names this process."""
    return f'{prefix}{os.getpid()}@{_HOST}~'


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def clean_stale_temps(root, prefix='.tmp-'):
    """Remove the temporary files under ``root`` that a dead writer left.

    A file ``<prefix><pid>@<host>~...`` is removed when ``host`` is this
    machine and ``pid`` runs no more. A live writer's file (another shard,
    another worker) is kept, and so are files from other hosts (whose pids
    cannot be checked here) and files without an owner in their name.

    Args:
        root (str): the folder, searched recursively.
        prefix (str): the writers' temporary prefix.

    Returns:
        int: the number of files removed.
    """
    owner = re.compile(re.escape(prefix) + r'(\d+)@([^~/]*)~')
    n = 0
    for path in glob.glob(osp.join(glob.escape(root), '**', glob.escape(prefix) + '*'),
                          recursive=True):
        m = owner.match(osp.basename(path))
        if m is None or m.group(2) != _HOST or _alive(int(m.group(1))):
            continue
        try:
            os.remove(path)
            n += 1
        except OSError:  # gone already, or not ours to remove
            pass
    return n


@contextlib.contextmanager
def atomic_path(path, prefix='.tmp-'):
    """Yield a temporary path that replaces ``path`` when the block succeeds.

    Args:
        path (str): the destination file.
        prefix (str): name prefix of the temporary file (lets a resumable job
            recognise and clean up leftovers of a killed run); the process id
            and host follow it (:func:`owned_prefix`).

    Yields:
        str: the temporary path to write to; it keeps ``path``'s extension, so
        writers that pick a format by extension (matplotlib, cv2) still work.
    """
    d = osp.dirname(osp.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=owned_prefix(prefix),
                               suffix=osp.splitext(path)[1])
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp's 0600 is not what users expect
        os.replace(tmp, path)
    except BaseException:
        if osp.exists(tmp):
            os.remove(tmp)
        raise


def atomic_write_bytes(path, data, prefix='.tmp-'):
    """Write ``data`` (bytes) to ``path`` atomically."""
    with atomic_path(path, prefix) as tmp, open(tmp, 'wb') as f:
        f.write(data)


def atomic_write_text(path, text, prefix='.tmp-'):
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode('utf-8'), prefix)


def atomic_dump_json(obj, path, **json_kwargs):
    """Write ``obj`` as JSON to ``path`` atomically (``json.dump`` keyword arguments)."""
    with atomic_path(path) as tmp, open(tmp, 'w') as f:
        json.dump(obj, f, **json_kwargs)


def atomic_dump_pickle(obj, path):
    """Pickle ``obj`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, 'wb') as f:
        pickle.dump(obj, f, protocol=pickle.HIGHEST_PROTOCOL)
