"""MMAction2-side transforms (registered into ``mmaction.registry.TRANSFORMS``)."""
from .keypoint_filter import (FILTER_MODES, KeypointScoreFilter, clip_threshold,
                              filter_keypoints, filter_pose_instances)

__all__ = ['FILTER_MODES', 'KeypointScoreFilter', 'clip_threshold', 'filter_keypoints',
           'filter_pose_instances']
