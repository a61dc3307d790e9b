"""How well a detection schedule holds: a stream's events against the true boxes and an every-frame run.

On a video whose true boxes are known (the toy videos of
:mod:`lowlight_mm.testing.videos` give each figure's drawn box), a run of
:class:`~lowlight_mm.apis.stream.ActionStream` on its schedule is compared
with a run that detects on every frame:

* ``box_iou``: the mean IoU of the followed boxes (tracks on frames where the
  detector did not run) with the true boxes of the people they are;
* ``id_switches``: how often a true person's track id changes from one
  frame it is tracked on to the next (CLEAR-MOT's IDSW);
* ``action_agreement``: of the track-frames the every-frame run labels, the
  share where the same person carries the same action in this run.

:func:`action_accuracy` scores one run against the true actions instead (a
toy video's actors' actions, from the renderer): of its labelled
track-frames of true people, the share whose action is that person's.

Each track box is assigned to a true person by maximum total IoU (Hungarian),
at IoU >= ``min_iou``. Pure numpy/scipy.
"""
from typing import Dict, List, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .follow import box_iou

__all__ = ['assign_to_truth', 'compare_runs', 'action_accuracy']


def assign_to_truth(boxes: np.ndarray, truth: np.ndarray, min_iou: float = 0.3) -> np.ndarray:
    """The true person each box is, by maximum total IoU.

    Args:
        boxes (np.ndarray): ``(n, 4)`` xyxy.
        truth (np.ndarray): ``(P, 4)`` xyxy true boxes (an empty box: the
            person is not in the frame).
        min_iou (float): Least IoU of a pair.

    Returns:
        np.ndarray: ``(n,)`` int64 person index, -1 for a box that is nobody.
    """
    out = np.full(len(boxes), -1, np.int64)
    if len(boxes) == 0 or len(truth) == 0:
        return out
    iou = box_iou(boxes, truth)
    rows, cols = linear_sum_assignment(iou, maximize=True)
    for r, c in zip(rows.tolist(), cols.tolist()):
        if iou[r, c] >= min_iou:
            out[r] = c
    return out


def _per_person(events: Sequence[dict], truth_xyxy: np.ndarray, min_iou: float):
    """frame -> {person: (track id, action, box IoU)}, and the frames that detected."""
    out, detected = {}, {}
    for ev in events:
        f = ev['frame']
        tr = ev['tracks']
        boxes = np.array([t['bbox'] for t in tr], np.float64).reshape(-1, 4)
        who = assign_to_truth(boxes, truth_xyxy[:, f], min_iou)
        iou = box_iou(boxes, truth_xyxy[:, f]) if len(boxes) else np.zeros((0, 0))
        out[f] = {int(p): (t['id'], t['action'], float(iou[j, p]))
                  for j, (t, p) in enumerate(zip(tr, who.tolist())) if p >= 0}
        detected[f] = bool(ev.get('detected', True))
        # a box that is nobody counts against the box IoU as 0
        out[f].update({-1 - j: (t['id'], t['action'], 0.0)
                       for j, (t, p) in enumerate(zip(tr, who.tolist())) if p < 0})
    return out, detected


def _xyxy(truth_boxes) -> np.ndarray:
    """``(P, T, 4)`` xywh true boxes as float64 xyxy."""
    t = np.asarray(truth_boxes, np.float64)
    return np.concatenate([t[..., :2], t[..., :2] + t[..., 2:]], -1)


def _id_switches(per: Dict[int, dict], people: int) -> int:
    switches = 0
    for p in range(people):
        last = None
        for f in sorted(per):
            if p in per[f]:
                tid = per[f][p][0]
                switches += int(last is not None and tid != last)
                last = tid
    return switches


def compare_runs(events: Sequence[dict], reference: Sequence[dict], truth_boxes: np.ndarray,
                 min_iou: float = 0.3) -> dict:
    """The module's three figures, and the detector runs a frame, of one run.

    Args:
        events (list[dict]): The run's events (with ``detected``).
        reference (list[dict]): The every-frame run's events, same frames.
        truth_boxes (np.ndarray): ``(P, T, 4)`` xywh true boxes (T covers the
            frames of the events).
        min_iou (float): Least IoU that makes a box a person.

    Returns:
        dict: ``det_runs`` (detector runs a frame), ``box_iou`` (mean over
        followed track-frames, NaN without one; a followed box that is nobody
        counts 0), ``followed`` (their number), ``id_switches``,
        ``ref_id_switches`` (the every-frame run's), ``action_agreement``
        (NaN when the reference labels nothing) and ``labelled`` (the
        reference's labelled track-frames of true people).
    """
    truth = _xyxy(truth_boxes)
    ours, detected = _per_person(events, truth, min_iou)
    ref, _ = _per_person(reference, truth, min_iou)
    ious: List[float] = [v[2] for f, d in ours.items() if not detected[f] for v in d.values()]
    agree = total = 0
    for f, d in ref.items():
        for p, (_, action, _) in d.items():
            if p < 0 or action is None:
                continue
            total += 1
            mine = ours.get(f, {}).get(p)
            agree += int(mine is not None and mine[1] == action)
    people = truth.shape[0]
    return dict(det_runs=float(np.mean([detected[f] for f in detected])) if detected else 0.0,
                box_iou=float(np.mean(ious)) if ious else float('nan'), followed=len(ious),
                id_switches=_id_switches(ours, people),
                ref_id_switches=_id_switches(ref, people),
                action_agreement=agree / total if total else float('nan'), labelled=total)


def action_accuracy(events: Sequence[dict], truth_boxes: np.ndarray, actions: Sequence[str],
                    min_iou: float = 0.3) -> dict:
    """How often a run's labels are the people's true actions.

    Args:
        events (list[dict]): The run's events.
        truth_boxes (np.ndarray): ``(P, T, 4)`` xywh true boxes.
        actions (list[str]): The true action of each of the ``P`` people.
        min_iou (float): Least IoU that makes a box a person.

    Returns:
        dict: ``accuracy`` (NaN when nothing is labelled), ``correct`` and
        ``labelled`` (track-frames of true people with an action), and
        ``per_person`` (each person's accuracy, NaN where never labelled).
    """
    truth = _xyxy(truth_boxes)
    per, _ = _per_person(events, truth, min_iou)
    right = np.zeros(truth.shape[0], np.int64)
    seen = np.zeros(truth.shape[0], np.int64)
    for d in per.values():
        for p, (_, action, _) in d.items():
            if p >= 0 and action is not None:
                seen[p] += 1
                right[p] += int(action == actions[p])
    total = int(seen.sum())
    return dict(accuracy=int(right.sum()) / total if total else float('nan'),
                correct=int(right.sum()), labelled=total,
                per_person=[float(r / s) if s else float('nan') for r, s in zip(right, seen)])
