"""Online demo: people, poses and actions from a video, a camera or a folder of frames.

Writes the ActionStream events as JSONL (one event a line, flushed as it
goes), optionally an annotated video (skeletons, track ids, action labels, a
confidence bar) and nav2 costmaps (``--costmap``, through
``lowlight_mm.social.stream.CostmapWriter``), and prints live FPS and the
per-stage latency. Ctrl-C stops it cleanly: every line written is a whole
event and the files are closed. Example::

    python tools/demo/video_actions.py clip.mp4 \\
        --det-config mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py --det-checkpoint det.pth \\
        --pose-config configs/pose/sikr_fastpose-r18_toy-128x96.py --pose-checkpoint pose.pth \\
        --action-config configs/action/stgcn_toy5-keypoint-2d.py --action-checkpoint act.pth \\
        --labels toy --thresholds thresholds.json --out-jsonl events.jsonl --out-video out.mp4

``SOURCE`` is a video file, a folder of frames, or a camera index (``0``).
Exit codes: 0 done (or interrupted cleanly), 2 bad input.
"""
import argparse
import json
import os.path as osp
import sys
import time

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402

COCO_SKELETON = [(15, 13), (13, 11), (16, 14), (14, 12), (11, 12), (5, 11), (6, 12), (5, 6),
                 (5, 7), (6, 8), (7, 9), (8, 10), (1, 2), (0, 1), (0, 2), (1, 3), (2, 4),
                 (3, 5), (4, 6)]
TOY_NAMES = ('drink', 'jump', 'pickup', 'sit down', 'stand up')


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('source', help='video file, folder of frames, or camera index')
    p.add_argument('--det-config', help='mmdet config')
    p.add_argument('--det-checkpoint', help='mmdet checkpoint')
    p.add_argument('--det-score-thr', type=float, default=0.5)
    p.add_argument('--boxes', help='precomputed boxes JSON instead of a detector '
                   '(docs/extract_poses.md; the video id is --video-id)')
    p.add_argument('--video-id', help='id of SOURCE in --boxes (default: its file stem)')
    p.add_argument('--pose-config', required=True)
    p.add_argument('--pose-checkpoint', required=True)
    p.add_argument('--action-config', help='MMAction2 skeleton recogniser config')
    p.add_argument('--action-checkpoint')
    p.add_argument('--thresholds', help='keypoint score threshold: a number or a '
                   'fit_threshold.py JSON')
    p.add_argument('--labels', help="class names: a file (one a line), 'toy', or 'arid5' "
                   '(NTU-60 model restricted to the ARID-5 classes)')
    p.add_argument('--det-every', type=int, default=1, help='detect every k-th frame')
    p.add_argument('--window', type=int, default=48, help='frames per action window')
    p.add_argument('--stride', type=int, default=8, help='classify every s-th frame')
    p.add_argument('--smoothing', type=float, default=0.5)
    p.add_argument('--max-frames', type=int, help='stop after this many frames')
    p.add_argument('--out-jsonl', help='events, one JSON object a line')
    p.add_argument('--out-video', help='annotated video (.mp4 or .avi)')
    p.add_argument('--costmap', help='folder for nav2 costmaps (lowlight_mm.social)')
    p.add_argument('--costmap-every', type=int, default=10)
    p.add_argument('--camera', type=float, nargs=6,
                   metavar=('FX', 'FY', 'CX', 'CY', 'HEIGHT', 'PITCH'),
                   help='camera for --costmap (default fx=fy=width, centre, 1.2 m, 0.3 rad)')
    p.add_argument('--grid', type=float, nargs=5, default=(0.0, -4.0, 8.0, 8.0, 0.05),
                   metavar=('X0', 'Y0', 'SX', 'SY', 'RES'), help='costmap extent (m)')
    p.add_argument('--print-every', type=int, default=30, help='frames between FPS lines')
    p.add_argument('--device', default='cpu')
    return p.parse_args(argv)


