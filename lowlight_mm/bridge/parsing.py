"""The checked parsing that both pose readers share, and ``BridgeInputError``.

Every helper here names the file, the record and the field at fault when the
input is not what AlphaPose or MMPose write. Pure numpy and the stdlib, with
orjson as the fast parser when it is installed (requirements/optional.txt).
"""
import json
import os.path as osp
import re
from operator import itemgetter
from typing import Any, Mapping, Optional, Sequence

import numpy as np

try:  # parsing is most of the bridge's time; orjson parses 2-3x faster than json
    import orjson
except ImportError:  # optional: the stdlib parser gives the same values
    orjson = None

from ..utils.cli import InputError
from .formats import get_layout, layout_for_count

__all__ = ['BridgeInputError', 'frame_index', 'frames_of', 'load_json', 'checked_array',
           'record_field', 'keypoint_layout', 'track_ids_of']


class BridgeInputError(InputError):
    """Bad pose input. The message names the file, the record and the field.

    Attributes:
        path (str): The file.
        record (int | None): The record index, when one is at fault.
        field (str | None): The field, when one is at fault.
    """

    def __init__(self, path, message, record=None, field=None):
        where = str(path)
        if record is not None:
            where += f': record {record}'
        if field is not None:
            where += f", field '{field}'"
        super().__init__(f'{where}: {message}')
        self.path, self.record, self.field = str(path), record, field


_TRAILING_INT = re.compile(r'(\d+)\D*$')


def frame_index(image_id: Any, frame_map: Optional[Mapping] = None,
                frame_base: int = 0) -> Optional[int]:
    """The frame index of an ``image_id``.

    Args:
        image_id (str | int): ``'29.jpg'``, ``'frame_000123.png'``, ``'a/b/7.jpg'``
            or an int (AlphaPose ``--eval``).
        frame_map (Mapping, optional): Explicit ``image_id -> frame`` mapping;
            when given, every id must be in it (by the id or its base name).
        frame_base (int): Subtracted from a parsed number (1 when frames are
            numbered from 1).

    Returns:
        int | None: The index, or None when it cannot be told.
    """
    if frame_map is not None:  # explicit: no falling back to the file name
        if image_id in frame_map:
            return int(frame_map[image_id])
        if isinstance(image_id, str) and osp.basename(image_id) in frame_map:
            return int(frame_map[osp.basename(image_id)])
        return None
    if isinstance(image_id, (int, np.integer)) and not isinstance(image_id, bool):
        return int(image_id) - frame_base
    if isinstance(image_id, str):
        m = _TRAILING_INT.search(osp.basename(image_id))
        if m:
            return int(m.group(1)) - frame_base
    return None


_LINE_TRAILING_INT = re.compile(r'^[^\n]*?(\d+)[^\d\n]*$', re.M)


def frames_of(ids: Sequence, path, frame_map, frame_base) -> np.ndarray:
    # Few distinct image ids against many records: parse each id once.
    if frame_map is None:
        try:
            uniq = list(dict.fromkeys(ids))
        except TypeError:
            uniq = None
        if uniq and all(type(u) is str for u in uniq):
            joined = '\n'.join(uniq)
            if '/' not in joined and '\\' not in joined:
                # One regex pass over all names instead of one call per name.
                nums = _LINE_TRAILING_INT.findall(joined)
                if len(nums) == len(uniq):
                    vals = np.array(nums, np.int64) - frame_base
                    if (vals >= 0).all():
                        memo = dict(zip(uniq, vals.tolist()))
                        return np.fromiter((memo[i] for i in ids), np.int64, len(ids))
    memo = {}
    for i, iid in enumerate(ids):
        try:
            if iid in memo:
                continue
        except TypeError:  # unhashable, e.g. a list
            raise BridgeInputError(path, f'expected a file name or an int, got {iid!r}',
                                   i, 'image_id') from None
        f = frame_index(iid, frame_map, frame_base)
        if f is None:
            raise BridgeInputError(
                path, f'{iid!r} is not in the frame map' if frame_map is not None
                else f'{iid!r} has no trailing frame number', i, 'image_id')
        if f < 0:
            raise BridgeInputError(path, f'{iid!r} gives frame {f} (< 0) with frame_base='
                                   f'{frame_base}', i, 'image_id')
        memo[iid] = f
    return np.fromiter((memo[i] for i in ids), np.int64, len(ids))


def _read_text(path) -> str:
    try:
        with open(path, encoding='utf-8') as f:
            return f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise BridgeInputError(path, f'cannot read: {e}') from None


