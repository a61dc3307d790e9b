"""Readers for what AlphaPose and MMPose really write, into one array structure.

Every reader returns a :class:`Detections`: one row per detected person
instance, numpy arrays only, in the source's own keypoint layout (see
:mod:`lowlight_mm.bridge.formats`). Supported inputs:

* AlphaPose ``alphapose-results.json``: a list of
  ``{image_id, category_id, keypoints, score, box, idx}`` records
  (:func:`read_alphapose`); PoseFlow's dict keyed by image holding such
  records (with ``new_pid``); ``--format cmu`` / ``--format open``, a dict keyed
  by image holding OpenPose-18 ``bodies[].joints`` / ``people[].pose_keypoints_2d``.
* MMPose (:func:`read_mmpose`): the inferencer's JSON predictions (a video's
  ``[{frame_id, instances}]`` or an image's ``[instance, ...]``, or a folder
  of per-image files), ``tools/test.py --dump`` pickles, and the per-frame
  ``pred_instances`` dicts that ``mmaction.apis.pose_inference`` returns.

Parsing is vectorised: one ``json.loads`` and one ``np.array`` per field. Only
when that fast path fails does a per-record pass run, to name the record and
field at fault. Pure numpy and the stdlib; no torch.
"""
import json
import os
import os.path as osp
import pickle
import re
from dataclasses import dataclass, replace
from operator import itemgetter
from typing import Any, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ..utils.cli import InputError
from .formats import get_layout, layout_for_count, to_coco17

__all__ = ['Detections', 'BridgeInputError', 'read_alphapose', 'read_mmpose',
           'read_poses', 'frame_index', 'sanitize']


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


@dataclass
class Detections:
    """Person detections of one video, one row per instance.

    Attributes:
        frame (np.ndarray): ``(N,)`` int64 frame index of each instance.
        keypoints (np.ndarray): ``(N, K, 2)`` float32 pixel coordinates.
        scores (np.ndarray): ``(N, K)`` float32 keypoint confidences in [0, 1];
            invalid keypoints (see :func:`sanitize`) are already zero.
        boxes (np.ndarray): ``(N, 4)`` float32 boxes, xywh in pixels.
        box_scores (np.ndarray): ``(N,)`` float32 detector box scores.
        track_ids (np.ndarray): ``(N,)`` int64 track ids, -1 when unknown.
        layout (str): Keypoint layout name (``'coco17'``, ``'halpe26'``, ...).
        source (str): The file these came from.
        total_frames (int | None): The video's frame count, when the source
            says (it rarely does).
        num_invalid (int): Keypoints that were NaN, had negative coordinates
            or a score outside [0, 1], and were zero-scored.
    """
    frame: np.ndarray
    keypoints: np.ndarray
    scores: np.ndarray
    boxes: np.ndarray
    box_scores: np.ndarray
    track_ids: np.ndarray
    layout: str = 'coco17'
    source: str = ''
    total_frames: Optional[int] = None
    num_invalid: int = 0

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    @property
    def num_keypoints(self) -> int:
        """K, keypoints per instance."""
        return int(self.keypoints.shape[1])

    @property
    def has_track_ids(self) -> bool:
        """True when every instance carries a real track id."""
        return len(self) > 0 and bool((self.track_ids >= 0).all())

    @classmethod
    def empty(cls, layout: str = 'coco17', source: str = '') -> 'Detections':
        """No detections, in ``layout``."""
        k = get_layout(layout).num_keypoints
        return cls(np.zeros(0, np.int64), np.zeros((0, k, 2), np.float32),
                   np.zeros((0, k), np.float32), np.zeros((0, 4), np.float32),
                   np.zeros(0, np.float32), np.zeros(0, np.int64), layout, source)

    def take(self, index: np.ndarray) -> 'Detections':
        """The instances at ``index`` (an int array or a boolean mask)."""
        return replace(self, frame=self.frame[index],
                       keypoints=self.keypoints[index], scores=self.scores[index],
                       boxes=self.boxes[index], box_scores=self.box_scores[index],
                       track_ids=self.track_ids[index])

    def to_coco17(self) -> 'Detections':
        """The same instances with only the COCO-17 joints, in COCO order."""
        if self.layout == 'coco17':
            return self
        return replace(self, keypoints=to_coco17(self.keypoints, self.layout, -2),
                       scores=to_coco17(self.scores, self.layout, -1),
                       layout='coco17')


