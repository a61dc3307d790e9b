"""Image-file side of making a night twin: robust decoding, encoding like the
input, atomic writes and the per-image conversion that
:func:`lowlight_mm.lowlight.convert.convert_coco_to_night` runs in its
worker processes (it lives here so that worker processes can import it).
"""
import contextlib
import hashlib
import os.path as osp
import time

import cv2
import numpy as np

from .. import fileio

__all__ = ['TMP_PREFIX', 'atomic_write_bytes', 'atomic_write_text', 'sha256_bytes',
           'read_image', 'encode_image', 'init_worker', 'in_process_worker',
           'convert_one', 'convert_one_isp', 'write_one']

#: The converter's temporary-file prefix; a killed run's are cleaned by
#: :func:`lowlight_mm.jobs.open_work_dir` with it.
TMP_PREFIX = '.c2n-tmp-'


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` atomically, with the converter's temp prefix."""
    fileio.atomic_write_bytes(path, data, prefix=TMP_PREFIX)


def atomic_write_text(path, text):
    """UTF-8 text version of :func:`atomic_write_bytes`."""
    fileio.atomic_write_bytes(path, text.encode('utf-8'), prefix=TMP_PREFIX)


def sha256_bytes(data):
    """Hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def _looks_truncated(data, ext):
    # cv2 decodes truncated JPEGs by padding them grey; refuse them instead.
    if ext in ('.jpg', '.jpeg') and data[:2] == b'\xff\xd8':
        return b'\xff\xd9' not in data[-4096:]
    if ext == '.png' and data[:8] == b'\x89PNG\r\n\x1a\n':
        return b'IEND' not in data[-64:]
    return False


def read_image(path):
    """Read an image as (H, W, 3) uint8 BGR.

    Grayscale, 16-bit and CMYK inputs are converted (to 3 channels, 8 bits,
    BGR), as ``cv2.IMREAD_COLOR`` does.

    Returns:
        tuple[np.ndarray | None, str | None]: the image, or None and why not.
    """
    if not osp.isfile(path):
        return None, 'missing file'
    with open(path, 'rb') as f:
        data = f.read()
    if not data:
        return None, 'empty file'
    if _looks_truncated(data, osp.splitext(path)[1].lower()):
        return None, 'truncated file (no end-of-image marker)'
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.ndim != 3 or img.shape[2] != 3 or img.size == 0:
        return None, 'not a decodable image'
    return img, None


def encode_image(img, file_name, jpeg_quality):
    """Encode like the input's extension; JPEG at ``jpeg_quality``."""
    ext = osp.splitext(file_name)[1].lower()
    if ext in ('.jpg', '.jpeg'):
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    elif ext == '.png':
        params = [cv2.IMWRITE_PNG_COMPRESSION, 3]
    else:
        params = []
    ok, buf = cv2.imencode(ext or '.png', img, params)
    if not ok:
        raise RuntimeError(f'cannot encode {file_name} as {ext}')
    return buf.tobytes()


# ---------------------------------------------------------------------------
# One image at a time, with any backend (runs in worker processes).
# ---------------------------------------------------------------------------
_WORKER = {}


def init_worker(cfg):
    """Per-process setup of :func:`convert_one`, as a pool's initializer.

    It caps OpenCV at one thread in the process it runs in (the workers are the
    parallelism), which is process-global: in the caller's own process use
    :func:`in_process_worker` instead.

    Args:
        cfg (dict): ``img_dir, out_img_dir, jpeg_quality``, the ``backend``
            (a :class:`~.backends.NightBackend`; without it an ISP backend is
            built from ``seed, preset, ranges``) and optionally ``sleep``
            (seconds per image).
    """
    cv2.setNumThreads(1)  # the workers are the parallelism
    _set_worker(cfg)


@contextlib.contextmanager
def in_process_worker(cfg):
    """:func:`convert_one`'s setup for a run in the caller's process.

    Unlike :func:`init_worker` it leaves OpenCV's thread count as it is, and
    it releases the worker state (the backend, the paths) on the way out,
    error or not.

    Args:
        cfg (dict): as for :func:`init_worker`.
    """
    _set_worker(cfg)
    try:
        yield
    finally:
        _WORKER.clear()


def _set_worker(cfg):
    from .night_backends import ISPBackend
    _WORKER.clear()
    _WORKER.update(cfg)
    if _WORKER.get('backend') is None:
        _WORKER['backend'] = ISPBackend(cfg.get('seed', 0),
                                        cfg.get('preset', 'default'),
                                        cfg.get('ranges'))


def write_one(rec, out, params, cfg=None):
    """Encode and atomically write one converted image; its journal record."""
    cfg = cfg or _WORKER
    data = encode_image(out, rec['file_name'], cfg['jpeg_quality'])
    atomic_write_bytes(osp.join(cfg['out_img_dir'], rec['file_name']), data)
    return dict(rec, status='ok', params=params, sha256=sha256_bytes(data))


def convert_one(task):
    """Convert one image with the worker's backend.

    Args:
        task (tuple): (image_id, file_name).

    Returns:
        dict: a journal record (status 'ok' or 'failed').
    """
    image_id, file_name = task
    cfg = _WORKER
    rec = dict(image_id=image_id, file_name=file_name)
    img, why = read_image(osp.join(cfg['img_dir'], file_name))
    if img is None:
        return dict(rec, status='failed', reason=why)
    try:
        out, params = cfg['backend'](img, image_id)
        rec = write_one(rec, out, params, cfg)
    except (ValueError, RuntimeError, cv2.error) as e:
        return dict(rec, status='failed', reason=f'{type(e).__name__}: {e}')
    if cfg.get('sleep'):
        time.sleep(cfg['sleep'])
    return rec


#: The ISP-only name of :func:`convert_one` (benchmarks use it).
convert_one_isp = convert_one