def _locate_syntax_error(path, text: str, err: json.JSONDecodeError):
    """Raise a BridgeInputError naming the record and field a syntax error is in."""
    dec = json.JSONDecoder()
    record = field = None
    start = text.find('[')
    if 0 <= start < err.pos and not text[:start].strip():
        # Walk the top-level list; the first element that fails holds the error.
        i, record = start + 1, 0
        ws = re.compile(r'[\s,]*')
        while True:
            i = ws.match(text, i).end()
            try:
                _, i = dec.raw_decode(text, i)
            except json.JSONDecodeError:
                break
            record += 1
        keys = list(re.finditer(r'"([^"\\]*)"\s*:', text[i:err.pos]))
        field = keys[-1].group(1) if keys else None
    raise BridgeInputError(
        path, f'malformed JSON at line {err.lineno} column {err.colno}: {err.msg}',
        record, field) from None


def _empty(path, data):
    # A torn write (a kill between open and the first byte) leaves 0 bytes; AlphaPose
    # and MMPose write "[]" for a video without a person, so empty is never valid.
    what = 'empty (0 bytes)' if not data else 'only whitespace'
    return BridgeInputError(path, f'the file is {what}: a torn write, not a results file '
                            '(a video without people is written as [])')


def load_json(path):
    """The parsed file; an empty (or all-whitespace) one is an error, as a torn write.

    orjson when installed; the stdlib parser otherwise, and for any file
    orjson refuses: ``NaN``/``Infinity`` literals (which Python's ``json``
    writes) and malformed files, whose error names the record and field.
    """
    if orjson is not None:
        try:
            with open(path, 'rb') as f:
                data = f.read()
        except OSError as e:
            raise BridgeInputError(path, f'cannot read: {e}') from None
        if not data.strip():
            raise _empty(path, data)
        try:
            return orjson.loads(data)
        except orjson.JSONDecodeError:
            pass  # the stdlib decides, and locates a real syntax error
    text = _read_text(path)
    if not text.strip():
        raise _empty(path, text)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        _locate_syntax_error(path, text, e)


def checked_array(values: list, dtype, path, name, expect: str) -> np.ndarray:
    """``np.array(values)``, or the first record whose ``name`` is malformed."""
    try:
        arr = np.array(values, dtype=dtype)
        if arr.dtype == object:
            raise ValueError
        return arr
    except (TypeError, ValueError):
        pass
    ref = None
    for i, v in enumerate(values):
        try:
            a = np.asarray(v, dtype=dtype)
        except (TypeError, ValueError):
            raise BridgeInputError(path, f'expected {expect}, got {v!r:.80}', i, name) from None
        if ref is None:
            ref = a.shape
        elif a.shape != ref:
            raise BridgeInputError(path, f'expected {expect}; shape {a.shape} differs '
                                   f'from the first record\'s {ref}', i, name)
    raise BridgeInputError(path, f'expected {expect}', None, name)


def record_field(recs: list, name: str, path, default=KeyError):
    """``[r[name] for r in recs]``, naming the first record that lacks it."""
    try:
        try:  # the field in every record: one C-level pass
            return list(map(itemgetter(name), recs))
        except KeyError:
            if default is KeyError:
                raise
            return [r.get(name, default) for r in recs]
    except (KeyError, TypeError, AttributeError):
        for i, r in enumerate(recs):
            if not isinstance(r, dict):
                raise BridgeInputError(path, f'expected an object, got {type(r).__name__}', i)
            if name not in r:
                raise BridgeInputError(path, 'missing field', i, name)
        raise


def keypoint_layout(path, layout: Optional[str], k: int, record: Optional[int]):
    """The named layout, or the one with K keypoints, as a BridgeInputError."""
    try:
        return get_layout(layout) if layout else layout_for_count(k)
    except ValueError as e:
        raise BridgeInputError(path, str(e), record, 'keypoints') from None


def track_ids_of(raw: list) -> np.ndarray:
    """Real integer track ids, or all -1.

    Without tracking AlphaPose's ``idx`` is a list such as ``[0.0]`` or
    ``[[0.0], [0.0]]``, meaningless; with ``--pose_track`` (or PoseFlow's
    ``new_pid``) it is an integer. Anything but integers everywhere means
    "unknown", so the package's own tracker takes over.
    """
    n = len(raw)
    if n and all(type(v) is int for v in raw):
        return np.array(raw, np.int64)
    if n and all(isinstance(v, float) and v.is_integer() for v in raw):
        return np.array(raw, np.int64)
    return np.full(n, -1, np.int64)