def _labels(spec):
    from lowlight_mm.apis.stream import ARID5_NAMES, ARID5_NTU60_SUBSET
    if spec is None:
        return None, None
    if spec == 'toy':
        return list(TOY_NAMES), None
    if spec == 'arid5':
        return list(ARID5_NAMES), list(ARID5_NTU60_SUBSET)
    try:
        with open(spec, encoding='utf-8') as f:
            names = [ln.strip() for ln in f if ln.strip()]
    except OSError as e:
        raise CLIError(f'--labels {spec}: cannot read: {e}') from None
    return names, None


def draw(img, event, labels_on=True):
    """Skeletons, ids, labels and a confidence bar on a copy of ``img``."""
    import cv2
    import numpy as np
    out = img.copy()
    for tr in event['tracks']:
        rng = np.random.default_rng(tr['id'])
        col = tuple(int(c) for c in rng.integers(64, 256, 3))
        x1, y1, x2, y2 = (int(round(v)) for v in tr['bbox'])
        cv2.rectangle(out, (x1, y1), (x2, y2), col, 1)
        kp, sc = tr['keypoints'], tr['scores']
        for a, b in COCO_SKELETON:
            if sc[a] > 0 and sc[b] > 0:
                cv2.line(out, (int(kp[a][0]), int(kp[a][1])), (int(kp[b][0]), int(kp[b][1])),
                         col, 1, cv2.LINE_AA)
        text = f"#{tr['id']}"
        if labels_on and tr['action'] is not None:
            text += f" {tr['action']}"
            bar = int(round(40 * tr['action_prob']))
            cv2.rectangle(out, (x1, max(0, y1 - 4)), (x1 + 40, max(0, y1 - 1)), (60, 60, 60), -1)
            cv2.rectangle(out, (x1, max(0, y1 - 4)), (x1 + bar, max(0, y1 - 1)), col, -1)
        cv2.putText(out, text, (x1, max(10, y1 - 6)), cv2.FONT_HERSHEY_SIMPLEX, 0.35, col, 1,
                    cv2.LINE_AA)
    return out


class Outputs:
    """The files of a run; closed on any exit, so an interrupt leaves them valid."""

    def __init__(self, args):
        self.args = args
        self.jsonl = open(args.out_jsonl, 'w', encoding='utf-8') if args.out_jsonl else None
        self.video = None
        self.costmap = None
        self.events = 0

    def write(self, event, frame):
        if self.jsonl is not None:
            # One write per whole line: an interrupt falls between lines, never in one.
            self.jsonl.write(json.dumps(event) + '\n')
            self.jsonl.flush()
        if self.args.out_video:
            import cv2
            if self.video is None:
                h, w = frame.shape[:2]
                fourcc = 'MJPG' if self.args.out_video.lower().endswith('.avi') else 'mp4v'
                self.video = cv2.VideoWriter(self.args.out_video,
                                             cv2.VideoWriter_fourcc(*fourcc), 30.0, (w, h))
            self.video.write(draw(frame, event))
        if self.args.costmap:
            if self.costmap is None:
                self.costmap = _costmap_writer(self.args, frame.shape[:2])
            self.costmap.update(event, frame)
        self.events += 1

    def close(self):
        if self.jsonl is not None:
            self.jsonl.close()
        if self.video is not None:
            self.video.release()
        if self.costmap is not None:
            self.costmap.close()


def _costmap_writer(args, shape):
    from lowlight_mm.social.camera import GroundCamera
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.stream import CostmapWriter
    h, w = shape
    fx, fy, cx, cy, height, pitch = args.camera or (w, w, w / 2, h / 2, 1.2, 0.3)
    camera = GroundCamera.from_intrinsics(fx, fy, cx, cy, height, pitch)
    grid = GridSpec.from_extent(*args.grid)
    return CostmapWriter(args.costmap, camera, grid, every=args.costmap_every)


