"""lowlight_mm.lowlight: low-light synthesis.

* :mod:`.isp`: the physics chain (Brooks et al. 2019 unprocessing + MAET
  degradation), pure numpy/cv2;
* :mod:`.cyclegan_turbo`: an adapter for the official img2img-turbo
  CycleGAN-Turbo day->night model (GPU, user-supplied weights).

The mmpose transform that applies the ISP on the fly, ``RandomLowLight``,
lives with the other pipeline transforms in :mod:`lowlight_mm.datasets.transforms`.
"""
from . import isp
from .cyclegan_turbo import CycleGANTurboTranslator

__all__ = ['isp', 'CycleGANTurboTranslator']
