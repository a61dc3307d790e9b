"""lowlight_mm.datasets: CocoNightDataset, the toy world, and the pipeline transforms.

* :class:`CocoNightDataset` (``mmpose.registry.DATASETS``): COCO plus its
  synthetic low-light twin;
* :mod:`.transforms`: every mmpose pipeline transform of the package;
* :class:`ToyOnlineDataset` (``mmpose.registry.DATASETS``): the toy world
  rendered on the fly, an endless training set;
* :mod:`.toy`, :mod:`.toy_actions`, :mod:`.toy_videos`: the procedural toy
  world, its action clips and videos (pure numpy/cv2).

The registered classes are imported on first access, so that the pure toy
world and dataset tables do not pull in mmpose.
"""
from ..utils.import_hooks import lazy_exports

_LAZY = {'CocoNightDataset': '.coco_night', 'ToyOnlineDataset': '.toy_online',
         'AlphaPoseBBoxTransform': '.transforms', 'RandomLowLight': '.transforms'}

__all__ = list(_LAZY)


__getattr__ = lazy_exports(__name__, _LAZY)
