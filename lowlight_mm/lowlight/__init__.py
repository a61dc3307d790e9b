"""lowlight_mm.lowlight: low-light synthesis.

* :mod:`.isp`: the physics chain (Brooks et al. 2019 unprocessing + MAET
  degradation), pure numpy/cv2;
* :mod:`.cyclegan_turbo`: an adapter for the official img2img-turbo
  CycleGAN-Turbo day->night model (GPU, user-supplied weights);
* :mod:`.transforms`: ``RandomLowLight`` for mmpose pipelines.
"""
from . import isp
from .cyclegan_turbo import CycleGANTurboTranslator
from .transforms import RandomLowLight

__all__ = ['isp', 'CycleGANTurboTranslator', 'RandomLowLight']
