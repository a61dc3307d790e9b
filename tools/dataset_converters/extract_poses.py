"""Run a person detector (or precomputed boxes) and a top-down MMPose model over videos.

Writes the MMAction2 skeleton annotation (``--out ann.pkl``, through the
bridge: tracking, short-side scaling, ``img_shape``) or, with ``--out DIR``,
one AlphaPose results file per video. Resumable: a video already done is
skipped on a re-run. Examples::

    # a folder of .mp4/.avi (or of frame folders), precomputed boxes, labels
    python tools/dataset_converters/extract_poses.py data/clips --boxes boxes.json \\
        --pose-config configs/pose/sikr_fastpose-r18_toy-128x96.py \\
        --pose-checkpoint work_dirs/sikr_toy/epoch_20.pth --out data/ann.pkl \\
        --labels labels.txt

    # an ARID split list, an mmdet detector, 4 shards (run I = 0..3, then once more
    # without --shard to write the whole pkl from the per-video results)
    python tools/dataset_converters/extract_poses.py ARID/list/split1_test.txt \\
        --video-root ARID/clips --det-config mmdet::rtmdet/rtmdet_m_8xb32-300e_coco.py \\
        --det-checkpoint rtmdet_m.pth --pose-config CFG --pose-checkpoint CKPT \\
        --out data/arid5_test1.pkl --shard 0/4

The boxes JSON is described in docs/extract_poses.md, the labels file (the
format every tool reads) in docs/data_preparation.md.
Exit codes: 0 done, 2 bad input (nothing written), 3 some videos failed (the
others were written; the failed ones are listed).
"""
import argparse
import os.path as osp
import sys

# Runnable as a script from anywhere in the repository.
sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))
sys.path.insert(0, osp.dirname(osp.abspath(__file__)))

from lowlight_mm.apis.backends import BACKENDS  # noqa: E402
from lowlight_mm.utils.cli import (EXIT_BAD_INPUT, EXIT_OK, EXIT_PARTIAL,  # noqa: E402
                                   CLIError, cli_main)

