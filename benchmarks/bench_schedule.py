"""Benchmark: the detection schedule's measures over several toy videos, not one.

bench_stream.py measures the schedule on one video (seed 0), where one
recogniser window of one person is 8 of 146 labelled track-frames: a single
flip moves the action agreement by 5.5 %. This script runs the same stream
(:class:`~lowlight_mm.apis.stream.ActionStream`: the zoo's M_b / M_a pose
models and toy ST-GCN, the pose network and the recogniser on ONNX Runtime,
flip off, boxes from the renderer on detection frames) on ``--videos`` toy
videos of the same renderer, lit and dark (``testing.videos.darken``, its
noise seeded by the video's seed), each against the same stream at
``det_every=1``, and prints per video and pooled:

* detector runs a frame, mean IoU of the followed boxes with the rendered
  ones, ID switches (and the every-frame run's);
* the accuracy of ours and of the every-frame run against the renderer's
  actions (:func:`~lowlight_mm.apis.stream_eval.action_accuracy`: labelled
  track-frames whose action is the person's drawn one), pooled over videos;
* the action agreement (:func:`~lowlight_mm.apis.stream_eval.compare_runs`):
  of the every-frame run's labelled track-frames, the share where ours gives
  the same action; pooled = all videos' agreeing track-frames over all their
  labelled ones, with a 95 % bootstrap interval that resamples whole videos,
  beside the mean, standard deviation and range of the per-video figures
  and the videos under 0.95; and each disagreeing recogniser update (a
  "flip": the person, its frames, both runs' labels and smoothed
  probabilities, the true action).

Video ``k`` is rendered with ``seed=k`` (background, colours and action
timing), 640x480, 96 frames, written as MJPG ``.avi`` as bench_stream.py
writes it, so video 0 is bench_stream.py's video. ``--actors fixed`` (the
default) keeps bench_stream.py's two people (drink walking 0.2->0.45, jump
walking 0.8->0.55 at height 0.55) on every video; ``--actors varied`` gives
video ``k`` the actions ``ACTIONS[k % 5]`` and ``ACTIONS[(k + 2) % 5]`` on the
same paths (video 0 keeps bench_stream.py's pair).

Every knob is printed in the header: the schedule (``--det-every``,
``--follow`` as JSON, e.g. ``'{"velocity_smoothing": 0}'``), the recognition
(window 48, stride 8) and the recogniser's ``--thresholds`` (a float, or a
thresholds JSON written by ``fit_threshold.py`` with ``--method``). One
thread throughout; timing is not measured here. Usage::

    python benchmarks/bench_schedule.py                        # 8 videos, M_b and M_a, lit and dark
    python benchmarks/bench_schedule.py --videos 12 --actors varied
    python benchmarks/bench_schedule.py --thresholds 0.3       # KeypointScoreFilter at 0.3, both runs
"""
import argparse
import json
import os
import os.path as osp
import shutil
import sys
import tempfile

import numpy as np

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

import lowlight_mm  # noqa: E402,F401
import bench_stream  # noqa: E402
from bench_extract import quiet, rendered_xyxy  # noqa: E402
from bench_stream import ACTION, ROOT, STRIDE, WINDOW  # noqa: E402
from lowlight_mm.apis.stream_eval import action_accuracy, assign_to_truth, compare_runs  # noqa: E402,E501
from lowlight_mm.datasets.toy_actions import ACTIONS  # noqa: E402
from lowlight_mm.testing.videos import ToyActor, darken, render_toy_frames, write_video  # noqa: E402,E501

# bench_stream.py's models, the zoo's trained ones only (the rows with a checkpoint)
POSES = {name: v for name, v in bench_stream.POSES.items() if v[1]}
# bench_stream.py's two people; 'varied' swaps their actions per video
PATHS = (dict(x=(0.2, 0.45)), dict(x=(0.8, 0.55), height=0.55))


def actors(k, mode):
    """The two ToyActors of video ``k``."""
    acts = ('drink', 'jump') if mode == 'fixed' or k == 0 else \
        (ACTIONS[k % len(ACTIONS)], ACTIONS[(k + 2) % len(ACTIONS)])
    return [ToyActor(a, **p) for a, p in zip(acts, PATHS)]


