"""The pose-extraction run behind ``tools/dataset_converters/extract_poses.py``.

The tool is argparse over :func:`run_extract_poses`; ``args`` here is its
namespace (``input``, ``video_root``, the box source ``boxes`` or
``det_config``/``det_checkpoint`` with ``det_score_thr``, ``det_cat_id``,
``det_batch_size``, ``frame_base``, ``max_persons``; the pose model
``pose_config``, ``pose_checkpoint``, ``pose_batch_size``, ``chunk``,
``device``, ``backend``, ``pose_onnx``, ``det_onnx``; the outputs ``out``,
``work_dir``, ``labels``/``label``, ``split_name``, ``all_classes``; the run
``shard``, ``overwrite``, ``strict``, ``no_progress``; and the bridge's
``num_person``, ``short_side``, ``tracker``, ``max_gap``, ``score_thr``,
``filter_mode``, ``drop_empty``, ``check``).

* :func:`check_args`: contradictory, missing or out-of-range options and
  every output location, refused in one :class:`CLIError` line before any
  model is built or video read.
* :func:`run_extract_poses`: which videos (and the shard), where the run
  writes, the labels, the models, the resumable run, the annotation, and the
  failed videos; returns the exit code.
"""
import os.path as osp
import sys

from ..fileio import check_output_location
from ..jobs import parse_shard, select_shard
from ..utils.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_PARTIAL, CLIError
from . import extract
from .extract_inputs import ExtractInputError, assign_labels, collect_inputs
from .fingerprint import fingerprint

__all__ = ['check_args', 'run_extract_poses']


def check_args(args):
    """Refuse bad options, and unwritable output locations, before any work."""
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
    if args.out.endswith(('.pkl', '.pickle')):
        check_output_location(args.out, '--out', error=CLIError)
        check_output_location(args.work_dir or osp.splitext(args.out)[0] + '_poses',
                              '--work-dir' if args.work_dir else '--out (its work dir)',
                              folder=True, error=CLIError)
    else:
        check_output_location(args.out, '--out', folder=True, error=CLIError)


def run_extract_poses(args) -> int:
    """The whole run of ``extract_poses.py`` on its parsed ``args``.

    Returns:
        int: 0 done, 2 (bad input) when nothing was written, 3 when some videos
        failed (the others were written; the failed ones are listed on stderr).
    """
    check_args(args)
    inputs, split_default = collect_inputs(args.input, args.video_root, args.all_classes)
    all_ids = [inp.id for inp in inputs]
    split_name = args.split_name or split_default
    shard = parse_shard(args.shard, ExtractInputError) if args.shard else None
    if shard is not None:
        inputs = select_shard(inputs, *shard, key=lambda v: v.id)

    outs = extract.extraction_outputs(args.out, args.work_dir, shard)

    inputs, errors = assign_labels(inputs, args.labels, args.label)
    labels = {inp.id: inp.label for inp in inputs}

    boxes, detector, pose = extract.extraction_models(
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
    extractor = extract.PoseExtractor(pose, detector=detector, boxes=boxes, chunk=args.chunk,
                                      max_persons=args.max_persons)
    fprint = fingerprint(args.pose_config, args.pose_checkpoint, args.det_config,
                         args.det_checkpoint, args.boxes, det_score_thr=args.det_score_thr,
                         det_cat_id=args.det_cat_id, frame_base=args.frame_base,
                         max_persons=args.max_persons, **backend_kw)
    summary = extract.run_extraction(inputs, extractor, outs.work_dir, fprint,
                                     overwrite=args.overwrite, progress=not args.no_progress,
                                     manifest_name=outs.manifest_name, strict=args.strict)
    errors.extend(r.error for r in summary.failed)
    print(f'extract_poses: {summary.line()}; results in {outs.work_dir}')

    written = sum(r.status in ('done', 'skipped') for r in summary.results)
    if outs.to_pkl and written:
        written = extract.write_skeleton_annotation(
            summary, labels, outs.out_pkl, split_name, errors, num_person=args.num_person,
            short_side=args.short_side, tracker=args.tracker, max_gap=args.max_gap,
            score_thr=args.score_thr, filter_mode=args.filter_mode,
            drop_empty=args.drop_empty, check=args.check)
    return _report_failures(errors, written)


def _report_failures(errors, written) -> int:
    if not errors:
        return EXIT_OK
    print(f'{len(errors)} video(s) failed:', file=sys.stderr)
    for e in errors:
        print(f'  {e}', file=sys.stderr)
    if not written:
        print('extract_poses: error: nothing written', file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_PARTIAL
