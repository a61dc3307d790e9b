# What a day + night test config adds to a pose model's config: one
# tools/test.py run scores a checkpoint on a val split and on its night twin
# (a CocoNightDataset in mode='both': every detection box twice, day then
# night) with one DomainCocoMetric per domain. A config lists this fragment
# beside its model's config in `_base_` and fills in what depends on the model
# and the data (its val_pipeline, val_evaluator.ann_file, the night images'
# prefix and where the score files go):
#
#   test_pipeline = [dict(t, meta_keys=_base_.pack_keys) if t['type'] == 'PackPoseInputs'
#                    else t for t in _base_.val_pipeline]
#   test_dataloader = dict(dataset=dict(type='CocoNightDataset', mode='both',
#                                       night_data_prefix=dict(img=...), pipeline=test_pipeline))
#   test_evaluator = [dict(type='DomainCocoMetric', domain=d, outfile_prefix=score_prefix + d,
#                          ann_file=_base_.val_evaluator.ann_file) for d in ('day', 'night')]
#
# (mmengine allows no key twice among a config's bases, and both model configs
# define test_dataloader and test_evaluator, so those stay in the configs.)

# `domain` must reach the metric: PackPoseInputs' default keys plus it.
pack_keys = ('id', 'img_id', 'img_path', 'category_id', 'crowd_index', 'ori_shape',
             'img_shape', 'input_size', 'input_center', 'input_scale', 'flip',
             'flip_direction', 'flip_indices', 'raw_ann_info', 'dataset_name', 'domain')
