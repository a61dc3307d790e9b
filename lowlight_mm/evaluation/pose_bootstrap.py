"""Paired bootstrap of COCO keypoint AP over images: how sure is a night gain?

COCO's keypoint evaluation matches detections to ground truth image by image
(``COCOeval.evaluateImg``) and only then pools the matches into precision /
recall (``accumulate``). So AP on a bootstrap resample of the images (drawn
with replacement, a duplicate counted as another image) is the pooled AP of
the resampled images' matches, with no new matching. :func:`image_matches`
runs the matching once (xtcocotools, as mmpose's ``CocoMetric``: OKS with
COCO's sigmas, ``use_area=True``); :func:`pooled_ap` is COCO's accumulate
(101 recall points, the precision envelope) on any multiset of images; and
:func:`bootstrap_ap_diff` resamples the images, the same draw for both
models, for the AP difference and its percentile interval.
"""
import numpy as np

__all__ = ['image_matches', 'pooled_ap', 'bootstrap_ap_diff']

REC_THRS = np.linspace(0.0, 1.00, 101)


def image_matches(gt_json, results_json, sigmas=None):
    """Per-image detection matches of a COCO keypoint result file.

    Args:
        gt_json (str): COCO ground-truth annotation file.
        results_json (str): COCO keypoint results (``*.keypoints.json`` as
            ``CocoMetric`` writes them).
        sigmas (np.ndarray, optional): (17,) OKS sigmas; COCO's by default
            (COCOeval's own).

    Returns:
        dict: image id -> ``(scores (D,), matched (T, D) bool, ignored (T, D)
        bool, num_gt int)`` at COCO's 10 OKS thresholds, area 'all', the
        keypoint max-detections (20); and ``'_stats'``: COCOeval's AP over
        all images, for checking.
    """
    import contextlib
    import io

    from xtcocotools.coco import COCO
    from xtcocotools.cocoeval import COCOeval

    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(gt_json)
        dt = gt.loadRes(results_json)
        ev = COCOeval(gt, dt, 'keypoints', None if sigmas is None else np.asarray(sigmas),
                      use_area=True)
        ev.params.useSegm = None
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    p = ev.params
    max_det = p.maxDets[-1]
    n_area, n_img = len(p.areaRng), len(p.imgIds)
    out = {}
    for i, img_id in enumerate(p.imgIds):
        e = ev.evalImgs[0 * n_area * n_img + 0 * n_img + i]  # category 0, area 'all'
        if e is None:
            continue
        order = np.argsort(-np.asarray(e['dtScores'][:max_det]), kind='mergesort')
        out[img_id] = (np.asarray(e['dtScores'][:max_det])[order],
                       np.asarray(e['dtMatches'])[:, :max_det][:, order] > 0,
                       np.asarray(e['dtIgnore'])[:, :max_det][:, order].astype(bool),
                       int(np.count_nonzero(np.asarray(e['gtIgnore']) == 0)))
    out['_stats'] = float(ev.stats[0])
    return out


def pooled_ap(matches, img_ids):
    """COCO's AP (mean over the OKS thresholds) of the matches of ``img_ids``.

    Args:
        matches (dict): from :func:`image_matches`.
        img_ids (sequence): image ids, repeats allowed (a bootstrap draw).

    Returns:
        float: AP in [0, 1] (-1 when no ground truth is counted, as COCO).
    """
    parts = [matches[i] for i in img_ids if i in matches]
    if not parts:
        return -1.0
    npig = sum(p[3] for p in parts)
    if npig == 0:
        return -1.0
    scores = np.concatenate([p[0] for p in parts])
    order = np.argsort(-scores, kind='mergesort')
    dtm = np.concatenate([p[1] for p in parts], 1)[:, order]
    dtig = np.concatenate([p[2] for p in parts], 1)[:, order]
    tps = np.cumsum(dtm & ~dtig, 1, dtype=np.float64)
    fps = np.cumsum(~dtm & ~dtig, 1, dtype=np.float64)
    aps = []
    for tp, fp in zip(tps, fps):
        if tp.size == 0:
            aps.append(0.0)
            continue
        rc = tp / npig
        pr = tp / (fp + tp + np.spacing(1))
        pr = np.maximum.accumulate(pr[::-1])[::-1]  # the precision envelope
        idx = np.searchsorted(rc, REC_THRS, side='left')
        q = np.where(idx < len(pr), pr[np.minimum(idx, len(pr) - 1)], 0.0)
        aps.append(float(q.mean()))
    return float(np.mean(aps))


def bootstrap_ap_diff(matches_a, matches_b, n_boot=1000, seed=0, alpha=0.05):
    """AP(b) - AP(a) with a paired percentile bootstrap interval over images.

    Args:
        matches_a, matches_b (dict): :func:`image_matches` of two models on
            the same images (e.g. M_b and M_a on night val).
        n_boot (int): resamples.
        seed (int): seed of the draws.
        alpha (float): 1 - the interval's coverage.

    Returns:
        dict: ``ap_a``, ``ap_b``, ``diff``, ``ci95`` [lo, hi], ``n_images``,
        ``n_boot``, ``seed``, ``method``.
    """
    ids = sorted(set(k for k in matches_a if k != '_stats')
                 | set(k for k in matches_b if k != '_stats'))
    ap_a, ap_b = pooled_ap(matches_a, ids), pooled_ap(matches_b, ids)
    rng = np.random.default_rng(seed)
    diffs = np.empty(n_boot)
    for k in range(n_boot):
        draw = [ids[j] for j in rng.integers(0, len(ids), len(ids))]
        diffs[k] = pooled_ap(matches_b, draw) - pooled_ap(matches_a, draw)
    lo, hi = np.quantile(diffs, [alpha / 2, 1 - alpha / 2])
    return dict(ap_a=ap_a, ap_b=ap_b, diff=ap_b - ap_a, ci95=[float(lo), float(hi)],
                n_images=len(ids), n_boot=int(n_boot), seed=int(seed),
                method='AP recomputed on images resampled with replacement (paired: one '
                       'draw for both models), percentile interval')