# ---------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------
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


def _frames_of(ids: Sequence, path, frame_map, frame_base) -> np.ndarray:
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


def sanitize(keypoints: np.ndarray, scores: np.ndarray) -> int:
    """Zero-score invalid keypoints, in place, and count them.

    A keypoint is invalid when a coordinate is NaN/inf or negative, or its
    score is NaN or outside [0, 1]. Its score becomes 0 and non-finite
    coordinates become 0, so nothing invalid reaches the skeleton arrays.

    Args:
        keypoints (np.ndarray): ``(N, K, 2)`` coordinates, modified in place.
        scores (np.ndarray): ``(N, K)`` scores, modified in place.

    Returns:
        int: The number of invalid keypoints.
    """
    with np.errstate(invalid='ignore'):
        # Comparisons with NaN are False, so NaN fails both range tests.
        ok = (keypoints >= 0) & (keypoints < np.inf)
        bad = ~(ok[..., 0] & ok[..., 1] & (scores >= 0) & (scores <= 1))
    n = int(np.count_nonzero(bad))
    if n:
        scores[bad] = 0
        keypoints[~np.isfinite(keypoints)] = 0
    return n


def _boxes_from_keypoints(kpts: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """xywh boxes around the scored keypoints, ``(N, K, 2) -> (N, 4)``."""
    vis = scores > 0
    big = np.float32(np.inf)
    lo = np.where(vis[..., None], kpts, big).min(1)
    hi = np.where(vis[..., None], kpts, -big).max(1)
    none = ~vis.any(1)
    lo[none] = 0
    hi[none] = 0
    return np.concatenate([lo, hi - lo], 1).astype(np.float32)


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


def _load_json(path):
    """The parsed file, or None when it is empty (or only whitespace)."""
    text = _read_text(path)
    if not text.strip():
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        _locate_syntax_error(path, text, e)


def _array(values: list, dtype, path, name, expect: str) -> np.ndarray:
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


def _field(recs: list, name: str, path, default=KeyError):
    """``[r[name] for r in recs]``, naming the first record that lacks it."""
    try:
        if default is KeyError:
            return list(map(itemgetter(name), recs))
        return [r.get(name, default) for r in recs]
    except (KeyError, TypeError, AttributeError):
        for i, r in enumerate(recs):
            if not isinstance(r, dict):
                raise BridgeInputError(path, f'expected an object, got {type(r).__name__}', i)
            if name not in r:
                raise BridgeInputError(path, 'missing field', i, name)
        raise


def _layout(path, layout: Optional[str], k: int, record: Optional[int]):
    """The named layout, or the one with K keypoints, as a BridgeInputError."""
    try:
        return get_layout(layout) if layout else layout_for_count(k)
    except ValueError as e:
        raise BridgeInputError(path, str(e), record, 'keypoints') from None


def _track_ids(raw: list) -> np.ndarray:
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


# ---------------------------------------------------------------------------
# AlphaPose
# ---------------------------------------------------------------------------
def _alphapose_records(path, recs: list, frame_map, frame_base, layout) -> Detections:
    n = len(recs)
    if n == 0:
        return Detections.empty(layout or 'coco17', str(path))
    ids = _field(recs, 'image_id', path)
    flat = _array(_field(recs, 'keypoints', path), np.float32, path, 'keypoints',
                  'a flat list of numbers [x, y, c] x K')
    if flat.ndim != 2:
        raise BridgeInputError(path, f'expected a flat list [x, y, c] x K, got shape '
                               f'{flat.shape[1:]}', 0, 'keypoints')
    if flat.shape[1] % 3:
        raise BridgeInputError(path, f'{flat.shape[1]} numbers is not a multiple of 3 '
                               '([x, y, c] per keypoint)', 0, 'keypoints')
    k = flat.shape[1] // 3
    lay = _layout(path, layout, k, 0)
    if lay.num_keypoints != k:
        raise BridgeInputError(path, f'{k} keypoints, but layout {lay.name} has '
                               f'{lay.num_keypoints}', 0, 'keypoints')
    flat = flat.reshape(n, k, 3)
    kpts = np.ascontiguousarray(flat[..., :2])
    scores = np.ascontiguousarray(flat[..., 2])

    raw_score = _field(recs, 'score', path, None)
    if any(s is not None for s in raw_score):
        score = _array([np.nan if s is None else s for s in raw_score], np.float32,
                       path, 'score', 'a number')
        # AlphaPose: score = mean(c) + box_score + 1.25 * max(c); undo it.
        with np.errstate(invalid='ignore'):
            mean_c = scores.sum(1) / np.float32(k)
            box_scores = score - mean_c - 1.25 * scores.max(1)
        box_scores = np.where(np.isfinite(box_scores), np.clip(box_scores, 0, 1),
                              mean_c).astype(np.float32)
    else:
        box_scores = (scores.sum(1) / np.float32(k)).astype(np.float32)

    num_invalid = sanitize(kpts, scores)

    raw_box = _field(recs, 'box', path, None)
    have = [i for i, b in enumerate(raw_box) if b is not None]
    if len(have) == n:
        boxes = _array(raw_box, np.float32, path, 'box', '4 numbers [x, y, w, h]')
    else:  # the box is optional in older AlphaPose output: bound the keypoints
        boxes = _boxes_from_keypoints(kpts, scores)
        if have:
            boxes[have] = _array([raw_box[i] for i in have], np.float32, path, 'box',
                                 '4 numbers [x, y, w, h]')
    if boxes.shape != (n, 4):
        raise BridgeInputError(path, 'expected 4 numbers [x, y, w, h], got shape '
                               f'{boxes.shape[1:]}', have[0] if have else None, 'box')

    pid = _field(recs, 'new_pid', path, None)
    if any(p is None for p in pid):
        pid = _field(recs, 'idx', path, None)
    return Detections(_frames_of(ids, path, frame_map, frame_base), kpts, scores,
                      boxes, box_scores, _track_ids(pid), lay.name, str(path),
                      num_invalid=num_invalid)


def _openpose_dict(path, data: dict, frame_map, frame_base) -> Detections:
    """AlphaPose ``--format cmu`` (``bodies[].joints``) or ``open`` (``people[]``)."""
    recs = []
    for img, entry in data.items():
        if not isinstance(entry, dict):
            raise BridgeInputError(path, f'expected {{"bodies": [...]}} or {{"people": '
                                   f'[...]}} for image {img!r}', len(recs))
        if 'bodies' in entry:
            people, key = entry['bodies'], 'joints'
        elif 'people' in entry:
            people, key = entry['people'], 'pose_keypoints_2d'
        else:
            raise BridgeInputError(path, f'image {img!r} has neither "bodies" (--format '
                                   'cmu) nor "people" (--format open)', len(recs))
        for p in people:
            if not isinstance(p, dict) or key not in p:
                raise BridgeInputError(path, f'image {img!r}: missing field', len(recs), key)
            recs.append({'image_id': img, 'keypoints': p[key]})
    return _alphapose_records(path, recs, frame_map, frame_base, 'openpose18')


def read_alphapose(path: str, frame_map: Optional[Mapping] = None,
                   frame_base: int = 0, layout: Optional[str] = None) -> Detections:
    """Read one video's AlphaPose results.

    Args:
        path (str): ``alphapose-results.json`` (default format, PoseFlow or
            ``--format cmu``/``open``).
        frame_map (Mapping, optional): ``image_id -> frame index``; by default
            the trailing integer of ``image_id`` is the frame.
        frame_base (int): Subtracted from parsed frame numbers.
        layout (str, optional): Force a layout instead of telling it from K.

    Returns:
        Detections: In the source layout (``'openpose18'`` for cmu/open).
        ``box_scores`` are recovered from AlphaPose's
        ``score = mean(c) + box_score + 1.25 max(c)``; ``track_ids`` are
        ``idx`` (``new_pid``) when they are integers, else -1.

    Raises:
        BridgeInputError: unreadable or malformed input, naming the file, the
            record and the field; an unsupported keypoint count, listing the
            supported layouts.
    """
    return _alphapose_data(path, _load_json(path), frame_map, frame_base, layout)


def _alphapose_data(path, data, frame_map, frame_base, layout) -> Detections:
    if data is None:
        return Detections.empty(layout or 'coco17', str(path))
    if isinstance(data, dict):
        first = next(iter(data.values()), None)
        if isinstance(first, dict):
            return _openpose_dict(path, data, frame_map, frame_base)
        # PoseFlow: {image: [record, ...]}
        recs = []
        for img, people in data.items():
            if not isinstance(people, list):
                raise BridgeInputError(path, f'expected a list of records for image {img!r}, '
                                       f'got {type(people).__name__}', len(recs))
            for p in people:
                if isinstance(p, dict):
                    p = dict(p, image_id=p.get('image_id', img))
                recs.append(p)
        data = recs
    if not isinstance(data, list):
        raise BridgeInputError(path, 'expected a list of AlphaPose records or a dict '
                               f'keyed by image, got {type(data).__name__}')
    return _alphapose_records(path, data, frame_map, frame_base, layout)


# ---------------------------------------------------------------------------
# MMPose
# ---------------------------------------------------------------------------
def _xyxy_to_xywh(b: np.ndarray) -> np.ndarray:
    out = b.astype(np.float32, copy=True)
    out[:, 2:] -= out[:, :2]
    return out


def _from_instances(path, frames: np.ndarray, kp, sc, bb, bs, tid,
                    layout) -> Detections:
    """Assemble a Detections from MMPose-style stacked arrays (bboxes xyxy)."""
    n = len(frames)
    if n == 0:
        return Detections.empty(layout or 'coco17', str(path))
    kp = np.asarray(kp, np.float32)
    if kp.ndim != 3 or kp.shape[-1] < 2:
        raise BridgeInputError(path, f'expected keypoints of shape (N, K, 2), got {kp.shape}',
                               None, 'keypoints')
    kp = np.ascontiguousarray(kp[..., :2])
    k = kp.shape[1]
    lay = _layout(path, layout, k, None)
    sc = np.ones((n, k), np.float32) if sc is None else np.array(sc, np.float32)
    if sc.shape != (n, k):
        raise BridgeInputError(path, f'expected shape {(n, k)}, got {sc.shape}', None,
                               'keypoint_scores')
    num_invalid = sanitize(kp, sc)
    boxes = _boxes_from_keypoints(kp, sc) if bb is None else _xyxy_to_xywh(
        np.asarray(bb, np.float32).reshape(n, 4))
    bs = sc.mean(1) if bs is None else np.asarray(bs, np.float32).reshape(n)
    tid = np.full(n, -1, np.int64) if tid is None else np.asarray(tid, np.int64).reshape(n)
    return Detections(np.asarray(frames, np.int64), kp, sc, boxes,
                      bs.astype(np.float32), tid, lay.name, str(path),
                      num_invalid=num_invalid)


def _stack_frames(path, per_frame: List[Tuple[int, Any]], layout, get) -> Detections:
    """Stack per-frame instance groups; ``get(group, key)`` reads one field."""
    frames, kp, sc, bb, bs, tid = [], [], [], [], [], []
    for rec, (f, group) in enumerate(per_frame):
        k = get(group, 'keypoints', rec)
        if k is None:
            continue
        k = np.asarray(k, np.float32)
        if k.size == 0:
            continue
        if k.ndim == 2:
            k = k[None]
        m = len(k)
        frames.append(np.full(m, f, np.int64))
        kp.append(k)
        for out, key, shape in ((sc, 'keypoint_scores', (m, k.shape[1])),
                                (bb, 'bboxes', (m, 4)), (bs, 'bbox_scores', (m,)),
                                (tid, 'track_id', (m,))):
            v = get(group, key, rec)
            if v is not None:
                try:
                    v = np.asarray(v, np.float32).reshape(shape)
                except (TypeError, ValueError):
                    raise BridgeInputError(path, f'expected shape {shape}, got {v!r:.80}',
                                           rec, key) from None
            out.append(v)
    if not frames:
        return Detections.empty(layout or 'coco17', str(path))
    ks = {a.shape[1] for a in kp}
    if len(ks) > 1:
        raise BridgeInputError(path, f'instances have different keypoint counts {sorted(ks)}',
                               None, 'keypoints')

    def cat(parts):
        return None if any(p is None for p in parts) else np.concatenate(parts)
    return _from_instances(path, np.concatenate(frames), np.concatenate(kp), cat(sc),
                           cat(bb), cat(bs), cat(tid), layout)


def _get_json_instance(group, key, rec):
    # Inferencer JSON: a list of per-instance dicts with keypoints, keypoint_scores,
    # bbox (written as [[x1, y1, x2, y2]] by split_instances) and bbox_score.
    alias = {'bboxes': 'bbox', 'bbox_scores': 'bbox_score'}.get(key, key)
    vals = [inst.get(alias) for inst in group]
    if any(v is None for v in vals):
        return None
    return vals


def _get_pred_instances(group, key, rec):
    if key == 'keypoint_scores' and key not in group:
        key = 'keypoints_scores'  # the spelling of pose_inference's empty placeholder
    return group.get(key)


def _mmpose_json(path, data, frame_map, frame_base, layout) -> Detections:
    if data is None or data == []:
        return Detections.empty(layout or 'coco17', str(path))
    if not isinstance(data, list):
        raise BridgeInputError(path, 'expected a list of {frame_id, instances} (video) or '
                               f'of instances (image), got {type(data).__name__}')
    if all(isinstance(d, dict) and 'instances' in d for d in data):
        per_frame = []
        for i, d in enumerate(data):
            f = d.get('frame_id', i)
            if not isinstance(f, int) or isinstance(f, bool):
                raise BridgeInputError(path, f'expected an int, got {f!r}', i, 'frame_id')
            if not isinstance(d['instances'], list):
                raise BridgeInputError(path, 'expected a list of instances', i, 'instances')
            for j, inst in enumerate(d['instances']):
                if not isinstance(inst, dict) or 'keypoints' not in inst:
                    raise BridgeInputError(path, f'instance {j}: missing field', i, 'keypoints')
            per_frame.append((f - frame_base if 'frame_id' in d else f, d['instances']))
    else:
        for i, inst in enumerate(data):
            if not isinstance(inst, dict) or 'keypoints' not in inst:
                raise BridgeInputError(path, 'missing field', i, 'keypoints')
        f = frame_index(osp.basename(str(path)), frame_map, frame_base)
        per_frame = [(0 if f is None else f, data)]
    return _stack_frames(path, per_frame, layout, _get_json_instance)


def _mmpose_pickle(path, data, frame_map, frame_base, layout) -> Detections:
    if not isinstance(data, (list, tuple)):
        raise BridgeInputError(path, 'expected a list of data samples (tools/test.py '
                               f'--dump) or of pred_instances dicts, got {type(data).__name__}')
    if len(data) == 2 and isinstance(data[0], list) and not isinstance(data[1], dict):
        data = data[0]  # pose_inference's (results, data_samples) tuple
    per_frame = []
    for i, d in enumerate(data):
        if hasattr(d, 'to_dict'):  # an InstanceData / PoseDataSample
            d = d.to_dict()
        if not isinstance(d, dict):
            raise BridgeInputError(path, f'expected a dict, got {type(d).__name__}', i)
        if 'pred_instances' in d:  # a --dump data sample: one image (or one box)
            inst = d['pred_instances']
            inst = inst.to_dict() if hasattr(inst, 'to_dict') else inst
            iid = d.get('img_path', d.get('img_id', i))
            f = frame_index(iid, frame_map, frame_base)
            if f is None:
                f = frame_index(d.get('img_id'), frame_map, frame_base)
            if f is None:
                raise BridgeInputError(path, f'{iid!r} has no trailing frame number', i,
                                       'img_path')
            per_frame.append((f, inst))
        elif 'keypoints' in d:  # pose_inference: the list position is the frame
            per_frame.append((i, d))
        else:
            raise BridgeInputError(path, 'expected pred_instances or keypoints', i,
                                   'pred_instances')
    return _stack_frames(path, per_frame, layout, _get_pred_instances)


def read_mmpose(source: Union[str, list], frame_map: Optional[Mapping] = None,
                frame_base: int = 0, layout: Optional[str] = None) -> Detections:
    """Read one video's MMPose predictions.

    Args:
        source (str | list): A ``.json`` from the inferencer (``pred_out_dir``;
            a video's ``[{frame_id, instances}]`` or one image's instances), a
            folder of per-image ``.json`` files (frame = trailing integer of
            the file name), a ``.pkl`` from ``tools/test.py --dump``, or the
            list of per-frame ``pred_instances`` dicts from
            ``mmaction.apis.pose_inference`` (the list position is the frame).
        frame_map (Mapping, optional): ``image id or path -> frame index``.
        frame_base (int): Subtracted from parsed frame numbers.
        layout (str, optional): Force a layout instead of telling it from K.

    Returns:
        Detections: bboxes converted from MMPose's xyxy to xywh; track ids from
        ``track_id`` when every instance has one, else -1.

    Raises:
        BridgeInputError: unreadable or malformed input.
    """
    if isinstance(source, (list, tuple)):
        return _mmpose_pickle('<pose_inference results>', list(source), frame_map,
                              frame_base, layout)
    path = str(source)
    if osp.isdir(path):
        names = sorted(n for n in os.listdir(path) if n.endswith('.json'))
        parts = [read_mmpose(osp.join(path, n), frame_map, frame_base, layout)
                 for n in names]
        parts = [p for p in parts if len(p)]
        if not parts:
            return Detections.empty(layout or 'coco17', path)
        lays = {p.layout for p in parts}
        if len(lays) > 1:
            raise BridgeInputError(path, f'files hold different layouts {sorted(lays)}')
        det = Detections(*(np.concatenate([getattr(p, a) for p in parts]) for a in
                           ('frame', 'keypoints', 'scores', 'boxes', 'box_scores',
                            'track_ids')), layout=parts[0].layout, source=path,
                         num_invalid=sum(p.num_invalid for p in parts))
        return det
    if path.endswith(('.pkl', '.pickle')):
        try:
            with open(path, 'rb') as f:
                data = pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError) as e:
            raise BridgeInputError(path, f'cannot read: {e}') from None
        return _mmpose_pickle(path, data, frame_map, frame_base, layout)
    return _mmpose_json(path, _load_json(path), frame_map, frame_base, layout)


