"""AlphaPose's box augmentation as an mmpose transform."""
from typing import Tuple

import numpy as np
from mmcv.transforms.utils import cache_randomness

from mmpose.datasets.transforms.common_transforms import RandomBBoxTransform
from mmpose.registry import TRANSFORMS


@TRANSFORMS.register_module()
class AlphaPoseBBoxTransform(RandomBBoxTransform):
    """Random box scale and rotation drawn as AlphaPose (and SimpleBaseline) draw them.

    AlphaPose's ``SimpleTransform`` samples *clipped* normals::

        scale  *= clip(N(1, sf), 1 - sf, 1 + sf)
        rotate  = clip(N(0, rf), -2 rf, 2 rf) if U(0, 1) <= rotate_prob else 0

    mmpose's :class:`RandomBBoxTransform` samples *truncated* normals on
    [-1, 1] scaled by its factors, a different law: with its range matched to
    AlphaPose's (rotate_factor 90), its rotation spread is 48.6 degrees
    against AlphaPose's 43.2 (rf = 45), and no mass sits at the clip bounds.
    This class keeps mmpose's keys and pipeline place and changes only the
    sampling. There is no centre shift, as in AlphaPose.

    Required keys: ``bbox_scale``. Modified: ``bbox_center``, ``bbox_scale``.
    Added: ``bbox_rotation``.

    Args:
        scale_factor (float): sf; AlphaPose's COCO configs use 0.35.
        rotate_factor (float): rf in degrees; the paper's setting is 45.
        rotate_prob (float): probability of a rotation; AlphaPose's 0.6.
    """

    def __init__(self, scale_factor: float = 0.35, rotate_factor: float = 45.0,
                 rotate_prob: float = 0.6) -> None:
        if not 0 <= scale_factor < 1:
            raise ValueError(f'scale_factor must be in [0, 1), got {scale_factor}')
        if rotate_factor < 0 or not 0 <= rotate_prob <= 1:
            raise ValueError('rotate_factor must be >= 0 and rotate_prob in [0, 1], got '
                             f'{rotate_factor}, {rotate_prob}')
        super().__init__(shift_factor=0.0, shift_prob=0.0,
                         scale_factor=(1 - scale_factor, 1 + scale_factor), scale_prob=1.0,
                         rotate_factor=rotate_factor, rotate_prob=rotate_prob)
        self.sf = scale_factor

    @cache_randomness
    def _get_transform_params(self, num_bboxes: int) -> Tuple:
        """(offset (n, 2), scale (n, 1), rotate (n,)), float32, AlphaPose's laws."""
        sf, rf = self.sf, self.rotate_factor
        offset = np.zeros((num_bboxes, 2), np.float32)
        scale = np.clip(np.random.randn(num_bboxes, 1) * sf + 1, 1 - sf, 1 + sf)
        rotate = np.clip(np.random.randn(num_bboxes) * rf, -2 * rf, 2 * rf)
        rotate = np.where(np.random.rand(num_bboxes) <= self.rotate_prob, rotate, 0.0)
        return offset, scale.astype(np.float32), rotate.astype(np.float32)

    def __repr__(self) -> str:
        return (f'{self.__class__.__name__}(scale_factor={self.sf}, rotate_factor='
                f'{self.rotate_factor}, rotate_prob={self.rotate_prob})')
