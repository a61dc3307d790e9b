"""lowlight_mm.lowlight: low-light synthesis.

* :mod:`.isp`: the physics chain (Brooks et al. 2019 unprocessing + MAET
  degradation), pure numpy/cv2;
* :mod:`.cyclegan_turbo`: an adapter for the official img2img-turbo
  CycleGAN-Turbo day->night model (GPU, user-supplied weights);
* :mod:`.backends`: the one interface of both (``build_backend``);
* :mod:`.convert`: ``convert_coco_to_night``, the whole COCO->night
  conversion (journal, resume, shards) that ``tools/dataset_converters/
  coco_to_night.py`` wraps.

The mmpose transform that applies the ISP on the fly, ``RandomLowLight``,
lives with the other pipeline transforms in :mod:`lowlight_mm.datasets.transforms`.
"""
from . import isp
from .night_backends import NightBackend, backend_settings, build_backend
from .convert import ConversionResult, convert_coco_to_night
from .cyclegan_turbo import CycleGANTurboTranslator

__all__ = ['isp', 'CycleGANTurboTranslator', 'NightBackend', 'build_backend',
           'backend_settings', 'convert_coco_to_night', 'ConversionResult']