def make_video(k, mode, size, frames, tmp):
    """(lit path, dark path, rendered boxes (P, T, 4) xywh, the actions) of video ``k``."""
    h, w = size
    people = actors(k, mode)
    toy = render_toy_frames(people, frames, img_shape=(h, w), seed=k)
    lit = write_video(osp.join(tmp, f'v{k}_lit.avi'), toy.frames)
    dark = write_video(osp.join(tmp, f'v{k}_dark.avi'), darken(toy.frames, seed=k))
    return dict(lit=lit, dark=dark), toy.boxes, [a.action for a in people]


def build_models(pose_names, thresholds, threads):
    """name -> BatchTopdownPose (ONNX Runtime, flip off), and the ActionModel (ONNX Runtime)."""
    from mmaction.apis import init_recognizer
    from mmpose.apis import init_model

    from lowlight_mm.apis.inference import BatchTopdownPose
    from lowlight_mm.apis.action_model import checkpoint_classes
    from lowlight_mm.apis.stream import ActionModel
    poses = {}
    with quiet():
        for name in pose_names:
            cfg, ckpt = POSES[name]
            m = init_model(osp.join(ROOT, cfg), osp.join(ROOT, ckpt), device='cpu')
            m.test_cfg = dict(m.test_cfg or {}, flip_test=False)
            poses[name] = BatchTopdownPose(m, backend='onnxruntime', flip_test=False,
                                           threads=threads)
        act = init_recognizer(osp.join(ROOT, ACTION[0]), osp.join(ROOT, ACTION[1]),
                              device='cpu')
        # the checkpoint's class names (the renderer's action names), as
        # ActionModel((config, checkpoint)) reads them, for the accuracy
        act.dataset_meta = dict(classes=checkpoint_classes(osp.join(ROOT, ACTION[1])))
        action = ActionModel(act, thresholds=thresholds, backend='onnxruntime',
                             threads=threads)
    return poses, action


def run(video, boxes, pose, action, schedule, recognition):
    from lowlight_mm.apis.stream import ActionStream
    rec = ActionStream(None, pose, action, boxes_hook=lambda i, _: boxes[i],
                       schedule=schedule, recognition=recognition)
    return list(rec(video)), rec.stats


def labels_of(events, truth_boxes):
    """(frame, person) -> (action, action_prob, frame of its last update) of a run."""
    t = np.asarray(truth_boxes, np.float64)
    truth = np.concatenate([t[..., :2], t[..., :2] + t[..., 2:]], -1)
    out = {}
    for ev in events:
        f = ev['frame']
        boxes = np.array([tr['bbox'] for tr in ev['tracks']], np.float64).reshape(-1, 4)
        for tr, p in zip(ev['tracks'], assign_to_truth(boxes, truth[:, f]).tolist()):
            if p >= 0 and tr['action'] is not None:
                out[(f, p)] = (tr['action'], tr['action_prob'], f - tr['action_age'])
    return out


def flips(events, reference, truth_boxes, acts):
    """The recogniser updates where the two runs disagree: one line each, with both
    runs' label and smoothed probability, and the person's true action."""
    ours, ref = labels_of(events, truth_boxes), labels_of(reference, truth_boxes)
    seen = {}
    for (f, p), (a, prob, upd) in sorted(ref.items()):
        mine = ours.get((f, p))
        if mine is None or mine[0] != a:
            key = (p, upd, None if mine is None else mine[2])
            seen.setdefault(key, [f, f, a, prob, mine])[1] = f
    return [f'person {p} ({acts[p]}) frames {lo}-{hi}: every-frame {a} {prob:.3f}, ours '
            + ('nothing' if m is None else f'{m[0]} {m[1]:.3f}')
            for (p, _, _), (lo, hi, a, prob, m) in seen.items()]


