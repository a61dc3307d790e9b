"""Benchmark: AlphaPose JSON -> MMAction2 skeleton pickle, end to end.

The paper's scale is about 3M keypoint detections (one (x, y, c) triple each)
from 2,630 videos. This script writes a synthetic set of that size as
per-video ``alphapose-results.json`` files (2 people, 24-50 frames, 10 %
missed detections, float32 values as AlphaPose writes them), then converts it
twice, side by side in this process:

* ours: :func:`lowlight_mm.bridge.skeleton.convert_videos` + ``write_annotations``
  (one parse per file, with orjson when it is installed, else ``json``;
  vectorised fields, tracks, scatter, pickle);
* peer: a straightforward per-record Python loop (``json.load``, a Python loop
  over records and keypoints, per-frame dicts, lists to arrays, ``pickle``).

Like is compared with like: one process against one, then (``--workers N``,
default 2) ours in N processes against the peer in an N-process pool over the
videos (``multiprocessing.Pool.map`` of its per-video function; the pickle is
written by the parent in both). Every contender: the same files, ``--warmup``
untimed runs, then ``--rounds`` interleaved rounds (benchmarks/protocol.py);
a figure is the median throughput over all rounds with its min-max.

Figures (one line each, ``name: ours X unit (min-max), peer Y unit (min-max), ratio Z``):

* ``tracked``: input with AlphaPose ``--pose_track`` ids; parse + group + write.
* ``untracked``: input without ids; parse + track (ours: IoU+OKS Hungarian;
  peer: greedy IoU in Python) + write.

Usage::

    python benchmarks/bench_bridge.py                # the paper's scale, 1 and 2 processes
    python benchmarks/bench_bridge.py --quick        # a tenth of it, for a smoke run
    python benchmarks/bench_bridge.py --workers 1    # one process only
"""
import argparse
import json
import multiprocessing as mp
import os
import os.path as osp
import pickle
import re
import shutil
import sys
import tempfile

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))  # benchmarks/protocol.py

from protocol import interleaved, load_average, rate_line  # noqa: E402

from lowlight_mm.bridge import parsing as bridge_parsing  # noqa: E402
from lowlight_mm.bridge.skeleton import VideoJob, convert_videos, write_annotations  # noqa
from lowlight_mm.testing.poses import alphapose_records, synthetic_tracks  # noqa

IMG_SHAPE = (240, 320)


def make_dataset(root: str, num_videos: int, tracked: bool, seed: int = 0):
    """Write ``num_videos`` AlphaPose result files; return (jobs, keypoint count)."""
    rng = np.random.default_rng(seed)
    jobs, n_kp = [], 0
    for v in range(num_videos):
        t = int(rng.integers(24, 51))
        kp, sc, pr = synthetic_tracks(t, 2, IMG_SHAPE, missing=0.1, seed=seed * 100003 + v)
        recs = alphapose_records(kp, sc, pr, tracked=tracked)
        order = rng.permutation(len(recs))  # AlphaPose does not promise an order
        path = osp.join(root, f'v{v:05d}', 'alphapose-results.json')
        os.makedirs(osp.dirname(path))
        with open(path, 'w') as f:
            json.dump([recs[i] for i in order], f)
        n_kp += len(recs) * kp.shape[2]
        jobs.append(VideoJob(path, f'v{v:05d}', 0, IMG_SHAPE, None))
    return jobs, n_kp


# --------------------------------------------------------------------------
# peer: a straightforward per-record Python loop
# --------------------------------------------------------------------------
def _iou(a, b):
    ax2, ay2, bx2, by2 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax2, bx2) - max(a[0], b[0]))
    ih = max(0.0, min(ay2, by2) - max(a[1], b[1]))
    inter = iw * ih
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def peer_video(job, num_person=2, max_gap=10, min_iou=0.1):
    """The peer's annotation of one video."""
    with open(job.path) as f:
        recs = json.load(f)
    frames = {}
    for r in recs:
        fr = int(re.search(r'(\d+)\D*$', r['image_id']).group(1))
        kps, scs = [], []
        k = r['keypoints']
        for j in range(0, len(k), 3):
            kps.append([k[j], k[j + 1]])
            scs.append(k[j + 2])
        idx = r['idx'] if isinstance(r['idx'], int) else None
        frames.setdefault(fr, []).append(dict(kp=kps, sc=scs, box=r['box'], idx=idx))
    tracks = {}
    if all(d['idx'] is not None for ds in frames.values() for d in ds):
        for fr, ds in frames.items():
            for d in ds:
                tracks.setdefault(d['idx'], {})[fr] = d
    else:  # greedy IoU linking, frame by frame
        live = []  # [track id, last frame, last box]
        for fr in sorted(frames):
            live = [t for t in live if fr - t[1] <= max_gap + 1]
            pairs = sorted(((_iou(t[2], d['box']), ti, di)
                            for ti, t in enumerate(live)
                            for di, d in enumerate(frames[fr])), reverse=True)
            used_t, used_d = set(), set()
            for s, ti, di in pairs:
                if s >= min_iou and ti not in used_t and di not in used_d:
                    used_t.add(ti)
                    used_d.add(di)
                    t, d = live[ti], frames[fr][di]
                    tracks[t[0]][fr] = d
                    t[1], t[2] = fr, d['box']
            for di, d in enumerate(frames[fr]):
                if di not in used_d:
                    tracks[len(tracks)] = {fr: d}
                    live.append([len(tracks) - 1, fr, d['box']])
    total = max(frames) + 1
    ranked = sorted(tracks, key=lambda t: -sum(sum(d['sc']) for d in tracks[t].values()))
    kp_out = np.zeros((min(num_person, len(ranked)), total, 17, 2), np.float32)
    sc_out = np.zeros(kp_out.shape[:3], np.float32)
    for m, t in enumerate(ranked[:num_person]):
        for fr, d in tracks[t].items():
            kp_out[m, fr] = d['kp']
            sc_out[m, fr] = d['sc']
    return dict(frame_dir=job.frame_dir, label=job.label, img_shape=job.img_shape,
                original_shape=job.img_shape, total_frames=total,
                keypoint=kp_out, keypoint_score=sc_out)


