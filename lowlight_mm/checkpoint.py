"""Publishing checkpoints, and a verified sha256 on every load.

Two halves, one naming rule. A published checkpoint is called
``<prefix>_<YYYYMMDD>-<sha8>.pth`` (mmaction2's order: the hash comes last,
where torch.hub's ``HASH_REGEX`` looks for it), and every checkpoint whose
file name or URL has that form, ``_<YYYYMMDD>-<8 or more hex>.pth``, has the
start of its sha256 checked against the suffix *before* it is unpickled.
Other names load unchecked: digits are hex, so ``stgcn-20240501.pth`` or
``epoch-12345678.pth`` carry no promise.

* :func:`publish_checkpoint` keeps ``meta`` and ``state_dict``, drops the
  optimizer, message hub, schedulers and the rest, refuses NaN/inf weights and
  writes the file atomically under its hashed name.
* :func:`install_checkpoint_verification` wraps mmengine's ``CheckpointLoader``
  schemes for local paths and ``http(s)://`` once. Every weight load of the
  stack goes through them: ``Runner.load_checkpoint`` (``load_from``, test),
  ``Runner.resume``, ``mmengine.runner.load_checkpoint`` (hence
  ``mmpose.apis.init_model`` and ``mmaction.apis.init_recognizer``) and
  ``init_cfg=dict(type='Pretrained')``. mmengine 0.10.7 calls ``load_url``
  without ``check_hash`` (and torch only checks at download time, never a
  cached file); ``mim download`` carries ``# TODO: check checkpoint hash``.

Strict loading (:func:`check_checkpoint_fits`): ``tools/test.py``, extraction
and online use (``apis.inference.init_upstream``) refuse a checkpoint whose
keys or shapes do not fit the model, in one line with the counts and the first
names; fine-tuning keeps mmengine's partial loading unless ``tools/train.py
--strict-load``. :func:`read_checkpoint` is the one "is this a checkpoint at
all" check (empty, truncated, text), shared by ``publish_model.py`` and
``tools/test.py``.

Importing this module costs only the standard library: torch and mmengine are
imported inside the functions that need them, so :mod:`lowlight_mm` can call
the installer from an mmengine post-import hook. mmengine's scheme table is
read through :func:`lowlight_mm.compat.checkpoint_scheme_loader`, the one place
that touches mmengine's private attributes.
"""
import datetime
import hashlib
import os
import os.path as osp
import re
from urllib.parse import urlparse

from .compat import checkpoint_scheme_loader
from .fileio import file_sha256  # noqa: F401  (re-exported: the one file hasher)
from .utils.cli import InputError

__all__ = ['CheckpointHashError', 'CheckpointDownloadError', 'HASH_SUFFIX', 'expected_hash_prefix', 'file_sha256',
           'verify_checkpoint_file', 'install_checkpoint_verification',
           'load_checkpoint_file', 'published_name', 'publish_checkpoint', 'DEFAULT_SAVE_KEYS',
           'PublishResult', 'read_checkpoint', 'CheckpointMismatchError',
           'checkpoint_state_dict', 'state_dict_mismatch', 'check_checkpoint_fits',
           'load_mode_line']

#: The end of a published file name: ``_<YYYYMMDD>-<8 or more lowercase hex>.pth``
#: (publish_model.py's and OpenMMLab's). Group 1 is the date, group 2 the hash.
HASH_SUFFIX = re.compile(r'_(\d{8})-([0-9a-f]{8,64})\.pth$')
#: What a published checkpoint keeps unless ``save_keys`` says otherwise.
DEFAULT_SAVE_KEYS = ('meta', 'state_dict')
# (realpath, size, mtime_ns) -> sha256 hex: a resume or a test after a train
# in one process hashes each file once.


class CheckpointHashError(InputError):
    """A checkpoint whose sha256 does not start with its file name's hash suffix."""


class CheckpointDownloadError(InputError):
    """A checkpoint URL that could not be downloaded (on rank 0, for every rank)."""


