"""lowlight_mm.utils.coco_skeleton: the COCO-17 layout against mmpose's own dataset meta."""
import os.path as osp

import mmpose
from mmpose.datasets.datasets.utils import parse_pose_metainfo

from lowlight_mm.utils.coco_skeleton import COCO_BONES, COCO_KEYPOINTS, COCO_SKELETON

COCO_META = osp.join(osp.dirname(mmpose.__file__), '.mim', 'configs', '_base_', 'datasets',
                     'coco.py')


def test_names_and_bones_are_mmposes():
    meta = parse_pose_metainfo(dict(from_file=COCO_META))
    assert COCO_KEYPOINTS == tuple(meta['keypoint_id2name'][i] for i in range(17))
    # mmpose lists the same 19 links (0-based), in the same order
    assert [tuple(b) for b in COCO_BONES] == [tuple(int(v) for v in link)
                                              for link in meta['skeleton_links']]


def test_the_json_form_is_one_based():
    assert COCO_BONES == tuple((a - 1, b - 1) for a, b in COCO_SKELETON)
    assert min(min(b) for b in COCO_SKELETON) == 1 and max(max(b) for b in COCO_SKELETON) == 17
