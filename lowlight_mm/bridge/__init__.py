"""lowlight_mm.bridge: AlphaPose / MMPose keypoints to MMAction2 skeleton annotations.

``formats`` (keypoint layouts, mappings to COCO-17), ``detections`` (the
:class:`Detections` structure), ``parsing`` (:class:`BridgeInputError` and the
checked parsing both readers share), ``alphapose_reader`` and
``mmpose_reader`` (the files each tool writes), ``readers`` (one entry,
:func:`read_poses`), ``tracking`` (track assembly) and ``skeleton`` (the
``PoseDataset`` annotation writer). numpy, scipy and the stdlib only: no
torch, no mm* (a test holds it so).
"""
from .formats import LAYOUTS, get_layout, layout_for_count, to_coco17
from .detections import Detections
from .parsing import BridgeInputError
from .readers import read_alphapose, read_mmpose, read_poses
from .skeleton import (ConversionStats, VideoJob, build_annotation, convert_videos,
                       load_annotations, write_annotations)
from .tracking import dedupe, link_tracks, rank_tracks

__all__ = ['LAYOUTS', 'get_layout', 'layout_for_count', 'to_coco17',
           'BridgeInputError', 'Detections', 'read_alphapose', 'read_mmpose',
           'read_poses', 'ConversionStats', 'VideoJob', 'build_annotation',
           'convert_videos', 'load_annotations', 'write_annotations',
           'dedupe', 'link_tracks', 'rank_tracks']