def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description='Detect people and estimate their poses in videos (files, frame '
                    'folders or a split list); write an MMAction2 skeleton annotation '
                    'or per-video AlphaPose results.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='Boxes JSON: a list of {"video", "frame", "bbox": [x, y, w, h], "score", '
               '"category_id"} records, or a COCO object with "images" ({"id", "video", '
               '"frame"} or {"id", "file_name": "<video>/<n>.jpg"}) and "annotations"; '
               'see docs/extract_poses.md.')
    p.add_argument('input', help='a video file, a folder (videos and/or frame folders, '
                   'searched recursively), or a list file: one path a line, or an ARID '
                   'split list (idx<TAB>label<TAB>Class/clip.avi)')
    p.add_argument('--video-root', help='folder the list\'s paths are relative to '
                   '(default: the list\'s folder)')
    src = p.add_argument_group('person boxes (one of)')
    src.add_argument('--boxes', help='precomputed boxes JSON (see docs/extract_poses.md)')
    src.add_argument('--det-config', help='mmdet config (a path or mmdet::...)')
    src.add_argument('--det-checkpoint', help='mmdet checkpoint')
    src.add_argument('--det-score-thr', type=float, default=0.5,
                     help='least box score kept, for detector and boxes file (default 0.5)')
    src.add_argument('--det-cat-id', type=int, default=0,
                     help='person class index of the detector (default 0, COCO)')
    src.add_argument('--det-batch-size', type=int, default=1, help='frames per detector pass')
    src.add_argument('--frame-base', type=int, default=0,
                     help='subtract from frame numbers parsed from boxes file_name (1 if '
                          'numbered from 1)')
    src.add_argument('--max-persons', type=int,
                     help='most boxes posed per frame, highest score first (default all)')
    pose = p.add_argument_group('pose model')
    pose.add_argument('--pose-config', required=True, help='top-down MMPose config')
    pose.add_argument('--pose-checkpoint', required=True, help='its checkpoint')
    pose.add_argument('--pose-batch-size', type=int, default=64,
                      help='persons per pose forward pass (default 64)')
    pose.add_argument('--chunk', type=int, default=32,
                      help='frames decoded and processed together (default 32)')
    pose.add_argument('--device', default='cpu', help='torch device (default cpu)')
    pose.add_argument('--backend', default='torch', choices=BACKENDS,
                      help='network back-end of the pose model and detector (onnxruntime: '
                           'the lean numpy path on ONNX Runtime, CPU; onnxruntime-int8: the '
                           'same on statically quantised graphs, export_onnx.py --int8)')
    pose.add_argument('--pose-onnx', help='exported pose network (export_onnx.py); default: '
                      'exported at start-up')
    pose.add_argument('--det-onnx', help='exported detector network; default: exported at '
                      'start-up')
    out = p.add_argument_group('output')
    out.add_argument('--out', required=True,
                     help='annotation .pkl, or a folder for per-video AlphaPose results')
    out.add_argument('--work-dir', help='per-video results and manifest for --out *.pkl '
                     '(default: <out without .pkl>_poses/)')
    lab = out.add_mutually_exclusive_group()
    lab.add_argument('--labels', help='video labels: JSON {video id: int}, or text/CSV '
                     'lines "<video id>,<int>" (the one format: docs/data_preparation.md)')
    lab.add_argument('--label', type=int, help='one label for every video')
    out.add_argument('--split-name', help='split name in the pkl (default: test, or the '
                     'ARID list\'s split, e.g. test1)')
    out.add_argument('--all-classes', action='store_true',
                     help='ARID list: keep all 11 classes with ARID labels (default: ARID-5, '
                          'labelled 0-4 in ARID-5 order)')
    run = p.add_argument_group('running')
    run.add_argument('--shard', help='I/N: only every N-th video from the I-th (0 <= I < N)')
    run.add_argument('--overwrite', action='store_true', help='redo videos done before')
    run.add_argument('--strict', action='store_true',
                     help='a clip that decodes fewer frames than it has (a cut video, '
                          'unreadable frame files) fails instead of being kept with a warning')
    run.add_argument('--no-progress', action='store_true', help='no progress bar')
    br = p.add_argument_group('annotation (the bridge)')
    br.add_argument('--num-person', type=int, default=2,
                    help='persons kept per video, M (default 2)')
    br.add_argument('--short-side', type=int, help='scale keypoints so the short side is this')
    br.add_argument('--tracker', default='hungarian', choices=['hungarian', 'greedy'])
    br.add_argument('--max-gap', type=int, default=10,
                    help='most missing frames a track may bridge (default 10)')
    br.add_argument('--score-thr', type=float,
                    help='drop keypoints scoring below this at conversion time')
    br.add_argument('--filter-mode', default='zero', choices=['zero', 'interpolate'])
    br.add_argument('--drop-empty', action='store_true',
                    help='leave out videos without any person')
    br.add_argument('--check', action='store_true',
                    help='load the pkl through PoseDataset and the ST-GCN test pipeline')
    return p.parse_args(argv)


def _check_args(args):
    if (args.boxes is None) == (args.det_config is None):
        raise CLIError('give --boxes, or --det-config and --det-checkpoint')
    if args.det_config and not args.det_checkpoint:
        raise CLIError('--det-config needs --det-checkpoint')
    for name in ('det_batch_size', 'pose_batch_size', 'chunk', 'num_person'):
        if getattr(args, name) < 1:
            raise CLIError(f'--{name.replace("_", "-")} must be >= 1, got {getattr(args, name)}')
    if args.max_persons is not None and args.max_persons < 1:
        raise CLIError(f'--max-persons must be >= 1, got {args.max_persons}')
    for name in ('pose_config', 'pose_checkpoint', 'boxes', 'det_checkpoint', 'labels'):
        v = getattr(args, name)
        if v and not osp.isfile(v):
            raise CLIError(f'--{name.replace("_", "-")} {v}: no such file')
    if args.det_config and not args.det_config.startswith('mmdet::') \
            and not osp.isfile(args.det_config):
        raise CLIError(f'--det-config {args.det_config}: no such file')
    # where the results go, checked before any model is built or video read, so a
    # bad --out costs one line, not a model load and a batch
    from lowlight_mm.fileio import check_output_location
    if args.out.endswith(('.pkl', '.pickle')):
        check_output_location(args.out, '--out', error=CLIError)
        check_output_location(args.work_dir or osp.splitext(args.out)[0] + '_poses',
                              '--work-dir' if args.work_dir else '--out (its work dir)',
                              folder=True, error=CLIError)
    else:
        check_output_location(args.out, '--out', folder=True, error=CLIError)