def _looks_like_mmpose(data) -> bool:
    if not isinstance(data, list) or not data:
        return False
    d = data[0]
    return isinstance(d, dict) and ('instances' in d or 'keypoint_scores' in d)


def read_poses(path: str, fmt: str = 'auto', **kwargs) -> Detections:
    """Read a pose file of either tool.

    Args:
        path (str): A result file (or an MMPose per-image folder).
        fmt (str): ``'alphapose'``, ``'mmpose'`` or ``'auto'`` (``.pkl`` and
            folders are MMPose; JSON is told apart by its fields).
        **kwargs: Passed to the reader (``frame_map``, ``frame_base``, ``layout``).

    Returns:
        Detections: See :func:`read_alphapose` and :func:`read_mmpose`.
    """
    if fmt == 'alphapose':
        return read_alphapose(path, **kwargs)
    if fmt == 'mmpose':
        return read_mmpose(path, **kwargs)
    if fmt != 'auto':
        raise ValueError(f"fmt must be 'auto', 'alphapose' or 'mmpose', got {fmt!r}")
    p = str(path)
    if osp.isdir(p) or p.endswith(('.pkl', '.pickle')):
        return read_mmpose(p, **kwargs)
    data = _load_json(p)
    if _looks_like_mmpose(data):
        return _mmpose_json(p, data, kwargs.get('frame_map'), kwargs.get('frame_base', 0),
                            kwargs.get('layout'))
    return _alphapose_data(p, data, kwargs.get('frame_map'), kwargs.get('frame_base', 0),
                           kwargs.get('layout'))
