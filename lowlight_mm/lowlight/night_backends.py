"""One interface for the night-synthesis backends (ISP physics, CycleGAN-Turbo).

A backend turns a day image into its night twin::

    backend = build_backend('isp', seed=0, preset='mild')
    night, params = backend(img_bgr, image_id)      # one image
    outs = backend.batch([img1, img2], [id1, id2])  # [(night, params), ...]
    backend.settings()                              # what to record and compare

so the converter (:func:`lowlight_mm.lowlight.convert.convert_coco_to_night`),
the figure tool and the tests make one call instead of a branch per backend.

* ``name``: ``'isp'`` or ``'cyclegan_turbo'``;
* ``batch_size``: images per :meth:`batch` call that the backend wants (1 for
  the ISP);
* ``parallel``: whether the backend may be copied into worker processes
  (the CPU ISP yes; a GPU model no);
* ``settings()``: a JSON-serialisable dict that fixes the output, written
  into the annotation file and compared by ``--resume`` / ``--merge``;
* ``__call__(img_bgr, key) -> (night_bgr, params)``: ``key`` (the image id)
  seeds the ISP, so a result depends only on ``(seed, key)``; ``params`` are
  the JSON-serialisable parameters of that image (the manifest's ``params``).

:func:`backend_settings` gives the settings of a backend without building
it (a CycleGAN-Turbo model needs a GPU; merging shards must not).
"""
import json

from ..utils.cli import InputError
from . import isp

__all__ = ['NightBackend', 'ISPBackend', 'CycleGANTurboBackend', 'BACKENDS',
           'build_backend', 'backend_settings', 'UnknownBackendError']

try:
    from typing import Protocol, runtime_checkable
except ImportError:  # pragma: no cover - Python < 3.8
    Protocol, runtime_checkable = object, (lambda cls: cls)


class UnknownBackendError(InputError):
    """A backend name that is not one of :data:`BACKENDS`."""


@runtime_checkable
class NightBackend(Protocol):
    """What every night-synthesis backend provides (see the module doc)."""

    name: str
    batch_size: int
    parallel: bool

    def settings(self) -> dict:
        ...

    def __call__(self, img_bgr, key):
        ...

    def batch(self, imgs_bgr, keys):
        ...


def _jsonable(obj):
    return json.loads(json.dumps(obj))


class ISPBackend:
    """The physics chain of :mod:`.isp`: ``isp.synthesize(img, seed, key)``.

    Args:
        seed (int): the global seed; an image's result depends only on
            ``(seed, key)``.
        preset (str): a key of :data:`.isp.PRESETS`.
        ranges (dict, optional): overrides of :data:`.isp.DEFAULT_RANGES`.
        channel_order (str): of the images passed in ('bgr': what cv2 reads).

    Raises:
        InputError: an unknown preset or range key, or an invalid range.
    """

    name = 'isp'
    batch_size = 1
    parallel = True

    def __init__(self, seed=0, preset='default', ranges=None,
                 channel_order='bgr'):
        self.seed, self.preset = int(seed), preset
        self.channel_order = channel_order
        try:
            # Resolved once: every call gets the complete, checked set.
            self.ranges = _jsonable(isp.resolve_ranges(preset, **(ranges or {})))
        except ValueError as e:
            raise InputError(f'isp backend: {e}') from None

    @classmethod
    def describe(cls, seed=0, preset='default', ranges=None, **_):
        return cls(seed, preset, ranges).settings()

    def settings(self):
        return dict(backend=self.name, seed=self.seed, preset=self.preset,
                    ranges=self.ranges)

    def __call__(self, img_bgr, key):
        out, params = isp.synthesize(img_bgr, self.seed, key,
                                     preset=self.preset,
                                     channel_order=self.channel_order,
                                     **self.ranges)
        return out, params

    def batch(self, imgs_bgr, keys):
        return [self(img, key) for img, key in zip(imgs_bgr, keys)]


class CycleGANTurboBackend:
    """img2img-turbo's CycleGAN-Turbo day->night model, through
    :class:`.cyclegan_turbo.CycleGANTurboTranslator` (GPU, local weights).

    Args:
        seed (int): seeds torch before each batch.
        translator (CycleGANTurboTranslator, optional): a ready translator;
            otherwise one is built from ``**cfg``.
        **cfg: ``repo``, ``sd_turbo``, ``checkpoint``, ``model``, ``device``,
            ``fp16``, ``batch_size``, ``caption``, ... of the translator.

    Raises:
        MissingCycleGANTurboError: the checkout, weights, packages or GPU
            are missing (an :class:`InputError`).
    """

    name = 'cyclegan_turbo'
    parallel = False

    def __init__(self, seed=0, translator=None, **cfg):
        if translator is None:
            from .cyclegan_turbo import CycleGANTurboTranslator
            cfg.setdefault('channel_order', 'bgr')
            translator = CycleGANTurboTranslator(seed=seed, **cfg)
        self.translator = translator
        self.batch_size = translator.batch_size

    @classmethod
    def describe(cls, seed=0, **cfg):
        from .cyclegan_turbo import CycleGANTurboTranslator
        return CycleGANTurboTranslator.settings_of(seed=seed, **cfg)

    def settings(self):
        return self.translator.describe()

    def __call__(self, img_bgr, key):
        return self.batch([img_bgr], [key])[0]

    def batch(self, imgs_bgr, keys):
        params = self.settings()
        return [(out, params) for out in self.translator(list(imgs_bgr))]


#: backend name -> class.
BACKENDS = {cls.name: cls for cls in (ISPBackend, CycleGANTurboBackend)}


def _backend_class(name):
    try:
        return BACKENDS[name]
    except KeyError:
        raise UnknownBackendError(f'unknown night-synthesis backend {name!r}; '
                                  f'expected one of {sorted(BACKENDS)}') from None


def build_backend(name, **cfg):
    """Build a backend by name.

    Args:
        name (str): a key of :data:`BACKENDS`.
        **cfg: the backend's arguments (``seed`` for every backend).

    Returns:
        NightBackend
    """
    return _backend_class(name)(**cfg)


def backend_settings(name, **cfg):
    """The :meth:`settings` that ``build_backend(name, **cfg)`` would report,
    without loading any model."""
    return _backend_class(name).describe(**cfg)
