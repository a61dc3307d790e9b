"""``RandomLowLight``: the ISP low-light degradation as an mmpose transform."""
import numpy as np
from mmcv.transforms import BaseTransform
from mmpose.registry import TRANSFORMS

from ...lowlight import isp

__all__ = ['RandomLowLight', 'sample_key']


def sample_key(results):
    """The (image, instance) keys that seed a sample's degradation.

    The image key is ``img_id`` (else ``img_path``), the instance key ``id``
    (lists and arrays flattened), so a sample draws the same degradation in
    every epoch and worker.

    Args:
        results (dict): the pipeline's results.

    Returns:
        tuple: (image key, instance key).
    """
    img_key = results.get('img_id', results.get('img_path'))
    if img_key is None:
        raise KeyError('RandomLowLight needs results["img_id"] or '
                       'results["img_path"] to seed the sample')
    if isinstance(img_key, np.ndarray):
        img_key = img_key.tolist()
    if isinstance(img_key, (list, tuple)):
        img_key = ','.join(map(str, img_key))
    inst = results.get('id', 0)
    if isinstance(inst, np.ndarray):
        inst = inst.tolist()
    if isinstance(inst, (list, tuple)):
        inst = ','.join(map(str, inst))
    return img_key, inst


@TRANSFORMS.register_module()
class RandomLowLight(BaseTransform):
    """Degrade ``results['img']`` to a synthetic low-light capture.

    Put it after ``TopdownAffine``, so it works on the small crop. It changes
    only the pixel values of ``results['img']``; keypoints, boxes and shapes
    are untouched.

    Randomness is derived from ``(seed, img_id, id)`` (see :func:`sample_key`):
    whether it fires, the parameters and the noise are the same for a sample
    in every epoch, worker and process. The parameters are drawn from
    ``(seed, img_id)`` alone, so all instances of an image see the same
    "night" (the online counterpart of one offline twin image); the noise and
    the ``prob`` draw also depend on ``id``. A target preset ('arid',
    'arid15') then sets the exposure, black point and white balance from the
    crop's own histogram (:func:`lowlight_mm.lowlight.isp.expose`), as a
    camera's auto-exposure would; ``lowlight_params`` records the exposed
    parameters, which :func:`~lowlight_mm.lowlight.isp.apply` replays as
    they are.

    When ``results['lowlight']`` is present (set by :class:`CocoNightDataset`
    for samples it wants synthesised online), it decides instead of ``prob``.

    Required Keys:
        - img
        - img_id or img_path

    Modified Keys:
        - img

    Added Keys:
        - lowlight_params (only with ``record_params=True``)

    Args:
        prob (float): probability of degrading a sample. Defaults to 1.0.
        preset (str): a key of :data:`lowlight_mm.lowlight.isp.PRESETS`.
        ranges (dict, optional): overrides of
            :data:`lowlight_mm.lowlight.isp.DEFAULT_RANGES`.
        seed (int): global seed. Defaults to 0.
        channel_order (str): the image's channel order; mmpose's
            ``LoadImage`` gives 'bgr'. Defaults to 'bgr'.
        record_params (bool): store the parameters (or None when skipped) in
            ``results['lowlight_params']``. Defaults to False.
        calibrate_to (str | dict, optional): fit the ranges at build time so
            that the degraded images' statistics match these (a stats JSON
            of ``tools/analysis/image_stats.py``, night footage, or
            ``'arid'``/``'arid15'``; see :mod:`lowlight_mm.lowlight.calibrate`).
            The fitted ranges join ``ranges`` and the fit is kept in
            ``self.calibration``; the fit is seeded by ``seed``.
        calibrate_images (str, optional): the day images the fit degrades
            (a folder, e.g. the training images); needed with
            ``calibrate_to``.
        calibrate_frames (int): how many of them. Defaults to 20.

    Example::

        dict(type='RandomLowLight', preset='arid',
             calibrate_to='work_dirs/robot_stats.json',
             calibrate_images='data/coco/train2017')
    """

    def __init__(self, prob=1.0, preset='default', ranges=None, seed=0,
                 channel_order='bgr', record_params=False, calibrate_to=None,
                 calibrate_images=None, calibrate_frames=20):
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f'prob must be in [0, 1], got {prob}')
        if channel_order not in ('rgb', 'bgr'):
            raise ValueError("channel_order must be 'rgb' or 'bgr', got "
                             f'{channel_order!r}')
        self.prob = float(prob)
        self.preset = preset
        self.ranges = dict(ranges or {})
        # Validate now, so a bad config fails at build time, not in a worker.
        isp.resolve_ranges(preset, **self.ranges)
        self.seed = int(seed)
        self.calibration = None
        if calibrate_to is not None:
            self._calibrate(calibrate_to, calibrate_images, calibrate_frames)
        self.channel_order = channel_order
        self.record_params = record_params
        # built in the process that builds the pipeline, so that the
        # dataloader's forked workers share it (isp.build_noise_pool)
        isp.build_noise_pool()

    def _calibrate(self, target, images, n):
        """Fit the ranges once, in the process that builds the pipeline (the
        workers get copies with the fitted ranges)."""
        from ...lowlight import calibrate as cal
        from ...lowlight import stats as st
        if images is None:
            raise ValueError('RandomLowLight: calibrate_to needs calibrate_images '
                             '(a folder of the day images to degrade)')
        frames = st.load_frames(images, max_frames=n)
        res = cal.calibrate(target, frames, preset=self.preset, ranges=self.ranges,
                            seed=self.seed)
        self.ranges = dict(self.ranges, **res['ranges'])
        self.calibration = res

    def transform(self, results):
        """Degrade ``results['img']`` (H, W, 3) in place of the original.

        Args:
            results (dict): with ``img`` uint8 in [0, 255] or float32 in
                [0, 255] (``LoadImage(to_float32=True)``).

        Returns:
            dict: ``results``.
        """
        img_key, inst = sample_key(results)
        forced = results.get('lowlight')
        if forced is None:
            # a draw in [0, 1) is always below 1 and never below 0: no
            # generator needed at either end
            fire = self.prob >= 1.0 or (self.prob > 0.0 and isp.derive_rng(
                self.seed, img_key, inst, 'prob').random() < self.prob)
        else:
            fire = bool(forced)
        if not fire:
            if self.record_params:
                results['lowlight_params'] = None
            return results
        img = results['img']
        params = isp.sample_params(isp.derive_rng(self.seed, img_key),
                                   preset=self.preset, **self.ranges)
        noise_rng = isp.derive_rng(self.seed, img_key, inst, 'noise')
        if img.dtype == np.uint8:
            params = isp.expose(img, params, self.channel_order)
            out = isp.apply(img, params, noise_rng, self.channel_order)
        elif np.issubdtype(img.dtype, np.floating):
            x = (img.astype(np.float32) * np.float32(1 / 255.0))
            np.clip(x, 0.0, 1.0, out=x)
            params = isp.expose(x, params, self.channel_order)
            out = isp.apply(x, params, noise_rng, self.channel_order)
            out *= np.float32(255.0)
        else:
            raise TypeError(f'RandomLowLight: image of {results.get("img_path")}'
                            f' has dtype {img.dtype}; expected uint8 or float')
        results['img'] = out
        if self.record_params:
            results['lowlight_params'] = params
        return results

    def __repr__(self):
        return (f'{self.__class__.__name__}(prob={self.prob}, '
                f'preset={self.preset!r}, ranges={self.ranges}, '
                f'seed={self.seed}, channel_order={self.channel_order!r})')
