"""The model-dependent half of a day + night pose test config.

A day + night test config scores one checkpoint on a val split and on its
night twin in one ``tools/test.py`` run: a ``CocoNightDataset`` in
``mode='both'`` (every detection box twice, day then night) with one
``DomainCocoMetric`` per domain. What does not depend on the model is the
``_base_`` fragment ``configs/_base_/day_night_test.py`` (the
``PackPoseInputs`` keys, ``domain`` among them). What does, the model's
``val_pipeline`` and ``val_evaluator.ann_file``, is in no base the fragment
can read (mmengine resolves each base alone and allows no key twice among
them), so :func:`day_night_test` builds it from the config's ``_base_``::

    _base_ = ['./<model config>.py', '../_base_/day_night_test.py']
    from lowlight_mm.utils.day_night_test import day_night_test  # noqa: E402

    score_prefix = 'work_dirs/<run>/scores/'
    test_pipeline, test_dataloader, test_evaluator = day_night_test(
        _base_, night_img='<val images>_night/', score_prefix=score_prefix)

(the import after ``_base_``: mmengine takes a config whose first statement
imports a package for one in its lazy-import style). Stdlib only.
"""

__all__ = ['day_night_test']


def day_night_test(base, night_img, score_prefix):
    """``(test_pipeline, test_dataloader, test_evaluator)`` of a day + night
    test config.

    Args:
        base (ConfigDict): the config's ``_base_``: a pose model's config
            (``val_pipeline``, ``val_evaluator.ann_file``) and the fragment
            (``pack_keys``).
        night_img (str): the night images' prefix under the data root.
        score_prefix (str): each domain's results file (COCO results with
            per-keypoint scores) is ``<score_prefix>{day,night}.keypoints.json``.

    Returns:
        tuple: the val pipeline with ``PackPoseInputs`` packing ``pack_keys``;
        the ``test_dataloader`` override (merged into the model's); one
        ``DomainCocoMetric`` per domain, day then night.
    """
    test_pipeline = [dict(t, meta_keys=base.pack_keys) if t['type'] == 'PackPoseInputs'
                     else t for t in base.val_pipeline]
    test_dataloader = dict(dataset=dict(type='CocoNightDataset', mode='both',
                                        night_data_prefix=dict(img=night_img),
                                        pipeline=test_pipeline))
    test_evaluator = [dict(type='DomainCocoMetric', domain=d, ann_file=base.val_evaluator.ann_file,
                           outfile_prefix=score_prefix + d) for d in ('day', 'night')]
    return test_pipeline, test_dataloader, test_evaluator
