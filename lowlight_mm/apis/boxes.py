"""Precomputed person boxes: the ``--boxes`` JSON of ``extract_poses.py``.

Two forms are read (docs/extract_poses.md has the full schema):

* **A list of records**, one person box each::

      [{"video": "clip_000", "frame": 0, "bbox": [x, y, w, h],
        "score": 0.98, "category_id": 1}, ...]

* **A COCO-style object** whose ``images`` table says which video and frame
  each ``image_id`` is (``video`` + ``frame``, or ``file_name`` =
  ``<video id>/<name ending in the frame number>``), and whose
  ``annotations`` (or ``detections``) list holds ``{image_id, bbox, score,
  category_id}``.

``bbox`` is COCO's ``[x, y, w, h]`` in source-frame pixels; frames are
0-based in decode order; ``score`` defaults to 1 and ``category_id`` to 1
(person); other categories are skipped. Pure numpy and the stdlib.
"""
import os.path as osp
import re
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..bridge.detections import xywh_to_xyxy
from ..bridge.parsing import BridgeInputError
from ..utils.json_files import JSONFileError, read_json
from .inference import VIDEO_EXTS

__all__ = ['BoxesInputError', 'BoxTable', 'read_boxes']

_TRAILING_INT = re.compile(r'(\d+)\D*$')


class BoxesInputError(BridgeInputError):
    """A malformed boxes file; the message names the file, the record and the field."""


class BoxTable:
    """Person boxes by video and frame.

    Attributes:
        source (str): The file they came from.
        videos (dict): ``video id -> {frame: (n, 5) float32 x1, y1, x2, y2, score}``,
            highest score first within a frame.
        num_records (int): Boxes read (before ``score_thr``).
        num_kept (int): Boxes kept.
    """

    def __init__(self, source: str, videos: Dict[str, Dict[int, np.ndarray]],
                 num_records: int = 0, num_kept: int = 0):
        self.source = source
        self.videos = videos
        self.num_records = num_records
        self.num_kept = num_kept
        stems: Dict[str, List[str]] = {}
        for v in videos:
            stems.setdefault(v.rsplit('/', 1)[-1], []).append(v)
        self._stems = stems

    def key_of(self, video_id: str) -> Optional[str]:
        """The table's key for a video: its id, its base name, or its id's base name.

        ``Drink/Drink_1_1`` finds a table keyed ``Drink_1_1`` (and the reverse)
        when that base name is unique, so a boxes file may name videos either way.
        """
        if video_id in self.videos:
            return video_id
        base = video_id.rsplit('/', 1)[-1]
        if base in self.videos:
            return base
        cands = self._stems.get(base, [])
        return cands[0] if len(cands) == 1 else None

    def for_video(self, video_id: str) -> Dict[int, np.ndarray]:
        """``{frame: (n, 5) boxes}`` of a video; empty when the file names it nowhere."""
        key = self.key_of(video_id)
        return {} if key is None else self.videos[key]

    def missing(self, video_ids: Sequence[str]) -> List[str]:
        """The ids of ``video_ids`` the table names no box of (those videos get no person).

        Raises:
            BoxesInputError: it names none of them (a boxes file for other videos).
        """
        unknown = [v for v in video_ids if self.key_of(v) is None]
        if unknown and len(unknown) == len(video_ids):
            raise BoxesInputError(self.source, f'names none of the {len(video_ids)} input '
                                  f'videos (first id: {video_ids[0]!r}; the file has '
                                  f'{sorted(self.videos)[:3]})')
        return unknown

    def unused(self, video_ids: Sequence[str]) -> Dict[str, int]:
        """``{video: boxes kept}`` of the table's videos that match none of ``video_ids``.

        Ids are matched as :meth:`key_of` does (whole id or base name).
        """
        used = {self.key_of(v) for v in video_ids}
        return {k: sum(len(b) for b in frames.values())
                for k, frames in sorted(self.videos.items()) if k not in used}

    def input_notes(self, video_ids: Sequence[str],
                    all_ids: Optional[Sequence[str]] = None) -> List[str]:
        """The notes a run on ``video_ids`` prints about this table: each input
        video it names no box of (that video gets no person), then its videos
        that match no input, counted with their boxes (the first ten named).

        ``all_ids``: every input's id, this shard's or not (a record of another
        shard's video is not one that matches no input); default ``video_ids``.

        Raises:
            BoxesInputError: it names none of ``video_ids`` (:meth:`missing`).
        """
        notes = [f'note: --boxes names no box of video {vid!r}: it gets no person'
                 for vid in self.missing(video_ids)]
        unused = self.unused(all_ids or video_ids)
        if unused:
            names = ', '.join(repr(k) for k in list(unused)[:10])
            more = f' and {len(unused) - 10} more' if len(unused) > 10 else ''
            notes.append(f'note: --boxes {self.source}: {len(unused)} video id(s) match no '
                         f'input, their {sum(unused.values())} box(es) unused: {names}{more}')
        return notes

    def boxes(self, video_id: str, frame: int) -> np.ndarray:
        """``(n, 5)`` float32 xyxy + score boxes of one frame (``(0, 5)`` when none)."""
        return self.for_video(video_id).get(int(frame), np.zeros((0, 5), np.float32))


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _video_name(v: str) -> str:
    v = v.replace('\\', '/').strip('/')
    stem, ext = osp.splitext(v)
    # "clip.mp4" and "clip" name the same video; other dots are part of the id.
    return stem if ext.lower() in VIDEO_EXTS else v


