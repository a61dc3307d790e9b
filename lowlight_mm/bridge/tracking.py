"""Track assembly: link per-frame detections into persons, dedupe, keep the best M.

Used when the pose source carries no real track ids (AlphaPose without
``--pose_track``, most MMPose outputs). Detections are linked frame to frame
by a similarity that mixes box IoU and OKS, with Hungarian
(:func:`scipy.optimize.linear_sum_assignment`) or greedy matching, and a
track survives up to ``max_gap`` frames without a detection.

The similarities of every candidate pair (two detections at most
``max_gap + 1`` frames apart) are computed in one vectorised pass; the
frame-by-frame assignment that follows only looks them up. Pure numpy/scipy.
"""
from itertools import permutations
from typing import Optional, Tuple

import numpy as np
from scipy.optimize import linear_sum_assignment

from .formats import COCO17_SIGMAS

__all__ = ['box_iou_pairs', 'oks_pairs', 'pair_similarity', 'link_tracks',
           'match_pairs', 'OnlineTracker', 'dedupe', 'rank_tracks']

_EPS = 1e-9
_PAIR_CHUNK = 1 << 18
_GROUPS_AHEAD = 3
_BRUTE_FORCE_CELLS = 12  # up to 3 x 4 live tracks x detections: enumerate
# oks_pairs' 2 (2 sigma)^2 of COCO-17, (1, 17) float32
_COCO17_TWO_VAR = 2 * ((2 * np.asarray(COCO17_SIGMAS, np.float32)) ** 2)[None]


