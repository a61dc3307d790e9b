"""lowlight_mm.utils.day_night_test: the model-dependent half of a day + night test config."""
from mmengine.config import ConfigDict

from lowlight_mm.utils.day_night_test import day_night_test


def test_the_three_keys_from_a_base_by_hand():
    pack = dict(type='PackPoseInputs')
    base = ConfigDict(pack_keys=('id', 'domain'),
                      val_pipeline=[dict(type='LoadImage'), pack],
                      val_evaluator=dict(type='CocoMetric', ann_file='a/val.json'))
    pipeline, loader, evaluator = day_night_test(base, night_img='val_night/',
                                                 score_prefix='w/s/')
    assert pipeline == [dict(type='LoadImage'), dict(type='PackPoseInputs',
                                                     meta_keys=('id', 'domain'))]
    assert loader == dict(dataset=dict(type='CocoNightDataset', mode='both',
                                       night_data_prefix=dict(img='val_night/'),
                                       pipeline=pipeline))
    assert evaluator == [
        dict(type='DomainCocoMetric', domain='day', ann_file='a/val.json', outfile_prefix='w/s/day'),
        dict(type='DomainCocoMetric', domain='night', ann_file='a/val.json',
             outfile_prefix='w/s/night')]
    assert base.val_pipeline[1] == dict(type='PackPoseInputs')  # the base is not edited
