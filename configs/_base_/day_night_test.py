# What a day + night test config adds to a pose model's config: one
# tools/test.py run scores a checkpoint on a val split and on its night twin
# (a CocoNightDataset in mode='both': every detection box twice, day then
# night) with one DomainCocoMetric per domain. A config lists this fragment
# beside its model's config in `_base_`, and builds what depends on the model
# (its val_pipeline and val_evaluator.ann_file) and on the data (the night
# images' prefix, where the score files go) with
# lowlight_mm.utils.day_night_test:
#
#   from lowlight_mm.utils.day_night_test import day_night_test  # noqa: E402
#   score_prefix = 'work_dirs/<run>/scores/'
#   test_pipeline, test_dataloader, test_evaluator = day_night_test(
#       _base_, night_img='<val images>_night/', score_prefix=score_prefix)
#
# (mmengine allows no key twice among a config's bases, and both model configs
# define test_dataloader and test_evaluator, so those are made in the config.)

# `domain` must reach the metric: PackPoseInputs' default keys plus it.
pack_keys = ('id', 'img_id', 'img_path', 'category_id', 'crowd_index', 'ori_shape',
             'img_shape', 'input_size', 'input_center', 'input_scale', 'flip',
             'flip_direction', 'flip_indices', 'raw_ann_info', 'dataset_name', 'domain')