def expected_hash_prefix(name):
    """The hash prefix a checkpoint's file name or URL promises, if any.

    Args:
        name (str): a path or URL; a URL's query and fragment are ignored.

    Returns:
        str | None: the lowercase hex of a name ending in
        ``_<YYYYMMDD>-<8 or more hex>.pth`` with a real calendar date, else None.
    """
    base = osp.basename(urlparse(name).path if '://' in name else name)
    m = HASH_SUFFIX.search(base)
    if m is None:
        return None
    try:  # eight digits that are no date are a user's own numbering, not a publish stamp
        datetime.datetime.strptime(m.group(1), '%Y%m%d')
    except ValueError:
        return None
    return m.group(2)


def verify_checkpoint_file(path, name=None):
    """Check a local file against the hash suffix of its (or ``name``'s) name.

    Args:
        path (str): the local file to hash.
        name (str, optional): the name that carries the promise, e.g. the URL
            the file was downloaded from; default: ``path``.

    Returns:
        str | None: the verified prefix, or None when the name has no suffix
        (nothing to check; such files load as before).

    Raises:
        CheckpointHashError: the file's sha256 does not start with the prefix.
    """
    name = name or path
    expected = expected_hash_prefix(name)
    if expected is None:
        return None
    actual = file_sha256(path)
    if not actual.startswith(expected):
        where = name if name == path else f'{name} (cached as {path})'
        raise CheckpointHashError(
            f'checkpoint {where}: sha256 starts with {actual[:len(expected)]}, but its '
            f'name promises {expected}; the file is corrupt or was altered, refusing to load it')
    return expected


def _verified(loader, scheme):
    """Wrap one of mmengine's scheme loaders with the hash check."""
    import functools

    @functools.wraps(loader)  # keeps __name__: CheckpointLoader logs it
    def load(filename, map_location=None, *args, **kwargs):
        if scheme == 'local':
            path = osp.expanduser(filename)
            if osp.isfile(path):  # else mmengine's own FileNotFoundError
                verify_checkpoint_file(path)
        elif expected_hash_prefix(filename) is not None:
            _fetch_and_verify(filename, kwargs.get('model_dir'),
                              kwargs.get('progress', False))
        return loader(filename, map_location, *args, **kwargs)

    load.__lowlight_mm_verified__ = loader
    return load


def _fetch_and_verify(url, model_dir, progress):
    """Download ``url`` where mmengine's ``load_url`` will look for it, then verify.

    The file lands in torch.hub's cache (``<hub_dir>/checkpoints``, or
    ``model_dir``) under its URL's base name, which is exactly where
    mmengine's ``load_url`` finds it, so the original loader then only
    unpickles the already-checked file. A mismatch deletes the cached copy so
    that a retry downloads again.

    In a distributed run rank 0 downloads and verifies, and broadcasts the
    outcome; a failure there raises the same one-line error on every rank
    (a plain barrier would leave the other ranks waiting for ever).

    Raises:
        CheckpointDownloadError: rank 0 could not download the file.
        CheckpointHashError: the file does not match its name's hash.
    """
    import torch
    from mmengine.dist import get_dist_info

    if model_dir is None:
        model_dir = osp.join(torch.hub.get_dir(), 'checkpoints')
    cached = osp.join(model_dir, osp.basename(urlparse(url).path))
    rank, world_size = get_dist_info()
    failure = None  # (kind, message): what every rank raises
    if rank == 0:
        try:
            if not osp.exists(cached):
                os.makedirs(model_dir, exist_ok=True)
                torch.hub.download_url_to_file(url, cached, None, progress=progress)
            verify_checkpoint_file(cached, url)
        except CheckpointHashError as e:
            if osp.exists(cached):
                os.remove(cached)
            failure = ('hash', str(e))
        except Exception as e:  # HTTP, network, disk: anything the download raises
            cause = (str(e).strip().splitlines() or [''])[0] or type(e).__name__
            failure = ('download', f'checkpoint {url}: download failed on rank 0 '
                                   f'({type(e).__name__}: {cause})')
    if world_size > 1:  # the other ranks wait for rank 0's outcome, failure included
        box = [failure]
        torch.distributed.broadcast_object_list(box, src=0)
        failure = box[0]
    if failure is not None:
        kind, message = failure
        raise (CheckpointHashError if kind == 'hash' else CheckpointDownloadError)(message)
    if rank != 0:
        verify_checkpoint_file(cached, url)


