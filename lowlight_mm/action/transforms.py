"""``KeypointScoreFilter``: the keypoint filter as an MMAction2 skeleton transform.

A thin adapter over the numpy core :mod:`lowlight_mm.thresholds.filter`.
"""
from mmcv.transforms import BaseTransform
from mmaction.registry import TRANSFORMS

from ..thresholds.filter import FILTER_MODES, filter_keypoints, threshold_spec

__all__ = ['KeypointScoreFilter']


@TRANSFORMS.register_module()
class KeypointScoreFilter(BaseTransform):
    """Discard keypoints whose confidence is below a threshold (skeleton pipeline).

    Place it after ``PreNormalize2D`` and before ``GenSkeFeat``::

        dict(type='PreNormalize2D'),
        dict(type='KeypointScoreFilter', threshold=0.507),
        dict(type='GenSkeFeat', dataset='coco', feats=['j']),

    Required Keys:

        - keypoint (M, T, V, C)
        - keypoint_score (M, T, V)

    Modified Keys:

        - keypoint
        - keypoint_score

    Added Keys:

        - num_dropped_keypoints (int): detected joints (score > 0) dropped.
        - keypoint_threshold (float): the threshold used.
        - keypoint_threshold_source (str): 'fixed', 'file', 'clip' or
          'default: <cause>' (a per-clip fit fell back).

    Args:
        threshold (float | dict): a float; ``dict(file='thresholds.json',
            method='otsu')``, read once from a file that
            ``tools/analysis/fit_threshold.py`` wrote; or
            ``dict(method='otsu', scope='clip', default=0.5)``, fitted on each
            clip's own scores (adapting to its lighting), with ``default``
            used when the clip's distribution is degenerate or (unless
            ``require_bimodal=False`` is in the dict) not bimodal. Other keys
            of a clip dict (``bins``, ...) go to the fitter.
        mode (str): 'zero' (coordinates and score of a dropped joint become 0,
            MMAction2's padding values) or 'interpolate' (linear in time
            between the nearest kept detections of the same person and joint);
            see :func:`lowlight_mm.thresholds.filter_keypoints`.
    """

    def __init__(self, threshold, mode='zero'):
        if mode not in FILTER_MODES:
            raise ValueError(f'mode must be one of {FILTER_MODES}, got {mode!r}')
        self.mode = mode
        self.threshold = threshold
        self._spec = threshold_spec(threshold)

    def transform(self, results):
        """Filter ``results['keypoint']`` and ``results['keypoint_score']``.

        Args:
            results (dict): the pipeline's result dict.

        Returns:
            dict: the same dict, filtered, with the added keys above.
        """
        if 'keypoint' not in results or 'keypoint_score' not in results:
            raise KeyError('KeypointScoreFilter needs results["keypoint"] (M, T, V, C) and '
                           'results["keypoint_score"] (M, T, V); put it before GenSkeFeat, '
                           'which merges the score into the keypoint array')
        t, source = self._spec.resolve(results['keypoint_score'])
        kp, sc, n = filter_keypoints(results['keypoint'], results['keypoint_score'], t,
                                     self.mode)
        results['keypoint'], results['keypoint_score'] = kp, sc
        results['num_dropped_keypoints'] = n
        results['keypoint_threshold'] = t
        results['keypoint_threshold_source'] = source
        return results

    def __repr__(self):
        return f'{self.__class__.__name__}(threshold={self.threshold!r}, mode={self.mode!r})'
