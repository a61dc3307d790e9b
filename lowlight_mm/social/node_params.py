"""The ROS 2 social node's parameters: their table, and a ROS 2 parameters YAML read against it.

:data:`PARAMS` is every parameter of ``tools/ros2/social_node.py`` (name:
``(type, default, help)``; a type ``'floats:N'`` is a list of N numbers); the
tool makes one flag of each (the name with dashes). :func:`node_settings`
merges the defaults, a parameters file (:func:`read_params`) and the flags
given, in that order, as a ROS 2 launch does. Stdlib only (PyYAML when a file
is read); the node's run is :mod:`lowlight_mm.apis.social_node_job`.
"""
import argparse
from typing import Dict, Optional

from ..utils.cli import CLIError

__all__ = ['NODE_NAME', 'PARAMS', 'parse_bool', 'read_params', 'check_param', 'node_settings']

NODE_NAME = 'social_node'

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
    'video_id': (str, '', "the video id in boxes (default: input_bag's stem, as "
                          "video_actions.py takes SOURCE's)"),
    'pose_config': (str, '', 'MMPose top-down config (required)'),
    'pose_checkpoint': (str, '', 'its checkpoint (required)'),
    'action_config': (str, '', 'MMAction2 skeleton recogniser config'),
    'action_checkpoint': (str, '', 'its checkpoint'),
    'thresholds': (str, '', 'keypoint score threshold: a number or a fit_threshold.py JSON'),
    'labels': (str, '', "class names: a file, 'toy' or 'arid5'"),
    'det_every': (int, 5, 'detect every k-th frame'),
    'merge_iou': (float, None, "a followed box gives way to a detection at this IoU or more "
                               "(default: the detector schedule's, 0.3, as video_actions.py)"),
    'window': (int, 48, 'frames per action window'),
    'stride': (int, 8, 'classify every s-th frame'),
    'smoothing': (float, 0.5, 'score smoothing'),
    'flip_test': (bool, False, "pose flip test (twice the pose time; off as in "
                               "video_actions.py, whatever the pose config says)"),
    'backend': (str, 'auto', "'auto', 'torch' or 'onnxruntime'"),
    'threads': (int, 2, 'torch and ONNX Runtime threads'),
    'device': (str, 'cpu', 'torch device'),
}


def parse_bool(text) -> bool:
    """A boolean flag's text (``true``/``false``, ``1``/``0``, ``yes``/``no``, ``on``/``off``)."""
    low = str(text).lower()
    if low in ('true', '1', 'yes', 'on'):
        return True
    if low in ('false', '0', 'no', 'off'):
        return False
    raise argparse.ArgumentTypeError(f'expected true or false, got {text!r}')


def read_params(path: str, node_name: str = NODE_NAME) -> Dict[str, object]:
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
            out[name] = check_param(path, name, v)
    if not found:
        raise CLIError(f'--params-file {path}: no entry for node {node_name!r} (or /**); it has '
                       f'{sorted(map(str, doc))}')
    return out


def check_param(path: str, name: str, v):
    """A parameter's value from file ``path``, checked against its type (ints become floats
    where a float is wanted)."""
    if name not in PARAMS:
        raise CLIError(f'--params-file {path}: unknown parameter {name!r}; expected one of '
                       f'{sorted(PARAMS)}')
    ty = PARAMS[name][0]
    bad = CLIError(f'--params-file {path}: {name}: expected '
                   f'{ty if isinstance(ty, str) else ty.__name__}, got {v!r}')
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


def node_settings(params_file: Optional[str], node_name: str,
                  given: Dict[str, object]) -> argparse.Namespace:
    """The node's settings: :data:`PARAMS`' defaults, then ``params_file``'s entry for
    ``node_name``, then the flags ``given`` (name: value; None values are not given)."""
    params = {k: v[1] for k, v in PARAMS.items()}
    if params_file:
        params.update(read_params(params_file, node_name))
    params.update({k: v for k, v in given.items() if k in PARAMS and v is not None})
    return argparse.Namespace(**params)
