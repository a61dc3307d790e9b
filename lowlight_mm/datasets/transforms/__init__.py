"""Every mmpose pipeline transform of the package (``mmpose.registry.TRANSFORMS``).

* :class:`AlphaPoseBBoxTransform`: AlphaPose's clipped-normal box scale and
  rotation augmentation (M_b's training);
* :class:`RandomLowLight`: the ISP low-light degradation, on the fly.
"""
from .bbox_transforms import AlphaPoseBBoxTransform
from .low_light import RandomLowLight, sample_key

__all__ = ['AlphaPoseBBoxTransform', 'RandomLowLight', 'sample_key']