def box_iou_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of box pairs, element-wise.

    Args:
        a (np.ndarray): ``(P, 4)`` xywh boxes.
        b (np.ndarray): ``(P, 4)`` xywh boxes.

    Returns:
        np.ndarray: ``(P,)`` IoU in [0, 1].
    """
    ax2, ay2 = a[:, 0] + a[:, 2], a[:, 1] + a[:, 3]
    bx2, by2 = b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    # np.maximum(x, 0): what np.clip(x, 0, None) calls, without its Python wrappers
    iw = np.maximum(np.minimum(ax2, bx2) - np.maximum(a[:, 0], b[:, 0]), 0)
    ih = np.maximum(np.minimum(ay2, by2) - np.maximum(a[:, 1], b[:, 1]), 0)
    inter = iw * ih
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return inter / np.maximum(union, _EPS)


def oks_pairs(kp_a: np.ndarray, sc_a: np.ndarray, kp_b: np.ndarray,
              sc_b: np.ndarray, area: np.ndarray,
              sigmas: Optional[np.ndarray] = None) -> np.ndarray:
    """Object keypoint similarity of pose pairs, element-wise.

    COCO's OKS, ``mean_v exp(-d_v^2 / (2 area (2 sigma_v)^2))``, over the joints
    scored (> 0) in both poses; 0 when they share none.

    Args:
        kp_a (np.ndarray): ``(P, V, 2)`` keypoints.
        sc_a (np.ndarray): ``(P, V)`` scores.
        kp_b (np.ndarray): ``(P, V, 2)`` keypoints.
        sc_b (np.ndarray): ``(P, V)`` scores.
        area (np.ndarray): ``(P,)`` object scale (box area) per pair.
        sigmas (np.ndarray, optional): ``(V,)``; COCO-17's when V is 17, else 0.05.

    Returns:
        np.ndarray: ``(P,)`` OKS in [0, 1].
    """
    v = kp_a.shape[1]
    if sigmas is None and v == 17:
        two_var = _COCO17_TWO_VAR  # the products below, made once
    else:
        if sigmas is None:
            sigmas = np.full(v, 0.05, np.float32)
        two_var = 2 * ((2 * np.asarray(sigmas, np.float32)) ** 2)[None]
    # float32 throughout: numpy's float32 exp is several times faster than
    # float64's, and OKS needs no more digits than the coordinates carry.
    d = np.asarray(kp_a, np.float32) - np.asarray(kp_b, np.float32)
    d2 = d[..., 0] ** 2 + d[..., 1] ** 2  # not .sum(-1): numpy is slow on tiny axes
    e = d2 / (two_var * np.maximum(area, 1.0).astype(np.float32)[:, None])
    vis = ((sc_a > 0) & (sc_b > 0)).astype(np.float32)
    sim = np.exp(-e)
    n = vis.sum(1)
    return np.where(n > 0, np.einsum('pv,pv->p', sim, vis) / np.maximum(n, 1), 0.0)


def pair_similarity(boxes_a, kp_a, sc_a, boxes_b, kp_b, sc_b,
                    iou_weight: float = 0.5) -> np.ndarray:
    """``iou_weight * IoU + (1 - iou_weight) * OKS`` of detection pairs.

    Args:
        boxes_a, boxes_b (np.ndarray): ``(P, 4)`` xywh boxes.
        kp_a, kp_b (np.ndarray): ``(P, V, 2)`` keypoints.
        sc_a, sc_b (np.ndarray): ``(P, V)`` keypoint scores.
        iou_weight (float): Weight of IoU against OKS.

    Returns:
        np.ndarray: ``(P,)`` similarity in [0, 1].
    """
    sim = iou_weight * box_iou_pairs(boxes_a, boxes_b)
    if iou_weight < 1:
        area = 0.5 * (boxes_a[:, 2] * boxes_a[:, 3] + boxes_b[:, 2] * boxes_b[:, 3])
        sim = sim + (1 - iou_weight) * oks_pairs(kp_a, sc_a, kp_b, sc_b, area)
    return sim


def _near_pairs(starts: np.ndarray, groups: int) -> Tuple[np.ndarray, ...]:
    """All (i, j), i before j, with j's frame group 1 to ``groups`` after i's.

    Positions are sorted by frame, so each i's partners are one contiguous
    run of positions, ``[lo[i], hi[i])``, and all pairs come out of one
    vectorised pass, ordered by i, then j.

    Returns:
        tuple: ``(i, j, lo, hi)``.

    Args:
        starts (np.ndarray): ``(G + 1,)`` start of each frame group, then N.
        groups (int): How many groups ahead, >= 1.
    """
    size = np.diff(starts)
    num = len(size)
    g = np.repeat(np.arange(num), size)                    # group of each position
    lo = starts[np.minimum(g + 1, num)]
    cnt = starts[np.minimum(g + 1 + groups, num)] - lo
    i = np.repeat(np.arange(starts[-1]), cnt)
    j = np.arange(len(i)) + np.repeat(lo - (np.cumsum(cnt) - cnt), cnt)
    return i, j, lo, lo + cnt


def link_tracks(frame: np.ndarray, boxes: np.ndarray, keypoints: np.ndarray,
                scores: np.ndarray, max_gap: int = 10, method: str = 'hungarian',
                iou_weight: float = 0.5, min_similarity: float = 0.1) -> np.ndarray:
    """Link detections into tracks.

    Frame by frame, each detection is matched to a live track (one whose
    last detection is at most ``max_gap`` missing frames back) by maximum
    total similarity (``'hungarian'``) or best pair first (``'greedy'``);
    pairs below ``min_similarity`` are never linked, and an unmatched
    detection starts a track. Ids are given in order of first appearance
    (frame, then input order), so the result is deterministic.

    Args:
        frame (np.ndarray): ``(N,)`` frame indices, any order.
        boxes (np.ndarray): ``(N, 4)`` xywh boxes.
        keypoints (np.ndarray): ``(N, V, 2)`` keypoints.
        scores (np.ndarray): ``(N, V)`` keypoint scores.
        max_gap (int): Most missing frames a track may bridge.
        method (str): ``'hungarian'`` or ``'greedy'``.
        iou_weight (float): Weight of box IoU against OKS in the similarity.
        min_similarity (float): The least similarity that links two detections.

    Returns:
        np.ndarray: ``(N,)`` int64 track ids, 0-based.
    """
    if method not in ('hungarian', 'greedy'):
        raise ValueError(f"method must be 'hungarian' or 'greedy', got {method!r}")
    if max_gap < 0:
        raise ValueError(f'max_gap must be >= 0, got {max_gap}')
    n = len(frame)
    out = np.full(n, -1, np.int64)
    if n == 0:
        return out
    order = np.argsort(frame, kind='stable')
    f = np.asarray(frame)[order]
    starts_np = np.r_[np.flatnonzero(np.r_[True, f[1:] != f[:-1]]), n]
    sims = _PairSimilarities(order, starts_np, boxes, keypoints, scores, iou_weight,
                             min_similarity)
    fl = f.tolist()
    starts = starts_np.tolist()
    tid = [-1] * n          # per sorted position
    last_det = []           # per track: sorted position of its last detection
    last_f = []             # per track: its frame
    live = []               # ids of tracks that may still be continued
    limit = max_gap + 1
    for g in range(len(starts) - 1):
        a, b = starts[g], starts[g + 1]
        cur = fl[a]
        matched = None
        if live:
            live = [t for t in live if cur - last_f[t] <= limit]
        if live:
            matched = _match_frame(sims.candidates(live, last_det, g, a, b), method,
                                   len(live), b - a)
        for j in range(a, b):
            t = matched.get(j) if matched else None
            if t is None:
                t = len(last_det)
                last_det.append(j)
                last_f.append(cur)
                live.append(t)
            else:
                last_det[t] = j
                last_f[t] = cur
            tid[j] = t
    out[order] = tid
    return out


def _match_frame(pairs, method, num_tracks, num_dets):
    """One frame's ``{detection: track}`` from its candidate pairs, or None for none.

    One pair, and two pairs of distinct tracks and detections (two people
    apart, the usual frame: :func:`match_pairs`' first case), are matched
    without calling it.
    """
    if len(pairs) == 1:
        return {pairs[0][2]: pairs[0][1]}
    if len(pairs) == 2 and pairs[0][1] != pairs[1][1] and pairs[0][2] != pairs[1][2]:
        return {pairs[0][2]: pairs[0][1], pairs[1][2]: pairs[1][1]}
    return match_pairs(pairs, method, num_tracks, num_dets) if pairs else None


class _PairSimilarities:
    """The similarities :func:`link_tracks` looks up, over positions sorted by frame.

    A live track's last detection is nearly always in one of the last
    ``_GROUPS_AHEAD`` frame groups: all those pairs are scored up front in
    one vectorised pass. Pairs after longer gaps are scored on demand, a
    frame at a time, into a dict keyed ``i * n + j``.
    """

    def __init__(self, order, starts, boxes, keypoints, scores, iou_weight, min_similarity):
        n = len(order)
        self.order, self.n, self.min_similarity = order, n, min_similarity
        self.boxes, self.keypoints, self.scores = boxes, keypoints, scores
        self.iou_weight = iou_weight
        pi, pj, lo, hi = _near_pairs(starts, _GROUPS_AHEAD)
        near = np.empty(len(pi))
        for c in range(0, len(pi), _PAIR_CHUNK):  # chunks bound memory on crowded videos
            near[c:c + _PAIR_CHUNK] = self._score(pi[c:c + _PAIR_CHUNK], pj[c:c + _PAIR_CHUNK])
        group_np = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
        ok = near >= min_similarity
        # The usual lookup, a track continued from the frame group just before,
        # without a Python pass over the pairs: each position's number of
        # candidates in the next group and the first of them (similarity, j).
        nxt = np.flatnonzero(ok & (group_np[pj] == group_np[pi] + 1))
        self.n_next = np.bincount(pi[nxt], minlength=n).tolist()
        first = np.zeros(n, np.int64)
        first[pi[nxt[::-1]]] = nxt[::-1]  # the lowest pair index of each i wins
        if len(pj):
            self.nxt_j, self.nxt_s = pj[first].tolist(), near[first].tolist()
        else:  # one frame group: nothing to continue
            self.nxt_j = self.nxt_s = [0] * n
        # Any other lookup within _GROUPS_AHEAD groups: i's partners are one run
        # of positions, pair (i, j) at near_base[i] + j.
        cnt = hi - lo
        self.near_base = (np.cumsum(cnt) - cnt - lo).tolist()
        self.near, self.ok = near.tolist(), ok.tolist()
        self.group_of = group_np.tolist()
        self.far = {}

    def _score(self, pi, pj):
        """Similarities of the pairs of sorted positions ``(pi[k], pj[k])``."""
        a, b = self.order[pi], self.order[pj]
        return pair_similarity(self.boxes[a], self.keypoints[a], self.scores[a],
                               self.boxes[b], self.keypoints[b], self.scores[b],
                               self.iou_weight)

    def _score_far(self, rows, js):
        """Score the pairs of positions ``rows`` x ``js`` not scored yet."""
        n, far = self.n, self.far
        todo = [(i, j) for i in rows for j in js if i * n + j not in far]
        if todo:
            pi, pj = np.array(todo, np.int64).T
            far.update(zip((pi * n + pj).tolist(), self._score(pi, pj).tolist()))

    def candidates(self, live, last_det, g, a, b):
        """``[(similarity, track, j)]``: each live track's pairs with frame group ``g``
        (positions ``a`` to ``b``) at ``min_similarity`` or more."""
        n_next, group_of, near, ok = self.n_next, self.group_of, self.near, self.ok
        pairs, rows = [], []
        for t in live:
            i = last_det[t]
            d = g - group_of[i]
            if d == 1 and n_next[i] < 2:  # the usual case: one candidate or none
                if n_next[i]:
                    pairs.append((self.nxt_s[i], t, self.nxt_j[i]))
            elif d <= _GROUPS_AHEAD:
                base = self.near_base[i]
                pairs += [(near[base + j], t, j) for j in range(a, b) if ok[base + j]]
            else:
                rows.append(t)
        if rows:  # tracks after a longer gap: scored on demand
            js = range(a, b)
            self._score_far([last_det[t] for t in rows], js)
            n, far, least = self.n, self.far, self.min_similarity
            for t in rows:
                i = last_det[t] * n
                pairs += [(s_, t, j) for j in js if (s_ := far[i + j]) >= least]
        return pairs


def match_pairs(pairs, method: str = 'hungarian', num_tracks: Optional[int] = None,
                num_detections: Optional[int] = None) -> dict:
    """One frame's assignment of detections to live tracks.

    The step that :func:`link_tracks` runs on every frame and
    :class:`OnlineTracker` on each new one: maximum total similarity
    (``'hungarian'``) or best pair first (``'greedy'``) over the candidate
    pairs, each track and each detection used at most once.

    Args:
        pairs (list[tuple]): ``(similarity, track, detection)`` candidates,
            already at least the least similarity that links.
        method (str): ``'hungarian'`` or ``'greedy'``.
        num_tracks (int, optional): Live tracks (with ``num_detections``:
            small problems are solved by enumeration).
        num_detections (int, optional): Detections of the frame.

    Returns:
        dict: detection -> track.
    """
    matched = {}
    if not pairs:
        return matched
    if (len({p[1] for p in pairs}) == len(pairs)
            and len({p[2] for p in pairs}) == len(pairs)):
        # No track or detection has two candidates: every method links
        # them all (the usual case of people apart from each other).
        return {j: t for _, t, j in pairs}
    if method == 'greedy':
        used_t = set()
        for s, t, j in sorted(pairs, key=lambda p: (-p[0], p[1], p[2])):
            if t not in used_t and j not in matched:
                matched[j] = t
                used_t.add(t)
        return matched
    n_t = len({p[1] for p in pairs}) if num_tracks is None else num_tracks
    n_d = len({p[2] for p in pairs}) if num_detections is None else num_detections
    if n_t * n_d <= _BRUTE_FORCE_CELLS:
        return _best_matching_small(pairs)
    ts = sorted({p[1] for p in pairs})
    js = sorted({p[2] for p in pairs})
    # Non-candidates weigh 0, like leaving both unmatched, so this is
    # the maximum-weight matching over candidate pairs; they are
    # dropped after.
    mat = np.zeros((len(ts), len(js)))
    cand = np.zeros((len(ts), len(js)), bool)
    ti = {t: k for k, t in enumerate(ts)}
    ji = {j: k for k, j in enumerate(js)}
    for s, t, j in pairs:
        mat[ti[t], ji[j]] = s
        cand[ti[t], ji[j]] = True
    rows, cols = linear_sum_assignment(mat, maximize=True)
    for r, c in zip(rows.tolist(), cols.tolist()):
        if cand[r, c]:
            matched[js[c]] = ts[r]
    return matched


class OnlineTracker:
    """:func:`link_tracks`, one frame at a time, for streams.

    The same rule as the offline linker: a detection is matched to a live
    track (whose last detection is at most ``max_gap`` missing frames back)
    by :func:`match_pairs` on :func:`pair_similarity` with the track's last
    detection; pairs below ``min_similarity`` are never linked; an unmatched
    detection starts a new track, ids counting up from 0 in order of first
    appearance. Fed the frames of a video in order, it gives the ids
    :func:`link_tracks` gives.

    Args:
        max_gap (int): Most missing frames a track may bridge.
        method (str): ``'hungarian'`` or ``'greedy'``.
        iou_weight (float): Weight of box IoU against OKS.
        min_similarity (float): The least similarity that links two detections.
    """

    def __init__(self, max_gap: int = 10, method: str = 'hungarian',
                 iou_weight: float = 0.5, min_similarity: float = 0.1):
        if method not in ('hungarian', 'greedy'):
            raise ValueError(f"method must be 'hungarian' or 'greedy', got {method!r}")
        if max_gap < 0:
            raise ValueError(f'max_gap must be >= 0, got {max_gap}')
        self.max_gap, self.method = int(max_gap), method
        self.iou_weight, self.min_similarity = float(iou_weight), float(min_similarity)
        self.next_id = 0
        # id -> (last frame, box (4,), keypoints (V, 2), scores (V,))
        self.tracks = {}

    def live(self, frame: int) -> list:
        """Ids of the tracks a detection at ``frame`` may continue."""
        return [t for t, (f, *_rest) in self.tracks.items()
                if 0 < frame - f <= self.max_gap + 1]

    def step(self, frame: int, boxes: np.ndarray, keypoints: np.ndarray,
             scores: np.ndarray) -> np.ndarray:
        """Track ids of one frame's detections.

        Args:
            frame (int): The frame index; increasing from call to call (gaps
                are missing frames).
            boxes (np.ndarray): ``(n, 4)`` xywh boxes.
            keypoints (np.ndarray): ``(n, V, 2)`` keypoints.
            scores (np.ndarray): ``(n, V)`` keypoint scores.

        Returns:
            np.ndarray: ``(n,)`` int64 track ids.
        """
        n = len(boxes)
        live = self.live(frame)
        for t in [t for t, v in self.tracks.items() if frame - v[0] > self.max_gap + 1]:
            del self.tracks[t]  # past any gap a track may bridge: never matched again
        matched = {}
        if live and n:
            pos = np.arange(len(live) * n)
            ti, dj = pos // n, pos % n  # every (live track, detection) pair, track-major
            last = [self.tracks[t] for t in live]
            sim = pair_similarity(
                np.array([v[1] for v in last])[ti], np.array([v[2] for v in last])[ti],
                np.array([v[3] for v in last])[ti], np.asarray(boxes, np.float32)[dj],
                np.asarray(keypoints, np.float32)[dj], np.asarray(scores, np.float32)[dj],
                self.iou_weight)
            pairs = [(s_, live[i], j) for s_, i, j in zip(sim.tolist(), ti.tolist(),
                                                          dj.tolist())
                     if s_ >= self.min_similarity]
            matched = match_pairs(pairs, self.method, len(live), n)
        ids = np.empty(n, np.int64)
        for j in range(n):
            t = matched.get(j)
            if t is None:
                t = self.next_id
                self.next_id += 1
            ids[j] = t
            self.tracks[t] = (int(frame), np.asarray(boxes[j], np.float32),
                              np.asarray(keypoints[j], np.float32),
                              np.asarray(scores[j], np.float32))
        return ids


def _best_matching_small(pairs) -> dict:
    """Maximum-weight matching of a few (similarity, track, detection) pairs.

    The same objective as the Hungarian branch, solved by enumeration: for
    the handful of people per frame of typical videos this is much cheaper
    than building matrices for ``linear_sum_assignment``. Ties go to the
    first matching in (track, detection) order.

    Returns:
        dict: detection -> track.
    """
    ts = sorted({p[1] for p in pairs})
    js = sorted({p[2] for p in pairs})
    w = {(t, j): s for s, t, j in pairs}
    small, large, t_rows = (ts, js, True) if len(ts) <= len(js) else (js, ts, False)
    best, best_sum = [], -1.0
    for perm in permutations(large, len(small)):
        tot, links = 0.0, []
        for x, y in zip(small, perm):
            key = (x, y) if t_rows else (y, x)
            s = w.get(key)
            if s is not None:
                tot += s
                links.append(key)
        if tot > best_sum + 1e-12:
            best, best_sum = links, tot
    return {j: t for t, j in best}


def dedupe(frame: np.ndarray, track_ids: np.ndarray,
           quality: np.ndarray) -> Tuple[np.ndarray, int]:
    """Keep one detection per (frame, track): the highest ``quality``.

    Args:
        frame (np.ndarray): ``(N,)`` frame indices.
        track_ids (np.ndarray): ``(N,)`` track ids.
        quality (np.ndarray): ``(N,)`` score to rank duplicates by (ties: the
            earlier record wins).

    Returns:
        tuple[np.ndarray, int]: sorted indices of the kept detections, and the
        number of duplicates dropped.
    """
    n = len(frame)
    if n == 0:
        return np.zeros(0, np.int64), 0
    tid = np.asarray(track_ids, np.int64)
    lo = tid.min()
    key = np.asarray(frame, np.int64) * (tid.max() - lo + 1) + (tid - lo)
    if np.unique(key).size == n:  # the usual case: nothing to drop
        return np.arange(n), 0
    order = np.lexsort((np.arange(n), -np.asarray(quality, np.float64), track_ids, frame))
    fo, to = frame[order], track_ids[order]
    first = np.r_[True, (fo[1:] != fo[:-1]) | (to[1:] != to[:-1])]
    keep = np.sort(order[first])
    return keep, n - len(keep)


def rank_tracks(track_ids: np.ndarray, frame: np.ndarray,
                score_sum: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Tracks ranked by summed keypoint score, best first.

    Ties are broken by the first frame, then the track id, so the order (and
    hence which person is ``keypoint[0]``) is deterministic.

    Args:
        track_ids (np.ndarray): ``(N,)`` track id per detection.
        frame (np.ndarray): ``(N,)`` frame per detection.
        score_sum (np.ndarray): ``(N,)`` summed keypoint score per detection.

    Returns:
        tuple[np.ndarray, np.ndarray]: the track ids in rank order and their
        total scores.
    """
    if len(track_ids) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    ids, inv = np.unique(track_ids, return_inverse=True)
    total = np.bincount(inv, weights=np.asarray(score_sum, np.float64), minlength=len(ids))
    first = np.full(len(ids), np.iinfo(np.int64).max)
    np.minimum.at(first, inv, frame)
    order = np.lexsort((ids, first, -total))
    return ids[order], total[order]
