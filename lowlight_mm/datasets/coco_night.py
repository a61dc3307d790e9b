"""``CocoNightDataset``: COCO plus its synthetic low-light twin."""
import copy
import os.path as osp

from mmengine.logging import print_log
from mmpose.datasets.datasets.body.coco_dataset import CocoDataset
from mmpose.registry import DATASETS

from ..lowlight.isp import derive_rng

__all__ = ['CocoNightDataset']

MODES = ('day', 'night', 'both', 'mixed')


@DATASETS.register_module()
class CocoNightDataset(CocoDataset):
    """COCO with a low-light twin of the same geometry and annotations.

    The twin is either a directory of converted images with the same file
    names (``tools/dataset_converters/coco_to_night.py``), given by
    ``night_data_prefix``, or, when that is None, synthesised online: the
    dataset then sets ``data_info['lowlight']`` (True for night samples,
    False for day ones) and a ``RandomLowLight`` in the pipeline (after
    ``TopdownAffine``; in a ``CombinedDataset``, the wrapper's pipeline) does
    the work.

    Modes:

    * ``'day'``: COCO only (N samples);
    * ``'night'``: the twin only (N samples);
    * ``'both'``: day then night, I_d and I_l (2N samples; the paper's
      training set);
    * ``'mixed'``: N samples, each one night with probability ``night_prob``.
      The draw is per image, from ``(seed, img_id)``: fixed across epochs and
      workers, and all instances of an image share it.

    Every sample carries ``domain`` ('day' or 'night'). Test mode with
    ``bbox_file`` works as in ``CocoDataset``, with the same ``id``s and
    ``img_id``s, so ``CocoMetric`` evaluates night images against the same
    ground truth. Use 'day' or 'night' for evaluation: 'both' repeats each
    id.

    Args:
        mode (str): one of 'day', 'night', 'both', 'mixed'. Defaults to 'both'.
        night_data_prefix (dict, optional): ``dict(img=...)``, the twin's image
            directory, joined with ``data_root`` like ``data_prefix``. None
            means online synthesis.
        night_prob (float): the night probability of 'mixed'. Defaults to 0.5.
        seed (int): seed of the 'mixed' draw. Defaults to 0.
        **kwargs: :class:`mmpose.datasets.CocoDataset` arguments.
    """

    def __init__(self, mode='both', night_data_prefix=None, night_prob=0.5,
                 seed=0, **kwargs):
        if mode not in MODES:
            raise ValueError(f'CocoNightDataset: mode must be one of {MODES}, '
                             f'got {mode!r}')
        if not 0.0 <= night_prob <= 1.0:
            raise ValueError('CocoNightDataset: night_prob must be in [0, 1], '
                             f'got {night_prob}')
        if night_data_prefix is not None and not (
                isinstance(night_data_prefix, dict)
                and isinstance(night_data_prefix.get('img'), str)):
            raise ValueError('CocoNightDataset: night_data_prefix must be '
                             f"dict(img='dir/'), got {night_data_prefix!r}")
        self.mode = mode
        self.night_prob = float(night_prob)
        self.seed = int(seed)
        self.night_data_prefix = copy.copy(night_data_prefix)
        data_root = kwargs.get('data_root')
        if self.night_data_prefix is not None and data_root and \
                not osp.isabs(self.night_data_prefix['img']):
            self.night_data_prefix['img'] = osp.join(
                data_root, self.night_data_prefix['img'])
        super().__init__(**kwargs)
        if self.online and not any(
                type(t).__name__ == 'RandomLowLight'
                for t in getattr(self.pipeline, 'transforms', [])):
            print_log(
                f'CocoNightDataset(mode={mode!r}) synthesises night samples '
                'online: put RandomLowLight after TopdownAffine in this '
                "pipeline (or the wrapping dataset's), or pass "
                'night_data_prefix', logger='current', level=30)

    @property
    def online(self):
        """Whether night samples are synthesised in the pipeline."""
        return self.night_data_prefix is None and self.mode != 'day'

    def _night(self, info):
        info = dict(info, domain='night')
        if self.night_data_prefix is None:
            info['lowlight'] = True
        else:
            rel = osp.relpath(info['img_path'], self.data_prefix['img'])
            info['img_path'] = osp.join(self.night_data_prefix['img'], rel)
        return info

    def _day(self, info):
        info = dict(info, domain='day')
        if self.online:
            info['lowlight'] = False
        return info

    def load_data_list(self):
        """The day list from ``CocoDataset``, then the night copies by mode.

        Returns:
            list[dict]: N or 2N data infos.
        """
        if self.night_data_prefix is not None and self.mode != 'day' and \
                not osp.isdir(self.night_data_prefix['img']):
            raise FileNotFoundError(
                'CocoNightDataset: night image directory '
                f'{self.night_data_prefix["img"]} not found; make it with '
                'tools/dataset_converters/coco_to_night.py or set '
                'night_data_prefix=None for online synthesis')
        day = super().load_data_list()
        if self.mode == 'night':
            return [self._night(d) for d in day]
        if self.mode == 'both':
            return [self._day(d) for d in day] + [self._night(d) for d in day]
        return [self._day(d) for d in day]  # 'day', and 'mixed' before the draw

    def is_night(self, img_id):
        """The 'mixed' draw for an image (always False/True in other modes)."""
        if self.mode in ('day', 'night'):
            return self.mode == 'night'
        return bool(derive_rng(self.seed, img_id, 'mixed').random()
                    < self.night_prob)

    def get_data_info(self, idx):
        """Data info of sample ``idx``, night-converted under 'mixed'."""
        info = super().get_data_info(idx)
        if self.mode == 'mixed' and self.is_night(info['img_id']):
            info = self._night(info)
        return info
