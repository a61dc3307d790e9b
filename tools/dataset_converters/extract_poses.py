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
from lowlight_mm.apis.extract_job import run_extract_poses  # noqa: E402
from lowlight_mm.utils.cli import cli_main  # noqa: E402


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


@cli_main
def main(argv=None):
    """Entry point; returns 0, 2 (bad input) or 3 (some videos failed)."""
    return run_extract_poses(parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