def _image_table(path, images, frame_base) -> Dict[int, tuple]:
    if not isinstance(images, list):
        raise BoxesInputError(path, f'expected a list, got {type(images).__name__}',
                              None, 'images')
    table = {}
    for i, im in enumerate(images):
        if not isinstance(im, dict) or 'id' not in im:
            raise BoxesInputError(path, 'expected an object with "id"', i, 'images')
        if 'video' in im and 'frame' in im:
            video, frame = im['video'], im['frame']
            if not isinstance(video, str) or not _is_int(frame) or frame < 0:
                raise BoxesInputError(path, 'expected "video": str and "frame": int >= 0, '
                                      f'got {video!r}, {frame!r}', i, 'images')
        elif isinstance(im.get('file_name'), str) and '/' in im['file_name'].replace('\\', '/'):
            name = im['file_name'].replace('\\', '/')
            video, base = name.rsplit('/', 1)
            m = _TRAILING_INT.search(osp.splitext(base)[0])
            if m is None:
                raise BoxesInputError(path, f'{name!r}: the file name has no frame number',
                                      i, 'file_name')
            frame = int(m.group(1)) - frame_base
            if frame < 0:
                raise BoxesInputError(path, f'{name!r} gives frame {frame} (< 0) with '
                                      f'frame_base={frame_base}', i, 'file_name')
        else:
            raise BoxesInputError(path, 'an image needs "video" and "frame", or "file_name" '
                                  '= "<video>/<frame file>"', i, 'images')
        table[im['id']] = (_video_name(video), int(frame))
    return table


def read_boxes(path: str, score_thr: float = 0.0, frame_base: int = 0,
               category_id: int = 1) -> BoxTable:
    """Read a boxes JSON.

    Args:
        path (str): The file (either form, see the module docstring).
        score_thr (float): Boxes scoring below this are dropped.
        frame_base (int): Subtracted from the frame numbers parsed from
            ``file_name`` (1 when files are numbered from 1); explicit
            ``frame`` values are always 0-based.
        category_id (int): The category kept (COCO person: 1).

    Returns:
        BoxTable: boxes as ``x1, y1, x2, y2, score``.

    Raises:
        BoxesInputError: unreadable or malformed input, naming the record and field.
    """
    images, recs = _load(path, frame_base)
    keys, frames, boxes, scores = [], [], [], []
    for i, r in enumerate(recs):
        if not isinstance(r, dict):
            raise BoxesInputError(path, f'expected an object, got {type(r).__name__}', i)
        if r.get('category_id', 1) != category_id:
            continue
        video, frame = _place(path, r, i, images)
        b = _bbox(path, r, i)
        s = _score(path, r, i)
        keys.append(video)
        frames.append(frame)
        boxes.append(b)
        scores.append(s)
    return _table(str(path), keys, frames, boxes, scores, score_thr)


