"""``ToyOnlineDataset``: endless toy-world training data, rendered per index.

The toy world (:mod:`lowlight_mm.datasets.toy`) renders any image from
``(seed, index)`` alone, so a training set need not be written to disk: each
index of this dataset renders its image when the sampler asks for it, and a
run of ``N`` iterations sees ``N x batch`` fresh people instead of a few
hundred repeated ones. It is a :class:`CocoNightDataset` with online
synthesis, so its modes (``'day'``, ``'night'``, ``'both'``, ``'mixed'``) and
the ``lowlight`` / ``domain`` flags that ``RandomLowLight`` reads are the same
as for COCO and its twin: M_b trains on ``mode='day'``, M_a on
``mode='both'`` (the day sample and its night twin, I_d and I_l).

Index layout: sample ``i`` is slot ``i % slots`` of image ``first_index + i //
slots`` (a slot past the image's last visible figure wraps around), so
consecutive indices share a render, which a one-image cache reuses. Training
images start at ``first_index`` (default 10**6), far past the indices
``make_toy_coco.py`` gives its train and val splits (0 .. a few thousand),
so with the same world seed a training image is never a val image.
"""
import numpy as np

from mmpose.registry import DATASETS

from .coco_night import CocoNightDataset
from .toy import person_annotation, render_image

__all__ = ['ToyOnlineDataset']

DEFAULT_FIRST_INDEX = 10**6


@DATASETS.register_module()
class ToyOnlineDataset(CocoNightDataset):
    """Top-down person samples of the toy world, rendered on the fly.

    Args:
        num_samples (int): N, the number of (day) samples; ``'both'`` has 2N.
        seed (int): world seed (the seed of :func:`render_image`); also the
            seed of the ``'mixed'`` draw.
        first_index (int): image index of sample 0.
        slots (int): samples per rendered image (people are taken in turn).
        max_people (int): at most this many figures per image.
        mode (str): ``'day'``, ``'night'``, ``'both'`` or ``'mixed'``.
        night_prob (float): night probability of ``'mixed'``.
        pipeline (list): the training pipeline (a ``RandomLowLight`` after
            ``TopdownAffine`` degrades the night samples).
        **kwargs: other :class:`CocoNightDataset` arguments (``metainfo``,
            ``test_mode``...). ``ann_file``, ``data_root`` and
            ``night_data_prefix`` are not used.
    """

    def __init__(self, num_samples, seed=0, first_index=DEFAULT_FIRST_INDEX,
                 slots=3, max_people=3, mode='day', night_prob=0.5,
                 pipeline=(), **kwargs):
        if int(num_samples) < 1:
            raise ValueError(f'ToyOnlineDataset: num_samples must be >= 1, got {num_samples}')
        if int(slots) < 1:
            raise ValueError(f'ToyOnlineDataset: slots must be >= 1, got {slots}')
        for key in ('ann_file', 'night_data_prefix', 'lazy_init', 'bbox_file'):
            kwargs.pop(key, None)
        self.num_samples = int(num_samples)
        self.first_index = int(first_index)
        self.slots = int(slots)
        self.max_people = int(max_people)
        self._cache = (None, None)
        # lazy_init: there is no annotation file to load; full_init only
        # marks the dataset ready.
        super().__init__(mode=mode, night_data_prefix=None, night_prob=night_prob,
                         seed=seed, pipeline=list(pipeline), lazy_init=True, **kwargs)
        self.full_init()

    def full_init(self):
        """Nothing to load: samples are rendered in :meth:`get_data_info`."""
        self._fully_initialized = True

    def __len__(self):
        return self.num_samples * (2 if self.mode == 'both' else 1)

    def image_index(self, idx):
        """World image index and slot of (day) sample ``idx``."""
        return self.first_index + idx // self.slots, idx % self.slots

    def _render(self, image_index):
        if self._cache[0] != image_index:
            toy = render_image(self.seed, image_index, self.max_people)
            anns = [person_annotation(p, image_index + 1, (image_index + 1) * 10 + k)
                    for k, p in enumerate(toy.people)]
            self._cache = (image_index, (toy.image, [a for a in anns if a is not None]))
        return self._cache[1]

    def _instance(self, idx):
        """The day data info of sample ``idx`` (0 <= idx < N)."""
        image_index, slot = self.image_index(idx)
        img, anns = self._render(image_index)
        image_index_k = image_index
        while not anns:  # an image where nothing shows: a fixed other one
            image_index_k += 7919 * self.slots * 10**6
            img, anns = self._render(image_index_k)
        ann = anns[slot % len(anns)]
        h, w = img.shape[:2]
        x, y, bw, bh = ann['bbox']
        bbox = np.array([[np.clip(x, 0, w - 1), np.clip(y, 0, h - 1),
                          np.clip(x + bw, 0, w - 1), np.clip(y + bh, 0, h - 1)]], np.float32)
        kps = np.array(ann['keypoints'], np.float32).reshape(1, -1, 3)
        return {
            # A copy: the pipeline writes into the image (RandomLowLight).
            'img': img.copy(),
            'img_id': image_index_k + 1,
            'img_path': f'toy_online/{self.seed}/{image_index_k:09d}.jpg',
            'bbox': bbox,
            'bbox_score': np.ones(1, np.float32),
            'num_keypoints': ann['num_keypoints'],
            'keypoints': kps[..., :2],
            'keypoints_visible': np.minimum(1, kps[..., 2]),
            'area': np.array(ann['area'], np.float32),
            'iscrowd': 0,
            'segmentation': None,
            # Unique per sample, so RandomLowLight draws per instance.
            'id': (image_index_k + 1) * 10 + slot,
            'category_id': np.array(1),
        }

    def get_data_info(self, idx):
        """Data info of sample ``idx`` with the dataset's metainfo keys.

        Args:
            idx (int): 0 <= idx < len(self).

        Returns:
            dict: an mmpose top-down data info with ``img`` (H, W, 3) uint8
            BGR already loaded, ``domain`` and ``lowlight``.
        """
        idx = int(idx)
        if not 0 <= idx < len(self):
            raise IndexError(f'ToyOnlineDataset: index {idx} out of range 0..{len(self) - 1}')
        night_half = self.mode == 'both' and idx >= self.num_samples
        info = self._instance(idx - self.num_samples if night_half else idx)
        if self.mode == 'night' or night_half or (
                self.mode == 'mixed' and self.is_night(info['img_id'])):
            info = self._night(info)
        else:
            info = self._day(info)
        for key in ('dataset_name', 'upper_body_ids', 'lower_body_ids', 'flip_pairs',
                    'dataset_keypoint_weights', 'flip_indices', 'skeleton_links'):
            # Shared, not deep-copied as CocoDataset does: no transform writes
            # them, and the copies cost as much as the render.
            info[key] = self._metainfo[key]
        return info