_SCHEMES = (('', 'local'), ('http://', 'http'), ('https://', 'http'))


def install_checkpoint_verification():
    """Make mmengine's local and http(s) checkpoint loaders verify hash suffixes.

    Idempotent, and safe at any time after ``mmengine.runner.checkpoint`` is
    importable (it imports it). ``CheckpointLoader.register_scheme(...,
    force=True)`` is mmengine's public way to replace a scheme (this is
    mmengine's scheme table, not a registry); each replacement wraps the loader
    it replaces, so a loader another package installed keeps working.

    Returns:
        list[str]: the scheme prefixes wrapped by this call (empty if all were
        already wrapped).
    """
    from mmengine.runner.checkpoint import CheckpointLoader

    wrapped = []
    for prefix, kind in _SCHEMES:
        loader = checkpoint_scheme_loader(prefix)
        if loader is None or hasattr(loader, '__lowlight_mm_verified__'):
            continue
        CheckpointLoader.register_scheme(prefix, _verified(loader, kind), force=True)
        wrapped.append(prefix)
    return wrapped


def _unloadable_cause(path, err):
    """What a file that torch cannot load is, in a few words (for a one-line error)."""
    try:
        with open(path, 'rb') as f:
            head = f.read(4)
    except OSError:
        head = None
    if head == b'':
        return 'the file is empty (0 bytes)'
    if head is not None and head.startswith(b'PK'):  # torch >= 1.6 saves zip archives
        import zipfile
        if not zipfile.is_zipfile(path):  # no end-of-central-directory record: cut short
            return (f'a truncated zip archive (it ends after {osp.getsize(path)} bytes, '
                    'before its central directory: an interrupted copy or download?)')
        text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        if 'central directory' in text or 'failed reading zip archive' in text:
            return f'a truncated or corrupt zip archive ({text.split(". ")[0]})'
        return f'a zip archive torch cannot read ({text})'
    if head is not None and not head.startswith(b'\x80'):  # every torch pickle starts so
        return f'neither a zip archive nor a pickle (it starts with {head!r})'
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return f'a truncated or corrupt pickle ({type(err).__name__}: {text})'


def read_checkpoint(path, map_location='cpu'):
    """Load a checkpoint (hash check included); a file that is none fails in one line.

    The one check of every tool that takes a checkpoint: ``publish_model.py``
    and ``tools/test.py`` (before any Runner prints its config) report a
    truncated, empty or text file the same way.

    Args:
        path (str): a local file or an ``http(s)://`` URL.
        map_location: as for :func:`torch.load`.

    Returns:
        The unpickled object.

    Raises:
        InputError: no such file, or not a loadable torch checkpoint (the
            message says what it is: empty, truncated, not a zip nor a pickle).
        CheckpointHashError: see :func:`verify_checkpoint_file`.
    """
    if '://' not in str(path) and not osp.isfile(path):
        raise InputError(f'{path}: no such checkpoint file')
    try:
        return load_checkpoint_file(path, map_location)
    except (CheckpointHashError, CheckpointDownloadError):
        raise
    except Exception as e:  # a pickle error, a zip error, a refused global ...
        raise InputError(f'{path}: not a loadable torch checkpoint: '
                         f'{_unloadable_cause(path, e)}') from None


class CheckpointMismatchError(InputError):
    """A checkpoint whose state dict does not fit the model it is loaded into."""


def checkpoint_state_dict(ckpt, path='checkpoint'):
    """The state dict of a loaded checkpoint, keys revised as mmengine revises them.

    mmengine's ``_load_checkpoint_to_model``: ``ckpt['state_dict']`` when
    present, else the whole object, and a DataParallel ``module.`` prefix
    stripped (its default ``revise_keys``).
    """
    sd = ckpt.get('state_dict', ckpt) if isinstance(ckpt, dict) else ckpt
    if not isinstance(sd, dict):
        raise InputError(f'{path}: not a state dict (got {type(sd).__name__})')
    return {re.sub(r'^module\.', '', k): v for k, v in sd.items()}


