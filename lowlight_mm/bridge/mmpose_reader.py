"""Reader for what MMPose writes, into :class:`~.detections.Detections`.

The inferencer's JSON predictions (a video's ``[{frame_id, instances}]`` or
an image's ``[instance, ...]``, or a folder of per-image files),
``tools/test.py --dump`` pickles, and the per-frame ``pred_instances`` dicts
that ``mmaction.apis.pose_inference`` returns (:func:`read_mmpose`). Pure
numpy and the stdlib.
"""
import os
import os.path as osp
import pickle
from typing import Any, List, Mapping, Optional, Tuple, Union

import numpy as np

from .detections import Detections, keypoint_boxes, sanitize, xyxy_to_xywh
from .parsing import BridgeInputError, frame_index, keypoint_layout, load_json

__all__ = ['read_mmpose', 'mmpose_from_json_data', 'looks_like_mmpose']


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
    lay = keypoint_layout(path, layout, k, None)
    sc = np.ones((n, k), np.float32) if sc is None else np.array(sc, np.float32)
    if sc.shape != (n, k):
        raise BridgeInputError(path, f'expected shape {(n, k)}, got {sc.shape}', None,
                               'keypoint_scores')
    num_invalid, source_scores = sanitize(kp, sc, keep_source=True)
    boxes = xyxy_to_xywh(keypoint_boxes(kp, sc > 0) if bb is None else
                         np.asarray(bb, np.float32).reshape(n, 4))
    bs = sc.mean(1) if bs is None else np.asarray(bs, np.float32).reshape(n)
    tid = np.full(n, -1, np.int64) if tid is None else np.asarray(tid, np.int64).reshape(n)
    return Detections(np.asarray(frames, np.int64), kp, sc, boxes,
                      bs.astype(np.float32), tid, lay.name, str(path),
                      num_invalid=num_invalid, source_scores=source_scores)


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


def mmpose_from_json_data(path, data, frame_map, frame_base, layout) -> Detections:
    """:func:`read_mmpose` on ``data``, the JSON file at ``path`` already parsed."""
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
                         num_invalid=sum(p.num_invalid for p in parts),
                         source_scores=None if all(p.source_scores is None for p in parts)
                         else np.concatenate([p.raw_scores for p in parts]))
        return det
    if path.endswith(('.pkl', '.pickle')):
        try:
            with open(path, 'rb') as f:
                data = pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError) as e:
            raise BridgeInputError(path, f'cannot read: {e}') from None
        return _mmpose_pickle(path, data, frame_map, frame_base, layout)
    return mmpose_from_json_data(path, load_json(path), frame_map, frame_base, layout)


def looks_like_mmpose(data) -> bool:
    """Whether parsed JSON ``data`` is what MMPose writes (else it is AlphaPose's)."""
    if not isinstance(data, list) or not data:
        return False
    d = data[0]
    return isinstance(d, dict) and ('instances' in d or 'keypoint_scores' in d)
