# The toy counterpart of M_a: the toy SIKR model on the toy world plus its
# low-light twin (CocoNightDataset, mode='both'), synthesised online by
# RandomLowLight after TopdownAffine, so no night copy is written to disk.
# Train and validate on the toy world rendered by
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
_base_ = ['./sikr_fastpose-r18_toy-128x96.py']

# RandomLowLight works on the crop: right after TopdownAffine. Its ranges
# default to the published ones (lowlight_mm/lowlight/isp.py DEFAULT_RANGES:
# Brooks et al. 2019 and MAET); override any of them here, or pick
# preset='mild' / 'dark' / 'extreme'.
lowlight = dict(
    type='RandomLowLight',
    seed=0,
    preset='default',
    ranges=dict(darkness_range=(0.01, 0.4)))
lowlight_after = [t['type'] for t in _base_.train_pipeline
                  ].index('TopdownAffine') + 1
train_pipeline = (_base_.train_pipeline[:lowlight_after] + [lowlight] +
                  _base_.train_pipeline[lowlight_after:])

train_dataloader = dict(
    dataset=dict(
        _delete_=True,
        type='CocoNightDataset',
        mode='both',  # I_d u I_l, as M_a
        night_data_prefix=None,  # online synthesis
        data_root=_base_.data_root,
        data_mode=_base_.data_mode,
        ann_file='annotations/toy_train.json',
        data_prefix=dict(img='images/train/'),
        pipeline=train_pipeline))
