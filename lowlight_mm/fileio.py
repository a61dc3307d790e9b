"""Atomic file writes: nothing is ever half-written.

Every writer in lowlight_mm goes through :func:`atomic_path`: the data goes to
a temporary file in the destination's directory (same file system), which is
renamed onto the destination only when writing succeeded. A crash or kill
leaves the old file (or none), never a truncated one. Pure stdlib, so the
torch-free parts of the package (the bridge) can use it.
"""
import contextlib
import json
import os
import os.path as osp
import pickle
import tempfile

__all__ = ['atomic_path', 'atomic_write_bytes', 'atomic_write_text', 'atomic_dump_json',
           'atomic_dump_pickle']

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path, prefix='.tmp-'):
    """Yield a temporary path that replaces ``path`` when the block succeeds.

    Args:
        path (str): the destination file.
        prefix (str): name prefix of the temporary file (lets a resumable job
            recognise and clean up leftovers of a killed run).

    Yields:
        str: the temporary path to write to; it keeps ``path``'s extension, so
        writers that pick a format by extension (matplotlib, cv2) still work.
    """
    d = osp.dirname(osp.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=prefix, suffix=osp.splitext(path)[1])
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
