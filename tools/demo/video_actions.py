"""Online demo: people, poses and actions from a video, a camera or a folder of frames.

Writes the ActionStream events as JSONL (one event a line, flushed as it
goes), optionally an annotated video (skeletons, track ids, action labels, a
confidence bar), nav2 costmaps (``--costmap``, through
``lowlight_mm.social.stream.CostmapWriter``) and ROS 2 messages, recorded
(``--ros2-bag``) or live (``--ros2-publish``, through
``lowlight_mm.social.Ros2Sink``), and prints live FPS and the
per-stage latency. Every output location is checked before any model is
loaded (exit 2), and every output is written under a temporary name and moved
into place when the run ends: a failed run leaves the previous files as they
were, and a run stopped by Ctrl-C or SIGTERM keeps what it wrote (every line
a whole event). The defaults are the fast online ones: the
detector every 5th frame (boxes follow the tracks in between), no flip test,
2 threads, the lean numpy path on ONNX Runtime when it is installed; the
first lines printed say which of each is in force, and which keypoint
threshold. The run is ``lowlight_mm.apis.video_job.run_video_actions`` (on
``stream_setup``, ``stream`` and ``outputs``); this file is its argparse.
Example::

    python tools/demo/video_actions.py clip.mp4 \\
        --det-config mmdet::rtmdet/rtmdet_tiny_8xb32-300e_coco.py --det-checkpoint det.pth \\
        --pose-config configs/pose/sikr_fastpose-r18_toy-128x96.py --pose-checkpoint pose.pth \\
        --action-config configs/action/stgcn_toy5-keypoint-2d.py --action-checkpoint act.pth \\
        --labels toy --thresholds thresholds.json --out-jsonl events.jsonl --out-video out.mp4

``SOURCE`` is a video file, a folder of frames, or a camera index (``0``).
Exit codes: 0 done (or interrupted cleanly), 2 bad input.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.apis.backends import BACKENDS  # noqa: E402
from lowlight_mm.apis.video_job import run_video_actions  # noqa: E402
from lowlight_mm.utils.cli import cli_main  # noqa: E402


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('source', help='video file, folder of frames, or camera index')
    p.add_argument('--det-config', help='mmdet config')
    p.add_argument('--det-checkpoint', help='mmdet checkpoint')
    p.add_argument('--det-score-thr', type=float, default=0.5)
    p.add_argument('--boxes', help='precomputed boxes JSON instead of a detector, used on '
                   'every frame (docs/extract_poses.md; the video id is --video-id)')
    p.add_argument('--video-id', help='id of SOURCE in --boxes (default: its file or folder '
                   'stem; social_node.py takes its input bag\'s the same way)')
    p.add_argument('--pose-config', required=True)
    p.add_argument('--pose-checkpoint', required=True)
    p.add_argument('--action-config', help='MMAction2 skeleton recogniser config')
    p.add_argument('--action-checkpoint')
    p.add_argument('--thresholds', help='keypoint score threshold: a number or a '
                   'fit_threshold.py JSON')
    p.add_argument('--labels', help="class names: a file (one a line), 'toy', or 'arid5' "
                   '(NTU-60 model restricted to the ARID-5 classes); default: the names '
                   "the action checkpoint carries (meta['dataset_meta']['classes'])")
    p.add_argument('--det-every', type=int, default=5,
                   help='detect every k-th frame (and after a track is lost); boxes follow '
                        'the tracks in between (default 5, as mmdeploy\'s PoseTracker)')
    p.add_argument('--merge-iou', type=float,
                   help='a followed box gives way to a detection at this IoU or more '
                        '(default: the detector schedule\'s, 0.3; social_node.py\'s too)')
    p.add_argument('--backend', choices=('auto', ) + BACKENDS, default='auto',
                   help='network back-end of the detector and pose model (auto: onnxruntime '
                        'when installed; onnxruntime-int8: statically quantised graphs, '
                        'export_onnx.py --int8)')
    p.add_argument('--det-backend', choices=('auto', ) + BACKENDS,
                   help="the detector's own back-end (default: --backend's); e.g. "
                        '--backend onnxruntime-int8 --det-backend onnxruntime, where INT8 '
                        'slows the detector (docs/benchmarks.md)')
    p.add_argument('--det-onnx', help='exported detector network (export_onnx.py); default: '
                   'exported at start-up')
    p.add_argument('--pose-onnx', help='exported pose network; default: exported at start-up')
    p.add_argument('--threads', type=int, default=2, help='torch and ONNX Runtime threads')
    p.add_argument('--flip-test', action='store_true',
                   help='average each pose with its mirror image (off online: it doubles the '
                        'pose cost; docs/video_actions.md has what it changes)')
    p.add_argument('--fps', type=float, help='frame rate of a folder of frames (default 30) '
                   'or to override the container\'s')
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
                   help='camera for --costmap (required with it): intrinsics in pixels, '
                        'height above the floor (m), downward pitch (rad)')
    p.add_argument('--grid', type=float, nargs=5, default=(0.0, -4.0, 8.0, 8.0, 0.05),
                   metavar=('X0', 'Y0', 'SX', 'SY', 'RES'), help='costmap extent (m)')
    ros = p.add_argument_group('ROS 2 (docs/social.md; needs --camera, like --costmap)')
    ros.add_argument('--ros2-bag', help='record the costmap, its updates and the people '
                     'markers as a rosbag2 (x.mcap: one MCAP file; else a bag folder)')
    ros.add_argument('--ros2-publish', action='store_true',
                     help='publish them live on ROS 2\'s DDS wire (Cyclone DDS)')
    ros.add_argument('--ros2-topic', default='/social_costmap',
                     help='grid topic; <topic>_updates and <topic>_people beside it')
    ros.add_argument('--ros2-domain', type=int, default=0, help='DDS domain (ROS_DOMAIN_ID)')
    ros.add_argument('--ros2-loopback', action='store_true',
                     help='keep DDS traffic on this machine (127.0.0.1, no multicast)')
    ros.add_argument('--ros2-frame-id', default='map', help='frame_id of the messages')
    p.add_argument('--print-every', type=int, default=30, help='frames between FPS lines')
    p.add_argument('--device', default='cpu')
    return p.parse_args(argv)


@cli_main
def main(argv=None):
    return run_video_actions(parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
