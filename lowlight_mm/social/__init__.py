"""Action-aware social costmap for navigation, in nav2's own formats.

* :mod:`.camera`: image foot points -> floor (homography, or intrinsics +
  height + pitch), velocity from a track's floor positions.
* :mod:`.profiles`: action -> proxemic profile, with fallbacks and the
  blend toward ``'unknown'`` at low action probability.
* :mod:`.costmap`: people -> ``uint8`` nav2 costmap; ROS ProxemicLayer at its
  defaults, byte for byte.
* :mod:`.nav2`: map_server YAML + PGM/PNG export, the map_server reader, the
  PNG picture.
* :mod:`.stream`: ActionStream events -> a costmap every N frames + video.
* :mod:`.ros2_msgs`: ROS 2 message types and their CDR bytes (no ROS install).
* :mod:`.ros2`: costmap and people -> OccupancyGrid, OccupancyGridUpdate,
  MarkerArray; :class:`Ros2Sink` records and/or publishes them.
* :mod:`.bag`: rosbag2 MCAP writer (needs ``mcap``); :mod:`.dds`: live on
  Cyclone DDS as rmw_cyclonedds does it (needs ``cyclonedds``);
  :mod:`.listen`: the command-line DDS subscriber of the tests.
* The input side of the ROS 2 node: :mod:`.images` (Image, CompressedImage
  -> BGR; CameraInfo -> intrinsics), :mod:`.bag_reader` (rosbag2 MCAP and
  sqlite3, frames in stamp order), :mod:`.subscriber` (camera topics on DDS,
  newest frame, drops counted). The node itself composes ActionStream with
  these, so it sits above: :mod:`lowlight_mm.apis.ros2_node`.

Pure numpy (OpenCV for pictures and video, PyYAML for reading maps); no ROS,
no torch, no mm* package. ``mcap`` and ``cyclonedds`` are imported only when
a bag or a publisher is made.
"""
from .camera import (GroundCamera, foot_point, foot_points, heading_from_velocity,
                     homography_from_intrinsics, track_velocity)
from .costmap import (FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, MAX_GRID_CELLS,
                      NO_INFORMATION, GridSpec, Person, SocialCostmap, proxemic_costmap)
from .nav2 import (Nav2Map, cost_to_occupancy, load_map, occupancy_to_cost, render_costmap,
                   save_costmap_png, save_map, save_occupancy_map)
from .profiles import (DEFAULT_PROFILES, ROS_PROXEMIC_DEFAULT, ActionProfiles, ProxemicProfile,
                       blend_profiles)
from .bag import BagWriter
from .bag_reader import BagReader, StampOrder, stamp_ordered
from .dds import DdsPublisher, DdsReceiver, loopback_config
from .images import decode_compressed, decode_image, intrinsics_from_camera_info
from .ros2 import (Ros2Sink, TrackedPerson, grid_update, occupancy_grid, people_markers,
                   people_message)
from .subscriber import ImageSubscriber
from .stream import CostmapWriter

__all__ = ['GroundCamera', 'foot_point', 'foot_points', 'heading_from_velocity',
           'homography_from_intrinsics', 'track_velocity', 'FREE_SPACE',
           'INSCRIBED_INFLATED_OBSTACLE', 'LETHAL_OBSTACLE', 'MAX_GRID_CELLS', 'NO_INFORMATION',
           'GridSpec', 'Person', 'SocialCostmap', 'proxemic_costmap', 'Nav2Map',
           'cost_to_occupancy', 'load_map', 'occupancy_to_cost', 'render_costmap',
           'save_costmap_png', 'save_map', 'save_occupancy_map', 'DEFAULT_PROFILES',
           'ROS_PROXEMIC_DEFAULT', 'ActionProfiles', 'ProxemicProfile', 'blend_profiles',
           'CostmapWriter', 'BagWriter', 'DdsPublisher', 'DdsReceiver', 'loopback_config',
           'Ros2Sink', 'TrackedPerson', 'grid_update', 'occupancy_grid', 'people_markers',
           'people_message', 'BagReader', 'StampOrder', 'stamp_ordered', 'decode_compressed',
           'decode_image', 'intrinsics_from_camera_info', 'ImageSubscriber']