def _load(path, frame_base):
    """The file's image table (None for the list form) and its box records."""
    try:
        data = read_json(path, missing='cannot read (no such file)', invalid='malformed JSON')
    except JSONFileError as e:
        raise BoxesInputError(path, e.cause) from None
    if isinstance(data, dict):
        images = _image_table(path, data.get('images'), frame_base)
        recs = data.get('annotations', data.get('detections'))
        if not isinstance(recs, list):
            raise BoxesInputError(path, 'expected an "annotations" (or "detections") list '
                                  'beside "images"')
        return images, recs
    if isinstance(data, list):
        return None, data
    raise BoxesInputError(path, 'expected a list of {video, frame, bbox, score} records '
                          'or an object with "images" and "annotations"')


def _place(path, r, i, images) -> tuple:
    """``(video, frame)`` of record ``i``: through the image table, or its own fields."""
    if images is not None:
        if 'image_id' not in r:
            raise BoxesInputError(path, 'missing field', i, 'image_id')
        try:
            return images[r['image_id']]
        except (KeyError, TypeError):
            raise BoxesInputError(path, f'image_id {r["image_id"]!r} is not in the '
                                  'images table', i, 'image_id') from None
    for name in ('video', 'frame', 'bbox'):
        if name not in r:
            raise BoxesInputError(path, 'missing field', i, name)
    video, frame = r['video'], r['frame']
    if not isinstance(video, str) or not video:
        raise BoxesInputError(path, f'expected a video id (str), got {video!r}', i, 'video')
    if not _is_int(frame) or frame < 0:
        raise BoxesInputError(path, f'expected an int >= 0, got {frame!r}', i, 'frame')
    return _video_name(video), frame


def _bbox(path, r, i) -> list:
    """Record ``i``'s checked COCO ``[x, y, w, h]``."""
    if 'bbox' not in r:
        raise BoxesInputError(path, 'missing field', i, 'bbox')
    b = r['bbox']
    if (not isinstance(b, (list, tuple)) or len(b) != 4
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in b)
            or not all(np.isfinite(b))):
        raise BoxesInputError(path, f'expected [x, y, w, h] (4 finite numbers), got '
                              f'{b!r:.80}', i, 'bbox')
    if b[2] <= 0 or b[3] <= 0:
        raise BoxesInputError(path, f'width and height must be > 0 (COCO [x, y, w, h]), '
                              f'got {b!r}', i, 'bbox')
    return b


def _score(path, r, i) -> float:
    """Record ``i``'s checked score (default 1)."""
    s = r.get('score', 1.0)
    if not isinstance(s, (int, float)) or isinstance(s, bool) or not np.isfinite(s):
        raise BoxesInputError(path, f'expected a number, got {s!r}', i, 'score')
    return s


def _table(source, keys, frames, boxes, scores, score_thr) -> BoxTable:
    """The boxes as ``x1, y1, x2, y2, score`` by video and frame, best first;
    those below ``score_thr`` dropped."""
    n = len(keys)
    videos: Dict[str, Dict[int, np.ndarray]] = {}
    if not n:
        return BoxTable(source, videos, 0, 0)
    xyxy = xywh_to_xyxy(np.asarray(boxes, np.float64))
    arr = np.concatenate([xyxy, np.asarray(scores, np.float64)[:, None]], 1).astype(np.float32)
    keep = arr[:, 4] >= score_thr
    by = {}
    for j in np.flatnonzero(keep).tolist():
        by.setdefault((keys[j], frames[j]), []).append(j)
    for (video, frame), rows in by.items():
        a = arr[rows]
        videos.setdefault(video, {})[frame] = a[np.argsort(-a[:, 4], kind='stable')]
    return BoxTable(source, videos, n, int(keep.sum()))
