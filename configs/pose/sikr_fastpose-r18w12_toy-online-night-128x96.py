# The demo's M_a: M_b's model, data and iterations
# (sikr_fastpose-r18w12_toy-online-128x96.py), trained on the toy world and
# its synthetic night twin: RandomLowLight (the ISP twin, the process that
# coco_to_night.py applies to the val split) degrades the night samples
# right after TopdownAffine. With endless data, I_d u I_l is drawn as
# mode='mixed' at night_prob 0.5: every image is day or night with equal
# odds (fixed per image by the seed), so a sequential sampler still mixes
# both from the first iteration (mode='both' would put all night samples
# after all day ones).
_base_ = ['./sikr_fastpose-r18w12_toy-online-128x96.py']

lowlight = dict(type='RandomLowLight', seed=0, preset='default')
lowlight_after = [t['type'] for t in _base_.train_pipeline].index('TopdownAffine') + 1
train_pipeline = (_base_.train_pipeline[:lowlight_after] + [lowlight] +
                  _base_.train_pipeline[lowlight_after:])
train_dataloader = dict(
    dataset=dict(mode='mixed', night_prob=0.5, pipeline=train_pipeline))