def state_dict_mismatch(model, state_dict):
    """How a state dict differs from a model's own, as a strict load sees it.

    Args:
        model (nn.Module): the model (a model wrapper is unwrapped).
        state_dict (dict): name -> tensor, keys already revised.

    Returns:
        tuple: ``(missing, unexpected, shapes)``: sorted names the model has
        and the file lacks (BatchNorm's ``num_batches_tracked`` ignored, as
        mmengine ignores it), sorted names the file has and the model lacks,
        and ``[(name, file shape, model shape)]`` of common names whose shapes
        differ.
    """
    from mmengine.model import is_model_wrapper
    if is_model_wrapper(model):
        model = model.module
    own = model.state_dict()
    missing = sorted(k for k in own if k not in state_dict and 'num_batches_tracked' not in k)
    unexpected = sorted(k for k in state_dict if k not in own)
    shapes = [(k, tuple(v.shape), tuple(own[k].shape)) for k, v in state_dict.items()
              if k in own and hasattr(v, 'shape') and tuple(v.shape) != tuple(own[k].shape)]
    return missing, unexpected, sorted(shapes)


def _first(names, n=3):
    more = f', ... ({len(names) - n} more)' if len(names) > n else ''
    return ', '.join(names[:n]) + more


def check_checkpoint_fits(model, checkpoint, what='the model', name=None):
    """Strict loading: refuse a checkpoint that does not fit ``model`` exactly.

    What a leaderboard run (``tools/test.py``), a zoo entry, an extraction and
    online use load. Fine-tuning keeps mmengine's partial loading unless
    ``tools/train.py --strict-load`` asks for this check.

    Args:
        model (nn.Module): the built model.
        checkpoint (str | dict): a checkpoint path (read with
            :func:`read_checkpoint`) or an already loaded checkpoint.
        what (str): how the message names the model, e.g. ``'the model of x.py'``.
        name (str, optional): how it names an already loaded checkpoint (its path).

    Returns:
        int: the number of tensors that matched (all of the file's).

    Raises:
        CheckpointMismatchError: missing or unexpected keys or a shape
            mismatch; one line with the counts and the first few names.
    """
    name = checkpoint if isinstance(checkpoint, str) else (name or 'the checkpoint')
    ckpt = read_checkpoint(checkpoint) if isinstance(checkpoint, str) else checkpoint
    sd = checkpoint_state_dict(ckpt, name)
    missing, unexpected, shapes = state_dict_mismatch(model, sd)
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f'{len(missing)} missing key(s) ({_first(missing)})')
        if unexpected:
            parts.append(f'{len(unexpected)} unexpected key(s) ({_first(unexpected)})')
        if shapes:
            parts.append(f'{len(shapes)} with a shape mismatch (' + _first(
                [f'{k}: checkpoint {a}, model {b}' for k, a, b in shapes]) + ')')
        raise CheckpointMismatchError(
            f'{name}: does not fit {what}: {"; ".join(parts)}; is it the checkpoint of '
            'another model? (strict loading)')
    return len(sd)


def load_mode_line(checkpoint, strict):
    """The line a tool prints to say how ``checkpoint`` is loaded (strict or partial)."""
    if strict:
        return (f'load_from {checkpoint}: strict loading (a missing or unexpected key, or a '
                'shape mismatch, is an error)')
    return (f'load_from {checkpoint}: partial loading (keys that do not fit are skipped and '
            'listed by mmengine; --strict-load refuses them)')


def load_checkpoint_file(path, map_location='cpu'):
    """Load a local checkpoint the way every mmengine load does, hash check included.

    Through mmengine's ``CheckpointLoader`` (weights-only ``torch.load``):
    importing it applies compat's hooks (the allowlist for the HistoryBuffers
    and numpy scalars of mmengine checkpoints, and the hash check), so this
    works before anything else imported mmengine. For converters and tools
    that read a file without building a model.

    Args:
        path (str): the checkpoint.
        map_location: as for :func:`torch.load`.

    Returns:
        The unpickled object.

    Raises:
        CheckpointHashError: see :func:`verify_checkpoint_file`.
    """
    from mmengine.runner.checkpoint import CheckpointLoader
    return CheckpointLoader.load_checkpoint(path, map_location, logger='silent')