def peer_convert(jobs, out, workers=1):
    """The peer on every video, in one process or a ``workers``-process pool."""
    if workers > 1:
        with mp.get_context('fork').Pool(workers) as pool:
            anns = pool.map(peer_video, jobs, chunksize=max(1, len(jobs) // (8 * workers)))
    else:
        anns = [peer_video(job) for job in jobs]
    with open(out, 'wb') as f:
        pickle.dump(dict(split={'test': [a['frame_dir'] for a in anns]}, annotations=anns), f)
    return anns


def ours_convert(jobs, out, workers=1):
    anns, stats, errors = convert_videos(jobs, workers=workers, progress=False)
    assert not errors, errors[:3]
    write_annotations(anns, out, {'test': [a['frame_dir'] for a in anns]})
    return anns


def json_only(jobs):
    """The peer's floor: stdlib ``json.load`` of every file, nothing else."""
    for job in jobs:
        with open(job.path) as f:
            json.load(f)


def parse_only(jobs):
    """Our floor: the bridge's own parse of every file (orjson or json), nothing else."""
    for job in jobs:
        bridge_parsing.load_json(job.path)


def _parser():
    orjson = bridge_parsing.orjson
    return 'json (orjson not installed)' if orjson is None else f'orjson {orjson.__version__}'


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--quick', action='store_true', help='a tenth of the paper scale')
    p.add_argument('--videos', type=int, help='number of videos (default 2630, quick 263)')
    p.add_argument('--rounds', type=int, default=3, help='timed rounds of every contender')
    p.add_argument('--warmup', type=int, default=1, help='untimed runs of every contender')
    p.add_argument('--workers', type=int, default=2,
                   help='after one process against one, N processes against N (default 2; '
                   '1: only the one-process comparison)')
    args = p.parse_args(argv)
    n_videos = args.videos or (263 if args.quick else 2630)
    print(f'# every contender: {args.warmup} warm-up run(s), then {args.rounds} interleaved '
          f'rounds; median throughput (min-max); {load_average()}', flush=True)
    print(f'# knobs: videos={n_videos} (24-50 frames, 2 people, 10 % missed), '
          f'workers=1 and {args.workers}, rounds={args.rounds}, warmup={args.warmup}, '
          f'img_shape={IMG_SHAPE}, ours: parser {_parser()}, num_person=2, '
          f"tracker hungarian max_gap=10 (convert_videos' defaults); peer: json.load, "
          f'greedy IoU max_gap=10 min_iou=0.1; OMP_NUM_THREADS='
          f'{os.environ.get("OMP_NUM_THREADS", "unset")}', flush=True)
    root = tempfile.mkdtemp(prefix='bench_bridge_')
    try:
        for name, tracked in (('tracked', True), ('untracked', False)):
            data = osp.join(root, name)
            jobs, n_kp = make_dataset(data, n_videos, tracked)
            for workers in sorted({1, args.workers}):
                t = interleaved(dict(
                    ours=lambda: ours_convert(jobs, osp.join(root, 'o.pkl'), workers),
                    peer=lambda: peer_convert(jobs, osp.join(root, 'p.pkl'), workers),
                    json=lambda: json_only(jobs), parse=lambda: parse_only(jobs)),
                    args.rounds, args.warmup)
                a_ours, a_peer = t['ours'].result, t['peer'].result
                # Same input, same answer: the comparison is only fair if both agree.
                same = sum(a['keypoint'].shape == b['keypoint'].shape
                           and np.array_equal(a['keypoint'], b['keypoint'])
                           for a, b in zip(a_ours, a_peer))
                print(f'# {name}, {workers} process(es) each: {n_videos} videos, '
                      f'{n_kp / 1e6:.2f}M keypoint detections, {same}/{len(a_ours)} outputs '
                      f'identical to the peer\'s; parsing alone (one process): json.load '
                      f'{n_kp / t["json"].median / 1e6:.2f}, ours ({_parser()}) '
                      f'{n_kp / t["parse"].median / 1e6:.2f} M keypoints/s', flush=True)
                rate_line(f'{name} ({workers} process{"es" if workers > 1 else ""} each)',
                          t['ours'], t['peer'], n_kp / 1e6, 'M keypoints/s')
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f'# {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
