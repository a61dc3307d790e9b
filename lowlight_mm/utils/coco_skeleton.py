"""The COCO-17 keypoint layout: joint names and bones, the one copy of each.

Stdlib only, so that every floor may import it (the toy world writes the
1-based form into its COCO JSON; the online outputs draw, and the ROS 2
markers stand up, the 0-based one; the bridge maps the other layouts' joints
onto the names).
"""

__all__ = ['COCO_KEYPOINTS', 'COCO_SKELETON', 'COCO_BONES']

#: The 17 joint names, in COCO's order.
COCO_KEYPOINTS = (
    'nose', 'left_eye', 'right_eye', 'left_ear', 'right_ear',
    'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow',
    'left_wrist', 'right_wrist', 'left_hip', 'right_hip',
    'left_knee', 'right_knee', 'left_ankle', 'right_ankle')
#: COCO's skeleton, 1-based joint numbers, as in ``person_keypoints_*.json``.
COCO_SKELETON = [[16, 14], [14, 12], [17, 15], [15, 13], [12, 13], [6, 12],
                 [7, 13], [6, 7], [6, 8], [7, 9], [8, 10], [9, 11], [2, 3],
                 [1, 2], [1, 3], [2, 4], [3, 5], [4, 6], [5, 7]]
#: The same bones as 0-based index pairs into a ``(17, ...)`` keypoint array.
COCO_BONES = tuple((a - 1, b - 1) for a, b in COCO_SKELETON)
