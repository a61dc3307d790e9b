"""Reader for what AlphaPose writes: ``alphapose-results.json``, PoseFlow, OpenPose formats.

* a list of ``{image_id, category_id, keypoints, score, box, idx}`` records
  (:func:`read_alphapose`);
* PoseFlow's dict keyed by image holding such records (with ``new_pid``);
* ``--format cmu`` / ``--format open``: a dict keyed by image holding
  OpenPose-18 ``bodies[].joints`` / ``people[].pose_keypoints_2d``.

Parsing is vectorised: one JSON parse (orjson when installed, else ``json``)
and one ``np.array`` per field. Only
when that fast path fails does a per-record pass run, to name the record and
field at fault. Pure numpy and the stdlib.
"""
from typing import Mapping, Optional

import numpy as np

from .detections import Detections, keypoint_boxes, sanitize, xyxy_to_xywh
from .parsing import (BridgeInputError, checked_array, frames_of, keypoint_layout, load_json,
                      record_field, track_ids_of)

__all__ = ['read_alphapose', 'alphapose_from_data']


def _alphapose_records(path, recs: list, frame_map, frame_base, layout) -> Detections:
    n = len(recs)
    if n == 0:
        return Detections.empty(layout or 'coco17', str(path))
    ids = record_field(recs, 'image_id', path)
    flat = checked_array(record_field(recs, 'keypoints', path), np.float32, path, 'keypoints',
                  'a flat list of numbers [x, y, c] x K')
    if flat.ndim != 2:
        raise BridgeInputError(path, f'expected a flat list [x, y, c] x K, got shape '
                               f'{flat.shape[1:]}', 0, 'keypoints')
    if flat.shape[1] % 3:
        raise BridgeInputError(path, f'{flat.shape[1]} numbers is not a multiple of 3 '
                               '([x, y, c] per keypoint)', 0, 'keypoints')
    k = flat.shape[1] // 3
    lay = keypoint_layout(path, layout, k, 0)
    if lay.num_keypoints != k:
        raise BridgeInputError(path, f'{k} keypoints, but layout {lay.name} has '
                               f'{lay.num_keypoints}', 0, 'keypoints')
    flat = flat.reshape(n, k, 3)
    kpts = np.ascontiguousarray(flat[..., :2])
    scores = np.ascontiguousarray(flat[..., 2])

    raw_score = record_field(recs, 'score', path, None)
    if any(s is not None for s in raw_score):
        score = checked_array([np.nan if s is None else s for s in raw_score], np.float32,
                       path, 'score', 'a number')
        # AlphaPose: score = mean(c) + box_score + 1.25 * max(c); undo it.
        with np.errstate(invalid='ignore'):
            mean_c = scores.sum(1) / np.float32(k)
            box_scores = score - mean_c - 1.25 * scores.max(1)
        box_scores = np.where(np.isfinite(box_scores), np.clip(box_scores, 0, 1),
                              mean_c).astype(np.float32)
    else:
        box_scores = (scores.sum(1) / np.float32(k)).astype(np.float32)

    num_invalid, source_scores = sanitize(kpts, scores, keep_source=True)

    raw_box = record_field(recs, 'box', path, None)
    have = [i for i, b in enumerate(raw_box) if b is not None]
    if len(have) == n:
        boxes = checked_array(raw_box, np.float32, path, 'box', '4 numbers [x, y, w, h]')
    else:  # the box is optional in older AlphaPose output: bound the keypoints
        boxes = xyxy_to_xywh(keypoint_boxes(kpts, scores > 0))
        if have:
            boxes[have] = checked_array([raw_box[i] for i in have], np.float32, path, 'box',
                                 '4 numbers [x, y, w, h]')
    if boxes.shape != (n, 4):
        raise BridgeInputError(path, 'expected 4 numbers [x, y, w, h], got shape '
                               f'{boxes.shape[1:]}', have[0] if have else None, 'box')

    pid = record_field(recs, 'new_pid', path, None)
    if any(p is None for p in pid):
        pid = record_field(recs, 'idx', path, None)
    return Detections(frames_of(ids, path, frame_map, frame_base), kpts, scores,
                      boxes, box_scores, track_ids_of(pid), lay.name, str(path),
                      num_invalid=num_invalid, source_scores=source_scores)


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
    return alphapose_from_data(path, load_json(path), frame_map, frame_base, layout)


def alphapose_from_data(path, data, frame_map, frame_base, layout) -> Detections:
    """:func:`read_alphapose` on ``data``, the file at ``path`` already parsed."""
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
