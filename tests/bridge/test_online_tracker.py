"""The online tracker: the offline linker's rule, one frame at a time."""
import numpy as np
import pytest

from lowlight_mm.bridge.tracking import OnlineTracker, link_tracks, match_pairs
from lowlight_mm.testing.poses import synthetic_tracks


def _flatten(kp, sc, present, rng):
    rows = []
    for t in range(kp.shape[1]):
        ps = [p for p in range(kp.shape[0]) if present[p, t]]
        rng.shuffle(ps)  # detections come in any order within a frame
        rows += [(t, p) for p in ps]
    f = np.array([r[0] for r in rows])
    who = np.array([r[1] for r in rows])
    k = kp[who, f]
    s = sc[who, f]
    lo, hi = k.min(1), k.max(1)
    return f, who, np.concatenate([lo, hi - lo], 1), k, s


@pytest.mark.parametrize('method', ['hungarian', 'greedy'])
@pytest.mark.parametrize('seed, people, missing, max_gap', [
    (0, 4, 0.2, 3), (1, 4, 0.2, 3), (2, 4, 0.2, 3),
    # crowded and gappy: several candidates a track, gaps past the pairs
    # scored up front (link_tracks' on-demand path)
    (3, 6, 0.5, 10), (4, 6, 0.5, 10)])
def test_online_ids_equal_link_tracks(method, seed, people, missing, max_gap):
    rng = np.random.default_rng(seed)
    kp, sc, present = synthetic_tracks(60, people, missing=missing, crossing=True, seed=seed)
    f, who, boxes, k, s = _flatten(kp, sc, present, rng)
    offline = link_tracks(f, boxes, k, s, max_gap=max_gap, method=method)
    tr = OnlineTracker(max_gap=max_gap, method=method)
    online = np.concatenate([tr.step(int(t), boxes[f == t], k[f == t], s[f == t])
                             for t in np.unique(f)])
    np.testing.assert_array_equal(online, offline)


def test_ids_survive_a_crossing_and_a_gap():
    kp, sc, present = synthetic_tracks(40, 2, crossing=True, seed=3)
    present[:, 5:8] = False  # both missed for 3 frames, then they cross (frame ~20)
    f, who, boxes, k, s = _flatten(kp, sc, present, np.random.default_rng(0))
    tr = OnlineTracker(max_gap=3)
    ids = np.concatenate([tr.step(int(t), boxes[f == t], k[f == t], s[f == t])
                          for t in np.unique(f)])
    # one id per person, the same throughout
    assert {(p, i) for p, i in zip(who.tolist(), ids.tolist())} == {(0, 0), (1, 1)} or \
        {(p, i) for p, i in zip(who.tolist(), ids.tolist())} == {(0, 1), (1, 0)}
    # a gap longer than max_gap starts a new track
    tr = OnlineTracker(max_gap=1)
    tr.step(0, boxes[:1], k[:1], s[:1])
    assert tr.step(3, boxes[:1], k[:1], s[:1]).tolist() == [1]


def test_match_pairs_maximises_total_similarity():
    # greedy takes the best pair (0.9: t0-d0) and leaves t1-d1 at 0.1; the total
    # optimum is t0-d1 + t1-d0 = 0.8 + 0.8
    pairs = [(0.9, 0, 0), (0.8, 0, 1), (0.8, 1, 0), (0.1, 1, 1)]
    assert match_pairs(pairs, 'greedy') == {0: 0, 1: 1}
    assert match_pairs(pairs, 'hungarian') == {1: 0, 0: 1}
    assert match_pairs([], 'hungarian') == {}
