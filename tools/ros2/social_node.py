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

The parameters are ``lowlight_mm.social.node_params``, the run
``lowlight_mm.apis.social_node_job.run_social_node``; this file is their argparse.
Exit codes: 0 done (or interrupted cleanly), 2 bad input.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.abspath(osp.join(osp.dirname(__file__), '..', '..')))

from lowlight_mm.apis.social_node_job import run_social_node  # noqa: E402
from lowlight_mm.social.node_params import (NODE_NAME, PARAMS, node_settings,  # noqa: E402
                                            parse_bool)
from lowlight_mm.utils.cli import cli_main  # noqa: E402


def parse_args(argv=None):
    """The node's settings: PARAMS' defaults, then --params-file, then the flags given."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n', 1)[1])
    p.add_argument('--params-file', help='ROS 2 parameters YAML (node_name: ros__parameters:)')
    p.add_argument('--node-name', default=NODE_NAME, help='the node name in --params-file')
    for name, (ty, default, hlp) in PARAMS.items():
        flag = '--' + name.replace('_', '-')
        if ty is bool:
            p.add_argument(flag, dest=name, default=None, type=parse_bool, metavar='true|false',
                           help=f'{hlp} (default {str(default).lower()})')
        elif isinstance(ty, str):
            n = int(ty.split(':')[1])
            p.add_argument(flag, dest=name, default=None, type=float, nargs=n,
                           help=f'{hlp} (default {default})')
        else:
            p.add_argument(flag, dest=name, default=None, type=ty,
                           help=f'{hlp} (default {default!r})')
    a = p.parse_args(argv)
    return node_settings(a.params_file, a.node_name, {k: getattr(a, k) for k in PARAMS})


@cli_main
def main(argv=None):
    return run_social_node(parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