class _Frames:
    """The source's frames, each kept for the outputs (the stream yields events only)."""

    def __init__(self, source, fps=None):
        from lowlight_mm.apis.inference import iter_frames
        self.it = iter_frames(source, on_bad='skip', fps=fps)
        self.last = {}

    def __iter__(self):
        for fr in self.it:
            self.last = {fr.index: fr.image}
            yield fr


@cli_main
def main(argv=None):
    args = parse_args(argv)
    if (args.det_config is None) == (args.boxes is None):
        raise CLIError('give --det-config/--det-checkpoint or --boxes')
    if (args.action_config is None) != (args.action_checkpoint is None):
        raise CLIError('--action-config and --action-checkpoint go together')
    for name in ('pose_checkpoint', 'det_checkpoint', 'action_checkpoint', 'boxes'):
        v = getattr(args, name)
        if v and not osp.exists(v):
            raise CLIError(f'--{name.replace("_", "-")} {v}: no such file')
    source = int(args.source) if args.source.isdigit() else args.source
    if not isinstance(source, int) and not osp.exists(source):
        raise CLIError(f'{source}: no such video, folder or camera index')
    labels, subset = _labels(args.labels)

    from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector
    from lowlight_mm.apis.stream import STAGES, ActionStream
    det = hook = None
    if args.boxes:
        from lowlight_mm.apis.boxes import read_boxes
        table = read_boxes(args.boxes, score_thr=args.det_score_thr)
        vid = args.video_id or osp.splitext(osp.basename(str(source).rstrip('/')))[0]
        if table.key_of(vid) is None:
            raise CLIError(f'--boxes {args.boxes}: no boxes of video {vid!r} (--video-id)')

        def hook(index, _boxes):
            return table.boxes(vid, index)
    else:
        det = PersonDetector(args.det_config, args.det_checkpoint, device=args.device,
                             score_thr=args.det_score_thr)
    pose = BatchTopdownPose(args.pose_config, args.pose_checkpoint, device=args.device)
    action = (args.action_config, args.action_checkpoint) if args.action_config else None
    thr = args.thresholds
    if thr is not None and not osp.isfile(thr):
        try:
            thr = float(thr)
        except ValueError:
            raise CLIError(f'--thresholds {thr}: neither a number nor a file') from None
    rec = ActionStream(det, pose, action, thr, labels=labels, class_subset=subset,
                       det_every=args.det_every, window=args.window, stride=args.stride,
                       smoothing=args.smoothing, boxes_hook=hook, device=args.device)
    frames = _Frames(source)
    outs = Outputs(args)
    t0 = time.perf_counter()
    n, interrupted, first_label = 0, False, None
    try:
        for event in rec(frames):
            outs.write(event, frames.last.get(event['frame']))
            n += 1
            if first_label is None and any(t['action'] for t in event['tracks']):
                first_label = (event['frame'], time.perf_counter() - t0)
            if args.print_every and n % args.print_every == 0:
                dt = time.perf_counter() - t0
                ms = ', '.join(f'{k} {event["timing"][k]:.0f}' for k in STAGES)
                print(f'frame {event["frame"]}: {n / dt:.1f} FPS; last frame ms: {ms}',
                      flush=True)
            if args.max_frames and n >= args.max_frames:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        outs.close()
    dt = time.perf_counter() - t0
    st = rec.stats
    means = ', '.join(f'{k} {rec.timing_total[k] / max(n, 1):.1f}' for k in STAGES)
    print(f'video_actions: {n} frames in {dt:.1f} s ({n / max(dt, 1e-9):.1f} FPS); mean ms: '
          f'{means}; {st["missing_frames"]} missing/corrupt frame(s) skipped'
          + ('; interrupted' if interrupted else ''))
    if first_label is not None:
        print(f'first action label at frame {first_label[0]}, {first_label[1]:.2f} s after start')
    if isinstance(source, int) and not interrupted and not args.max_frames:
        print(f'video_actions: camera {source} stopped giving frames', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
