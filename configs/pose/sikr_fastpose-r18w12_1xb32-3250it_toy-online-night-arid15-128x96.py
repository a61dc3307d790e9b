# The model zoo's M_a (checkpoints/, docs/model_zoo.md): the zoo's M_b,
# sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py, trained on the
# toy world and its synthetic night twin, drawn as the demo's M_a draws it
# (mode='mixed', night_prob 0.5, RandomLowLight right after TopdownAffine).
#
# The twin's preset is 'arid15' (ARID v1.5's published mean), not the demo
# M_a's 'default': of the ISP's presets it is the nearest to the demo's dark
# *validation* clips, whose frames average [0.055, 0.056, 0.052] of full
# scale per RGB channel with std [0.042, 0.042, 0.039]
# (tools/analysis/image_stats.py on make_toy_videos.py --sets dark_val,
# 200 frames): 'arid15' has mean [0.051, 0.045, 0.044], 'arid' [0.080, 0.074,
# 0.073] and 'default' about 0.34 (docs/benchmarks.md). The dark test clips
# were not looked at.
#
# 'arid15' has since become a target preset (a per-image auto-exposure that
# meets ARID v1.5's statistics on real photographs too); this checkpoint was
# trained on the fixed ranges it had then, kept as 'arid15-fixed', so the
# config names those and trains the same twins again.
_base_ = ['./sikr_fastpose-r18w12_1xb32-3250it_toy-online-128x96.py']

lowlight = dict(type='RandomLowLight', seed=0, preset='arid15-fixed')
lowlight_after = [t['type'] for t in _base_.train_pipeline].index('TopdownAffine') + 1
train_pipeline = (_base_.train_pipeline[:lowlight_after] + [lowlight] +
                  _base_.train_pipeline[lowlight_after:])
train_dataloader = dict(
    dataset=dict(mode='mixed', night_prob=0.5, pipeline=train_pipeline))
