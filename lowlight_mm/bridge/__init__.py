"""lowlight_mm.bridge: AlphaPose / MMPose keypoints to MMAction2 skeleton annotations.

``formats`` (keypoint layouts, mappings to COCO-17), ``readers`` (the files
AlphaPose and MMPose write, into :class:`Detections`), ``tracking`` (track
assembly) and ``skeleton`` (the ``PoseDataset`` annotation writer). numpy,
scipy and the stdlib only: no torch.
"""
from .formats import LAYOUTS, get_layout, layout_for_count, to_coco17
from .readers import (BridgeInputError, Detections, read_alphapose, read_mmpose,
                      read_poses)
from .skeleton import (ConversionStats, VideoJob, build_annotation, convert_videos,
                       load_annotations, write_annotations)
from .tracking import dedupe, link_tracks, rank_tracks

__all__ = ['LAYOUTS', 'get_layout', 'layout_for_count', 'to_coco17',
           'BridgeInputError', 'Detections', 'read_alphapose', 'read_mmpose',
           'read_poses', 'ConversionStats', 'VideoJob', 'build_annotation',
           'convert_videos', 'load_annotations', 'write_annotations',
           'dedupe', 'link_tracks', 'rank_tracks']