@cli_main
def main(argv=None):
    """Entry point; returns 0, 2 (bad input) or 3 (some videos failed)."""
    args = parse_args(argv)
    _check_args(args)
    from lowlight_mm.apis.extract import (PoseExtractor, extraction_models, extraction_outputs,
                                          run_extraction, write_skeleton_annotation)
    from lowlight_mm.apis.extract_inputs import (ExtractInputError, assign_labels,
                                                 collect_inputs)
    from lowlight_mm.apis.fingerprint import fingerprint
    from lowlight_mm.jobs import parse_shard, select_shard
    inputs, split_default = collect_inputs(args.input, args.video_root, args.all_classes)
    all_ids = [inp.id for inp in inputs]
    split_name = args.split_name or split_default
    shard = parse_shard(args.shard, ExtractInputError) if args.shard else None
    if shard is not None:
        inputs = select_shard(inputs, *shard, key=lambda v: v.id)

    outs = extraction_outputs(args.out, args.work_dir, shard)

    inputs, errors = assign_labels(inputs, args.labels, args.label)
    labels = {inp.id: inp.label for inp in inputs}

    boxes, detector, pose = extraction_models(
        args.pose_config, args.pose_checkpoint, boxes=args.boxes, det_config=args.det_config,
        det_checkpoint=args.det_checkpoint, device=args.device, backend=args.backend,
        det_score_thr=args.det_score_thr, det_cat_id=args.det_cat_id,
        det_batch_size=args.det_batch_size, pose_batch_size=args.pose_batch_size,
        frame_base=args.frame_base, det_onnx=args.det_onnx, pose_onnx=args.pose_onnx,
        video_ids=[inp.id for inp in inputs], all_ids=all_ids)
    print(f'extract_poses: pose {pose.path}' +
          (f'; detector {detector.path}' if detector is not None else ''), flush=True)
    # the back-end is part of a result's identity, so a resumed run does not mix them
    # (torch, the default, stays out: work dirs from before the option keep resuming)
    backend_kw = {} if args.backend == 'torch' else dict(backend=args.backend)
    extractor = PoseExtractor(pose, detector=detector, boxes=boxes, chunk=args.chunk,
                              max_persons=args.max_persons)
    fprint = fingerprint(args.pose_config, args.pose_checkpoint, args.det_config,
                         args.det_checkpoint, args.boxes, det_score_thr=args.det_score_thr,
                         det_cat_id=args.det_cat_id, frame_base=args.frame_base,
                         max_persons=args.max_persons, **backend_kw)
    summary = run_extraction(inputs, extractor, outs.work_dir, fprint,
                             overwrite=args.overwrite, progress=not args.no_progress,
                             manifest_name=outs.manifest_name, strict=args.strict)
    errors.extend(r.error for r in summary.failed)
    print(f'extract_poses: {summary.line()}; results in {outs.work_dir}')

    written = sum(r.status in ('done', 'skipped') for r in summary.results)
    if outs.to_pkl and written:
        written = write_skeleton_annotation(
            summary, labels, outs.out_pkl, split_name, errors, num_person=args.num_person,
            short_side=args.short_side, tracker=args.tracker, max_gap=args.max_gap,
            score_thr=args.score_thr, filter_mode=args.filter_mode,
            drop_empty=args.drop_empty, check=args.check)
    if errors:
        print(f'{len(errors)} video(s) failed:', file=sys.stderr)
        for e in errors:
            print(f'  {e}', file=sys.stderr)
        if not written:
            print('extract_poses: error: nothing written', file=sys.stderr)
            return EXIT_BAD_INPUT
        return EXIT_PARTIAL
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