def pooled(rows):
    """Pooled agreement, and the mean, std and range of the per-video ones."""
    agree = sum(r['action_agreement'] * r['labelled'] for r in rows if r['labelled'])
    total = sum(r['labelled'] for r in rows)
    per = np.array([r['action_agreement'] for r in rows if r['labelled']], np.float64)
    # a 95 % interval of the pooled figure, resampling whole videos (2000 draws, seeded)
    a = np.array([r['action_agreement'] * r['labelled'] for r in rows if r['labelled']])
    n = np.array([r['labelled'] for r in rows if r['labelled']], np.float64)
    ci = (float('nan'), float('nan'))
    if len(n) > 1:
        pick = np.random.default_rng(0).integers(0, len(n), (2000, len(n)))
        boot = a[pick].sum(1) / n[pick].sum(1)
        ci = tuple(float(v) for v in np.percentile(boot, [2.5, 97.5]))
    return dict(agree=int(round(agree)), labelled=int(total), ci=ci,
                pooled=agree / total if total else float('nan'),
                mean=float(per.mean()) if len(per) else float('nan'),
                std=float(per.std(ddof=1)) if len(per) > 1 else float('nan'),
                lo=float(per.min()) if len(per) else float('nan'),
                hi=float(per.max()) if len(per) else float('nan'),
                below=int((per < 0.95).sum()), videos=len(per),
                det_runs=float(np.mean([r['det_runs'] for r in rows])),
                iou_min=float(np.nanmin([r['box_iou'] for r in rows])),
                iou=float(np.average([r['box_iou'] for r in rows],
                                     weights=[r['followed'] for r in rows])),
                switches=int(sum(r['id_switches'] for r in rows)),
                ref_switches=int(sum(r['ref_id_switches'] for r in rows)),
                **{k: int(sum(r[k] for r in rows)) for k in
                   ('correct', 'acc_labelled', 'ref_correct', 'ref_acc_labelled')},
                acc=sum(r['correct'] for r in rows) / max(sum(r['acc_labelled']
                                                              for r in rows), 1),
                ref_acc=sum(r['ref_correct'] for r in rows) / max(
                    sum(r['ref_acc_labelled'] for r in rows), 1))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--videos', type=int, default=8, help='videos, seeds 0..N-1')
    p.add_argument('--first', type=int, default=0, help='first seed')
    p.add_argument('--actors', choices=['fixed', 'varied'], default='fixed')
    p.add_argument('--frames', type=int, default=96)
    p.add_argument('--size', type=int, nargs=2, default=(480, 640), metavar=('H', 'W'))
    p.add_argument('--poses', nargs='+', default=['M_b', 'M_a'], choices=sorted(POSES))
    p.add_argument('--lights', nargs='+', default=['lit', 'dark'], choices=['lit', 'dark'])
    p.add_argument('--det-every', type=int, default=5)
    p.add_argument('--follow', type=json.loads, default={},
                   help='FollowRule fields as JSON (default: the shipped rule)')
    p.add_argument('--recognition', type=json.loads, default={},
                   help='Recognition fields as JSON beside window 48, stride 8')
    p.add_argument('--thresholds', default=None,
                   help="the recogniser's KeypointScoreFilter threshold: a float, or a "
                   'thresholds JSON (with --method); default: the config\'s (0, none)')
    p.add_argument('--method', default='otsu', help='method of a thresholds JSON')
    p.add_argument('--threads', type=int, default=1)
    p.add_argument('--json', help='write every row and the pooled figures here')
    p.add_argument('--dump-scores', metavar='PREFIX',
                   help="save the every-frame runs' joint scores as PREFIX_<pose>_<light>.npy "
                   '(fit_threshold.py reads them)')
    args = p.parse_args(argv)
    import torch

    from lowlight_mm.apis.follow import Schedule
    from lowlight_mm.apis.stream import Recognition
    torch.set_num_threads(args.threads)
    thresholds = args.thresholds
    if thresholds is not None:
        try:
            thresholds = float(thresholds)
        except ValueError:
            thresholds = dict(file=thresholds, method=args.method)
    sched = Schedule(det_every=args.det_every, follow=dict(args.follow))
    ref_sched = Schedule(det_every=1, follow=dict(args.follow))
    recog = Recognition(**dict(dict(window=WINDOW, stride=STRIDE), **args.recognition))
    size = tuple(args.size)
    poses, action = build_models(args.poses, thresholds, args.threads)
    print(f'# {args.videos} videos (seeds {args.first}..{args.first + args.videos - 1}, '
          f'actors {args.actors}), {size[1]}x{size[0]}, {args.frames} frames, MJPG avi; '
          f'schedule {sched}; every-frame reference det_every 1; recognition {recog}; '
          f'{action.filter_note}; pose and recogniser on ONNX Runtime, {args.threads} '
          f'thread(s), flip off; boxes: rendered on detection frames; load average '
          f'{os.getloadavg()[0]:.1f}', flush=True)
    tmp = tempfile.mkdtemp(prefix='bench_schedule_')
    rows = {(m, li): [] for m in args.poses for li in args.lights}
    scores = {key: [] for key in rows}
    try:
        for k in range(args.first, args.first + args.videos):
            vids, truth, acts = make_video(k, args.actors, size, args.frames, tmp)
            boxes = rendered_xyxy(truth)
            for m in args.poses:
                for li in args.lights:
                    ref, _ = run(vids[li], boxes, poses[m], action, ref_sched, recog)
                    ev, st = run(vids[li], boxes, poses[m], action, sched, recog)
                    r = compare_runs(ev, ref, truth)
                    # against the renderer's actions: ours, and the every-frame run
                    acc, ref_acc = action_accuracy(ev, truth, acts), \
                        action_accuracy(ref, truth, acts)
                    r.update(video=k, pose=m, light=li, actions=acts,
                             redetections=st['redetections'], correct=acc['correct'],
                             acc_labelled=acc['labelled'], ref_correct=ref_acc['correct'],
                             ref_acc_labelled=ref_acc['labelled'])
                    r['flips'] = flips(ev, ref, truth, acts)
                    if args.dump_scores:
                        scores[(m, li)].append(np.concatenate(
                            [np.asarray(t['scores'], np.float32)[None] for e in ref
                             for t in e['tracks']] or [np.zeros((0, 17), np.float32)]))
                    rows[(m, li)].append(r)
                    print(f'schedule video {k} ({"+".join(acts)}) {m} {li}: '
                          f'{r["det_runs"]:.3f} detector runs a frame '
                          f'({st["redetections"]} off schedule), box IoU '
                          f'{r["box_iou"]:.3f} over {r["followed"]}, ID switches '
                          f'{r["id_switches"]} (every-frame {r["ref_id_switches"]}), '
                          f'action agreement {r["action_agreement"]:.3f} of '
                          f'{r["labelled"]}; accuracy (renderer\'s actions) ours '
                          f'{acc["accuracy"]:.3f}, every-frame {ref_acc["accuracy"]:.3f}'
                          + ''.join(f'\n  flip: {x}' for x in r['flips']), flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out = {}
    for (m, li), rs in rows.items():
        s = out[f'{m} {li}'] = pooled(rs)
        print(f'pooled {m} {li} over {s["videos"]} videos: agreement {s["pooled"]:.3f} '
              f'({s["agree"]}/{s["labelled"]}; 95 % over videos {s["ci"][0]:.3f}-'
              f'{s["ci"][1]:.3f}), per video mean {s["mean"]:.3f} sd '
              f'{s["std"]:.3f} range {s["lo"]:.3f}-{s["hi"]:.3f}, {s["below"]} video(s) '
              f'under 0.95; detector runs a frame {s["det_runs"]:.3f}, box IoU {s["iou"]:.3f} '
              f'(worst video {s["iou_min"]:.3f}), ID switches {s["switches"]} (every-frame '
              f'{s["ref_switches"]}); accuracy ours {s["acc"]:.3f} '
              f'({s["correct"]}/{s["acc_labelled"]}), every-frame {s["ref_acc"]:.3f} '
              f'({s["ref_correct"]}/{s["ref_acc_labelled"]})', flush=True)
    for (m, li), sc in scores.items():
        if sc:  # the every-frame runs' joint scores, for fit_threshold.py
            np.save(f'{args.dump_scores}_{m}_{li}.npy', np.concatenate(sc))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(dict(args=vars(args), rows={f'{m} {li}': rs for (m, li), rs in
                                                  rows.items()}, pooled=out), f, indent=1,
                      default=str)
    print(f'# load average after: {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