# ---------------------------------------------------------------------------
# Publishing
# ---------------------------------------------------------------------------
class PublishResult(tuple):
    """``(path, sha256)`` with the rest of the report as attributes.

    Attributes:
        path (str), sha256 (str), size_in (int), size_out (int),
        kept (list[str]), dropped (list[str]).
    """

    def __new__(cls, path, sha256, **info):
        self = super().__new__(cls, (path, sha256))
        self.path, self.sha256 = path, sha256
        self.__dict__.update(info)
        return self


def published_name(out_prefix, sha256, date=None):
    """``<out_prefix>_<YYYYMMDD>-<sha256[:8]>.pth``.

    Args:
        out_prefix (str): path prefix, e.g. ``work_dirs/zoo/td-hm_res18_toy-128x96``.
        sha256 (str): the file's full hex digest.
        date (datetime.date, optional): default: today (UTC).
    """
    date = date or datetime.datetime.now(datetime.timezone.utc).date()
    return f'{out_prefix}_{date:%Y%m%d}-{sha256[:8]}.pth'


def _non_finite(state_dict):
    """Names of floating tensors that hold NaN or inf."""
    import torch
    bad = []
    for k, v in state_dict.items():
        if isinstance(v, torch.Tensor) and v.is_floating_point() and not torch.isfinite(v).all():
            bad.append(k)
    return bad


def publish_checkpoint(in_path, out_prefix, save_keys=None, date=None):
    """Strip a training checkpoint for inference and write it under its hashed name.

    Args:
        in_path (str): an mmengine checkpoint (a dict with ``state_dict``).
        out_prefix (str): the output path without ``_<date>-<sha8>.pth``.
        save_keys (Sequence[str], optional): top-level keys to keep, each
            required and ``state_dict`` among them; default:
            :data:`DEFAULT_SAVE_KEYS`, where ``meta`` is kept when present.
        date (datetime.date, optional): the date in the name; default: today (UTC).

    Returns:
        PublishResult: ``(path, sha256)``; also ``size_in``, ``size_out``,
        ``kept`` and ``dropped`` (top-level keys).

    Raises:
        InputError: the input is not a checkpoint, lacks a requested key, or
            its state dict holds NaN/inf.
        CheckpointHashError: the input's own hash suffix does not match.
    """
    import io

    import torch

    from .fileio import atomic_path

    ckpt = read_checkpoint(in_path)
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get('state_dict'), dict):
        what = type(ckpt).__name__ if not isinstance(ckpt, dict) else f'keys {sorted(ckpt)}'
        raise InputError(f"{in_path}: not an mmengine checkpoint (expected a dict with a "
                         f"'state_dict' dict, got {what})")
    if save_keys is None:
        save_keys = [k for k in DEFAULT_SAVE_KEYS if k in ckpt]
    save_keys = list(dict.fromkeys(save_keys))
    if 'state_dict' not in save_keys:
        raise InputError("save_keys must include 'state_dict'")
    missing = [k for k in save_keys if k not in ckpt]
    if missing:
        raise InputError(f'{in_path}: has no key(s) {missing} to keep (it has {sorted(ckpt)})')
    bad = _non_finite(ckpt['state_dict'])
    if bad:
        more = f' and {len(bad) - 3} more' if len(bad) > 3 else ''
        raise InputError(f'{in_path}: state_dict holds NaN/inf in {", ".join(bad[:3])}{more}; '
                         'refusing to publish it')

    out = {k: ckpt[k] for k in save_keys}
    dropped = [k for k in ckpt if k not in out]
    buf = io.BytesIO()
    torch.save(out, buf)
    data = buf.getvalue()
    sha = hashlib.sha256(data).hexdigest()
    path = published_name(out_prefix, sha, date)
    with atomic_path(path) as tmp, open(tmp, 'wb') as f:
        f.write(data)
    return PublishResult(path, sha, size_in=os.path.getsize(in_path), size_out=len(data),
                         kept=save_keys, dropped=dropped)

