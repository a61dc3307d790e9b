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

Pure numpy (OpenCV for pictures and video, PyYAML for reading maps); no ROS,
no torch, no mm* package.
"""
from .camera import (GroundCamera, foot_point, foot_points, heading_from_velocity,
                     homography_from_intrinsics, track_velocity)
from .costmap import (FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, MAX_GRID_CELLS,
                      NO_INFORMATION, GridSpec, Person, SocialCostmap, proxemic_costmap)
from .nav2 import (Nav2Map, cost_to_occupancy, load_map, occupancy_to_cost, render_costmap,
                   save_costmap_png, save_map, save_occupancy_map)
from .profiles import (DEFAULT_PROFILES, ROS_PROXEMIC_DEFAULT, ActionProfiles, ProxemicProfile,
                       blend_profiles)
from .stream import CostmapWriter

__all__ = ['GroundCamera', 'foot_point', 'foot_points', 'heading_from_velocity',
           'homography_from_intrinsics', 'track_velocity', 'FREE_SPACE',
           'INSCRIBED_INFLATED_OBSTACLE', 'LETHAL_OBSTACLE', 'MAX_GRID_CELLS', 'NO_INFORMATION',
           'GridSpec', 'Person', 'SocialCostmap', 'proxemic_costmap', 'Nav2Map',
           'cost_to_occupancy', 'load_map', 'occupancy_to_cost', 'render_costmap',
           'save_costmap_png', 'save_map', 'save_occupancy_map', 'DEFAULT_PROFILES',
           'ROS_PROXEMIC_DEFAULT', 'ActionProfiles', 'ProxemicProfile', 'blend_profiles',
           'CostmapWriter']
