"""``DomainCocoMetric``: COCO keypoint AP of one domain (day or night) of a test run.

A :class:`~lowlight_mm.datasets.CocoNightDataset` in ``mode='both'`` yields
every test instance twice, day then night, each tagged with its ``domain``.
Two of these metrics, one per domain, each with its own prefix, score both
in a single ``tools/test.py`` run: ``coco/AP`` and ``coco-night/AP``. Each
sees exactly the instances of its domain, so each equals a single-dataset
``CocoMetric`` run on that domain alone. mmpose's ``MultiDatasetEvaluator``
cannot do this: it routes samples by ``dataset_name``, which is ``'coco'``
for both halves.

With ``outfile_prefix`` set, each writes its results file
(``<prefix>.keypoints.json``, COCO results with per-keypoint scores), which
``tools/analysis/score_histogram.py`` reads (the paper's Fig. 3).

The pipeline must pack ``domain`` into the sample's metainfo:
``PackPoseInputs(meta_keys=(... , 'domain'))``.
"""
from mmpose.evaluation.metrics import CocoMetric
from mmpose.registry import METRICS

__all__ = ['DomainCocoMetric']


@METRICS.register_module()
class DomainCocoMetric(CocoMetric):
    """:class:`CocoMetric` over the samples of one domain.

    Args:
        domain (str): ``'day'`` or ``'night'``: the samples scored.
        prefix (str, optional): metric name prefix; defaults to ``'coco'``
            for day and ``'coco-night'`` for night.
        **kwargs: :class:`mmpose.evaluation.CocoMetric` arguments.
    """

    def __init__(self, domain='day', prefix=None, **kwargs):
        if domain not in ('day', 'night'):
            raise ValueError(f"DomainCocoMetric: domain must be 'day' or 'night', got {domain!r}")
        self.domain = domain
        super().__init__(prefix=prefix or ('coco' if domain == 'day' else 'coco-night'),
                         **kwargs)

    def process(self, data_batch, data_samples):
        """Keep the samples of ``self.domain``, then :meth:`CocoMetric.process`.

        Raises:
            KeyError: a sample without ``domain`` in its metainfo.
        """
        mine = []
        for ds in data_samples:
            if 'domain' not in ds:
                raise KeyError("DomainCocoMetric: a sample has no 'domain'; add 'domain' "
                               'to PackPoseInputs meta_keys and test on a CocoNightDataset')
            if ds['domain'] == self.domain:
                mine.append(ds)
        if mine:
            super().process(data_batch, mine)
