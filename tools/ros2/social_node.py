"""The ROS 2 social node, no ROS install: camera images in; people, actions and the costmap out.

Input, one of:

* ``image_topic`` live on DDS (Cyclone DDS, as rmw_cyclonedds), type
  ``image_type`` (``raw``: sensor_msgs/msg/Image rgb8/bgr8/mono8/rgba8/bgra8;
  ``compressed``: sensor_msgs/msg/CompressedImage jpeg/png), best effort,
  keep last 1; the newest frame is taken and the dropped ones counted;
* ``input_bag``: a rosbag2 (MCAP, or sqlite3 .db3), every frame of
  ``image_topic`` in stamp order, none dropped.

``camera_info_topic`` (sensor_msgs/msg/CameraInfo) gives the intrinsics,
unless ``camera_intrinsics`` (FX FY CX CY) does; ``camera_height`` and
``camera_pitch`` are always parameters.

Output: ``grid_topic`` (nav_msgs/OccupancyGrid, with ``<grid_topic>_updates``
and ``<grid_topic>_people`` markers) and ``people_topic``
(people_msgs/msg/People), every message stamped with its image's stamp, into
``output_bag`` (a new rosbag2) and/or live (``publish``); the events as JSONL
(``out_jsonl``, with each image's ``stamp``).

Settings come from ``--params-file`` (a ROS 2 parameters YAML:
``social_node: ros__parameters: {...}``, or ``/**:``), and any flag given
overrides the file; the flags are the parameter names with dashes. At start
it prints every topic it reads and writes, with type and QoS. Ctrl-C closes
the bag and the DDS participants cleanly. Example::

    python tools/ros2/social_node.py --params-file configs/social/social_node.yaml \\
        --input-bag night_run/ --output-bag night_run_social/

Exit codes: 0 done (or interrupted cleanly), 2 bad input.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.utils.cli import CLIError, cli_main  # noqa: E402

NODE_NAME = 'social_node'
TOY_NAMES = ('drink', 'jump', 'pickup', 'sit down', 'stand up')

# name: (type, default, help); type 'floats:N' is a list of N numbers
PARAMS = {
    'image_topic': (str, '/camera/image_raw', 'camera image topic (live, or in input_bag)'),
    'image_type': (str, 'raw', "live topic type: 'raw' (sensor_msgs/msg/Image) or "
                               "'compressed' (sensor_msgs/msg/CompressedImage); a bag's "
                               'topic type is read from the bag'),
    'camera_info_topic': (str, '', 'sensor_msgs/msg/CameraInfo topic ("": none)'),
    'input_bag': (str, '', 'replay this rosbag2 instead of subscribing ("": live)'),
    'output_bag': (str, '', 'write the outputs to this new rosbag2 (x.mcap or a folder)'),
    'publish': (bool, False, 'publish the outputs live on DDS'),
    'grid_topic': (str, '/social_costmap', 'OccupancyGrid topic (+ _updates, _people)'),
    'people_topic': (str, '/people', 'people_msgs/msg/People topic ("": none)'),
    'frame_id': (str, 'map', 'frame_id of the outputs (the floor frame)'),
    'domain_id': (int, 0, 'DDS domain (ROS_DOMAIN_ID)'),
    'loopback': (bool, False, 'keep DDS traffic on 127.0.0.1 (no multicast)'),
    'camera_intrinsics': ('floats:4', None, 'FX FY CX CY in pixels (default: CameraInfo)'),
    'camera_height': (float, None, 'camera height above the floor, m (required)'),
    'camera_pitch': (float, None, 'camera downward pitch, rad (required)'),
    'grid': ('floats:5', [0.0, -4.0, 8.0, 8.0, 0.05], 'X0 Y0 SX SY RES of the costmap, m'),
    'costmap_every': (int, 1, 'a costmap every this many frames'),
    'full_every': (int, 10, 'a full grid every this many maps (updates between)'),
    'out_jsonl': (str, '', 'events, one JSON object a line, with the image stamp'),
    'max_frames': (int, 0, 'stop after this many frames (0: no limit)'),
    'duration': (float, 0.0, 'live: stop after this many seconds (0: no limit)'),
    'no_frame_warn_s': (float, 5.0, 'live: warn this often while no frame comes'),
    'det_config': (str, '', 'mmdet config'),
    'det_checkpoint': (str, '', 'mmdet checkpoint'),
    'det_score_thr': (float, 0.5, 'detector score threshold'),
    'boxes': (str, '', 'precomputed boxes JSON instead of a detector (frames by order)'),
    'video_id': (str, '', 'the video id in boxes'),
    'pose_config': (str, '', 'MMPose top-down config (required)'),
    'pose_checkpoint': (str, '', 'its checkpoint (required)'),
    'action_config': (str, '', 'MMAction2 skeleton recogniser config'),
    'action_checkpoint': (str, '', 'its checkpoint'),
    'thresholds': (str, '', 'keypoint score threshold: a number or a fit_threshold.py JSON'),
    'labels': (str, '', "class names: a file, 'toy' or 'arid5'"),
    'det_every': (int, 5, 'detect every k-th frame'),
    'window': (int, 48, 'frames per action window'),
    'stride': (int, 8, 'classify every s-th frame'),
    'smoothing': (float, 0.5, 'score smoothing'),
    'flip_test': (bool, False, "pose flip test (twice the pose time; off as in "
                               "video_actions.py, whatever the pose config says)"),
    'backend': (str, 'auto', "'auto', 'torch' or 'onnxruntime'"),
    'threads': (int, 2, 'torch and ONNX Runtime threads'),
    'device': (str, 'cpu', 'torch device'),
}


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n', 1)[1])
    p.add_argument('--params-file', help='ROS 2 parameters YAML (node_name: ros__parameters:)')
    p.add_argument('--node-name', default=NODE_NAME, help='the node name in --params-file')
    for name, (ty, default, hlp) in PARAMS.items():
        flag = '--' + name.replace('_', '-')
        if ty is bool:
            p.add_argument(flag, dest=name, default=None, type=_bool, metavar='true|false',
                           help=f'{hlp} (default {str(default).lower()})')
        elif isinstance(ty, str):
            n = int(ty.split(':')[1])
            p.add_argument(flag, dest=name, default=None, type=float, nargs=n,
                           help=f'{hlp} (default {default})')
        else:
            p.add_argument(flag, dest=name, default=None, type=ty,
                           help=f'{hlp} (default {default!r})')
    a = p.parse_args(argv)
    params = {k: v[1] for k, v in PARAMS.items()}
    if a.params_file:
        params.update(read_params(a.params_file, a.node_name))
    params.update({k: getattr(a, k) for k in PARAMS if getattr(a, k) is not None})
    return argparse.Namespace(**params)


def _bool(text):
    low = str(text).lower()
    if low in ('true', '1', 'yes', 'on'):
        return True
    if low in ('false', '0', 'no', 'off'):
        return False
    raise argparse.ArgumentTypeError(f'expected true or false, got {text!r}')


def read_params(path, node_name=NODE_NAME):
    """The node's parameters from a ROS 2 parameters YAML, checked against :data:`PARAMS`.

    The node's entry is ``node_name`` (with or without a leading ``/`` or a
    namespace ``/ns/node_name``), or ``/**`` (every node); both are merged,
    the node's own entry last, as rclcpp does.
    """
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise CLIError(f'--params-file {path}: cannot read: {e}') from None
    except yaml.YAMLError as e:
        raise CLIError(f'--params-file {path}: not YAML ({str(e).splitlines()[0]})') from None
    if not isinstance(doc, dict):
        raise CLIError(f'--params-file {path}: expected a mapping of node names, got '
                       f'{type(doc).__name__}')
    out, found = {}, []
    for key in sorted(doc, key=lambda k: str(k) != '/**'):
        k = str(key)
        if k != '/**' and k.strip('/').split('/')[-1] != node_name:
            continue
        entry = doc[key]
        if not isinstance(entry, dict) or not isinstance(entry.get('ros__parameters'), dict):
            raise CLIError(f'--params-file {path}: {k}: expected {k}: ros__parameters: '
                           '{name: value}')
        found.append(k)
        for name, v in entry['ros__parameters'].items():
            out[name] = _check_param(path, name, v)
    if not found:
        raise CLIError(f'--params-file {path}: no entry for node {node_name!r} (or /**); it has '
                       f'{sorted(map(str, doc))}')
    return out


def _check_param(path, name, v):
    if name not in PARAMS:
        raise CLIError(f'--params-file {path}: unknown parameter {name!r}; expected one of '
                       f'{sorted(PARAMS)}')
    ty = PARAMS[name][0]
    bad = CLIError(f'--params-file {path}: {name}: expected {ty if isinstance(ty, str) else ty.__name__}'
                   f', got {v!r}')
    if isinstance(ty, str):
        n = int(ty.split(':')[1])
        if not isinstance(v, list) or len(v) != n or \
                not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise bad
        return [float(x) for x in v]
    if ty is bool:
        if not isinstance(v, bool):
            raise bad
        return v
    if ty is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if not isinstance(v, ty) or isinstance(v, bool):
        raise bad
    return v


def _check(args):
    """Refuse missing or contradictory settings before any model is built."""
    import os
    if not args.pose_config or not args.pose_checkpoint:
        raise CLIError('pose_config and pose_checkpoint are required')
    if bool(args.det_config) == bool(args.boxes):
        raise CLIError('give det_config/det_checkpoint or boxes')
    if bool(args.action_config) != bool(args.action_checkpoint):
        raise CLIError('action_config and action_checkpoint go together')
    for name in ('pose_checkpoint', 'det_checkpoint', 'action_checkpoint', 'boxes'):
        v = getattr(args, name)
        if v and not osp.exists(v):
            raise CLIError(f'{name} {v}: no such file')
    if args.camera_height is None or args.camera_pitch is None:
        raise CLIError('camera_height and camera_pitch are required: floor positions from an '
                       'assumed camera would be wrong without saying so')
    if not args.camera_intrinsics and not args.camera_info_topic:
        raise CLIError('give camera_intrinsics FX FY CX CY or a camera_info_topic')
    if not args.output_bag and not args.publish:
        raise CLIError('give output_bag, publish true, or both')
    if args.image_type not in ('raw', 'compressed'):
        raise CLIError(f"image_type must be 'raw' or 'compressed', got {args.image_type!r}")
    if args.input_bag and not os.path.exists(args.input_bag):
        raise CLIError(f'input_bag {args.input_bag}: no such bag')
    if args.output_bag and os.path.exists(args.output_bag):  # before the models load
        raise CLIError(f'{args.output_bag}: the output bag exists already; give a new path '
                       '(ros2 bag record refuses it too)')
    if args.threads < 1 or args.costmap_every < 1 or args.full_every < 1:
        raise CLIError('threads, costmap_every and full_every must be >= 1')


def _backend(name):
    if name != 'auto':
        return name
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return 'torch'
    return 'onnxruntime'


def _labels(spec, num_outputs):
    """Class names and the class subset for ``labels``, given the recogniser's outputs."""
    from lowlight_mm.datasets.arid import ARID5_NAMES, ARID5_NTU60
    if not spec:
        return None, None
    if spec == 'toy':
        return list(TOY_NAMES), None
    if spec == 'arid5':
        if num_outputs == len(ARID5_NAMES):
            return list(ARID5_NAMES), None
        if num_outputs == 60:
            return list(ARID5_NAMES), list(ARID5_NTU60)
        raise CLIError(f'labels arid5 needs a 60-way or 5-way head; this one gives {num_outputs}')
    try:
        with open(spec, encoding='utf-8') as f:
            return [ln.strip() for ln in f if ln.strip()], None
    except OSError as e:
        raise CLIError(f'labels {spec}: cannot read: {e}') from None


def build_stream(args):
    """The ActionStream of the settings (as video_actions.py builds it)."""
    import torch
    from lowlight_mm.apis.boxes import read_boxes
    from lowlight_mm.apis.inference import BatchTopdownPose, PersonDetector
    from lowlight_mm.apis.stream import ActionModel, ActionStream
    torch.set_num_threads(args.threads)
    backend = _backend(args.backend)
    det = hook = None
    if args.boxes:
        table = read_boxes(args.boxes, score_thr=args.det_score_thr)
        vid = args.video_id or osp.splitext(osp.basename(args.boxes))[0]
        if table.key_of(vid) is None:
            raise CLIError(f'boxes {args.boxes}: no boxes of video {vid!r} (video_id)')

        def hook(index, _boxes):
            return table.boxes(vid, index)
    else:
        det = PersonDetector(args.det_config, args.det_checkpoint, device=args.device,
                             score_thr=args.det_score_thr, backend=backend,
                             threads=args.threads)
    pose = BatchTopdownPose(args.pose_config, args.pose_checkpoint, device=args.device,
                            backend=backend, flip_test=args.flip_test, threads=args.threads)
    action = None
    thr = args.thresholds or None
    if thr is not None and not osp.isfile(thr):
        try:
            thr = float(thr)
        except ValueError:
            raise CLIError(f'thresholds {thr}: neither a number nor a file') from None
    if args.action_config:
        action = ActionModel((args.action_config, args.action_checkpoint), thr,
                             device=args.device)
    labels, subset = _labels(args.labels, action.num_outputs if action else 0)
    return ActionStream(
        det, pose, action, labels=labels, class_subset=subset,
        schedule=dict(det_every=1 if args.boxes else args.det_every,
                      merge_iou=None if args.boxes else 0.5),
        recognition=dict(window=args.window, stride=args.stride, smoothing=args.smoothing),
        boxes_hook=hook, build=dict(device=args.device))


def _print_topics(rows, verb):
    for topic, ty, qos in rows:
        print(f'social_node: {verb} {topic} [{ty}] QoS: {qos}', flush=True)


@cli_main
def main(argv=None):
    args = parse_args(argv)
    _check(args)
    from lowlight_mm.apis.ros2_node import SocialNode, describe_inputs_live, run_bag, run_live
    from lowlight_mm.social.bag_reader import BagReader
    from lowlight_mm.social.costmap import GridSpec
    from lowlight_mm.social.ros2_msgs import COMPRESSED_TYPE, IMAGE_TYPE
    if args.input_bag:  # the bag's topics are checked before the models load
        reader = BagReader(args.input_bag)
        in_type = reader.topic_type(args.image_topic, (IMAGE_TYPE, COMPRESSED_TYPE))
        inputs = [(args.image_topic, in_type, f'from bag {args.input_bag}, every frame in '
                                              'stamp order')]
        if args.camera_info_topic:
            inputs.append((args.camera_info_topic,
                           reader.topic_type(args.camera_info_topic,
                                             ('sensor_msgs/msg/CameraInfo',)),
                           f'from bag {args.input_bag}'))
    else:
        in_type = IMAGE_TYPE if args.image_type == 'raw' else COMPRESSED_TYPE
        inputs = describe_inputs_live(args.image_topic, in_type, args.camera_info_topic or None)
    stream = build_stream(args)
    node = SocialNode(stream, GridSpec.from_extent(*args.grid), camera_height=args.camera_height,
                      camera_pitch=args.camera_pitch, intrinsics=args.camera_intrinsics,
                      out_bag=args.output_bag or None, publish=args.publish,
                      grid_topic=args.grid_topic, people_topic=args.people_topic or None,
                      domain_id=args.domain_id, loopback=args.loopback, frame_id=args.frame_id,
                      every=args.costmap_every, full_every=args.full_every,
                      jsonl=args.out_jsonl or None)
    sub, failed = None, False
    try:
        _print_topics(inputs, 'subscribes' if not args.input_bag else 'reads')
        outs = node.output_topics()
        if args.publish:
            _print_topics(outs, 'publishes')
        if args.output_bag:
            _print_topics(outs, f'records into {args.output_bag}:')
        if args.input_bag:
            res = run_bag(node, args.input_bag, args.image_topic, args.camera_info_topic or None,
                          args.max_frames or None)
            print(f"social_node: {res['frames']} of {res['messages']} frames processed in stamp "
                  f"order; {res['out_of_order']} with non-monotonic stamps; "
                  f"{node.stats['maps']} maps" + ('; interrupted' if res['interrupted'] else ''),
                  flush=True)
        else:
            from lowlight_mm.social.subscriber import ImageSubscriber
            sub = ImageSubscriber(args.image_topic, in_type, args.camera_info_topic or None,
                                  args.domain_id, args.loopback)
            res = run_live(node, sub, args.max_frames or None, args.duration or None,
                           args.no_frame_warn_s)
            print(f"social_node: {res['frames']} frames processed, {res['dropped']} dropped "
                  f"(a newer frame came first), {res['stale']} stale stamps skipped, "
                  f"{res['received']} received in {res['seconds']:.1f} s; "
                  f"{node.stats['maps']} maps" + ('; interrupted' if res['interrupted'] else ''),
                  flush=True)
        if node.stats['no_camera']:
            print(f"social_node: {node.stats['no_camera']} frame(s) before the first "
                  f'CameraInfo had no costmap', flush=True)
    except KeyboardInterrupt:
        print('social_node: interrupted', flush=True)
    except BaseException:
        # bad input mid-run (an encoding, a corrupt message): no output bag that looks
        # finished; the JSONL keeps the frames before it, one whole line each
        failed = True
        raise
    finally:
        if sub is not None:
            sub.close()
        node.close(abort=failed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
