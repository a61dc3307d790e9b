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
same folder (concurrent shards on one work dir). Writers that keep a file
open for a whole run (a video, a bag, an ONNX export, an events log) take
their temporary name from :func:`owned_temp`, which sweeps the dead writers'
leftovers of that folder first.

:func:`check_output_location` is the check every tool makes on its output
paths before any work: the folder exists or can be made, and is writable.
"""
import contextlib
import glob
import hashlib
import json
import os
import os.path as osp
import pickle
import re
import shutil
import socket
import tempfile

from .utils.cli import InputError

__all__ = ['atomic_path', 'atomic_write_bytes', 'atomic_write_text', 'atomic_dump_json',
           'atomic_dump_pickle', 'owned_prefix', 'clean_stale_temps', 'owned_temp',
           'check_output_location', 'file_digest', 'file_sha256']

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


def clean_stale_temps(root, prefix='.tmp-', recursive=True):
    """Remove the temporary files (and folders) under ``root`` that a dead writer left.

    A file ``<prefix><pid>@<host>~...`` is removed when ``host`` is this
    machine and ``pid`` runs no more. A live writer's file (another shard,
    another worker) is kept, and so are files from other hosts (whose pids
    cannot be checked here) and files without an owner in their name. A
    folder so named (a bag or a costmap folder being built) goes whole.

    Args:
        root (str): the folder.
        prefix (str): the writers' temporary prefix.
        recursive (bool): search the folders below ``root`` too (a job's work
            dir); False for a user's output folder, which may hold anything.

    Returns:
        int: the number of files and folders removed.
    """
    owner = re.compile(re.escape(prefix) + r'(\d+)@([^~/]*)~')
    pattern = (osp.join(glob.escape(root), '**', glob.escape(prefix) + '*') if recursive
               else osp.join(glob.escape(root), glob.escape(prefix) + '*'))
    n = 0
    for path in glob.glob(pattern, recursive=recursive):
        m = owner.match(osp.basename(path))
        if m is None or m.group(2) != _HOST or _alive(int(m.group(1))):
            continue
        try:
            if osp.isdir(path) and not osp.islink(path):
                shutil.rmtree(path)
            else:
                os.remove(path)
            n += 1
        except OSError:  # gone already, or not ours to remove
            pass
    return n


def owned_temp(folder, suffix='', prefix='.tmp-', directory=False):
    """A new empty temporary file (or folder) in ``folder``, named for this process.

    The name is ``<prefix><pid>@<host>~<random><suffix>`` (:func:`owned_prefix`),
    as the job runner names its own, and the leftovers of dead writers in
    ``folder`` (not below it) are removed first, so a rerun after ``kill -9``
    cleans up and never touches another live run's file.

    Args:
        folder (str): where (made if missing); the same file system as the
            destination, so that ``os.replace`` onto it is atomic.
        suffix (str): the end of the name (keep the destination's extension:
            OpenCV and the ONNX exporter pick the format by it).
        prefix (str): the temporary prefix.
        directory (bool): make a folder instead of a file.

    Returns:
        str: the path; the caller moves it into place or removes it.
    """
    os.makedirs(folder, exist_ok=True)
    clean_stale_temps(folder, prefix, recursive=False)
    # the modes a plain open()/makedirs would give, not mkstemp's 0600/0700: the
    # file keeps them when it is moved into place
    if directory:
        tmp = tempfile.mkdtemp(dir=folder, prefix=owned_prefix(prefix), suffix=suffix)
        os.chmod(tmp, 0o777 & ~_UMASK)
        return tmp
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=owned_prefix(prefix), suffix=suffix)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)
    return tmp


def check_output_location(path, option, folder=False, error=InputError):
    """Refuse an output path that cannot be written, before any work is done.

    The output's folder (``path`` itself when ``folder``) must exist or be
    creatable, and be writable: the nearest existing ancestor is a folder in
    which a file can really be created (a probe file, removed at once, so a
    read-only file system or an ACL is caught where ``os.access`` would not).
    Nothing is created here but the probe.

    Args:
        path (str): the output file (or folder, with ``folder=True``).
        option (str): how the message names it, e.g. ``'--out-jsonl'``.
        folder (bool): ``path`` is a folder the tool writes into.
        error (type): the exception class to raise.

    Raises:
        error: one line, ``<option> <path>: cannot write there: <cause>``.
    """
    def refuse(cause):
        raise error(f'{option} {path}: cannot write there: {cause}')

    target = osp.abspath(path)
    if folder:
        if osp.exists(target) and not osp.isdir(target):
            refuse('it is a file, not a folder')
        d = target
    else:
        if osp.isdir(target):
            refuse('it is a folder')
        d = osp.dirname(target)
    probe_in = d
    while not osp.exists(probe_in):
        parent = osp.dirname(probe_in)
        if parent == probe_in:
            break
        probe_in = parent
    if not osp.isdir(probe_in):
        refuse(f'{probe_in} is a file, so the folder {d} cannot be made')
    try:
        fd, probe = tempfile.mkstemp(dir=probe_in, prefix=owned_prefix('.probe-'))
    except OSError as e:
        refuse(f'the folder {probe_in} is not writable ({e.strerror or type(e).__name__})')
    os.close(fd)
    os.remove(probe)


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
