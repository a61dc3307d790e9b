# The demo's M_b: FastPose (SE-ResNet-18 at a quarter width + DUC neck) with
# the SIKR head at 64x48, trained from scratch on the toy world rendered on
# the fly (ToyOnlineDataset: every sample a new person, so nothing repeats)
# and validated on the on-disk toy val split from
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
# Its counterpart M_a (sikr_fastpose-r18w16_toy-online-night-64x48.py) has
# the same model and iterations and adds the night twin.
_base_ = ['./sikr_fastpose-r18_toy-128x96.py']

input_size = (48, 64)
codec = dict(type='RegressionLabel', input_size=input_size)

# Iterations, not epochs: the online set has no natural epoch.
max_iters = 500
batch_size = 64
train_cfg = dict(_delete_=True, type='IterBasedTrainLoop', max_iters=max_iters,
                 val_interval=max_iters)
param_scheduler = [
    dict(type='LinearLR', begin=0, end=40, start_factor=0.01, by_epoch=False),
    dict(type='CosineAnnealingLR', begin=0, end=max_iters, T_max=max_iters,
         eta_min=1e-5, by_epoch=False),
]
default_hooks = dict(
    logger=dict(type='LoggerHook', interval=50),
    checkpoint=dict(type='CheckpointHook', by_epoch=False, interval=max_iters,
                    save_best=None, max_keep_ckpts=1))
log_processor = dict(by_epoch=False)

width = 16
model = dict(
    backbone=dict(base_channels=width),
    # Stage 4 has 8 * width channels; two DUCs keep FastPose's 4:1 shuffle.
    neck=dict(in_channels=8 * width, duc_channels=(8 * width, 8 * width)),
    head=dict(in_channels=2 * width, decoder=codec))

train_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale'),
    dict(type='RandomFlip', direction='horizontal'),
    # AlphaPose's box augmentation (numpy draws; mmpose's truncated normals
    # go through scipy and cost as much as rendering the image).
    dict(type='AlphaPoseBBoxTransform', scale_factor=0.25, rotate_factor=30),
    dict(type='TopdownAffine', input_size=input_size),
    dict(type='GenerateTarget', encoder=codec),
    dict(type='PackPoseInputs'),
]
val_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale'),
    dict(type='TopdownAffine', input_size=input_size),
    dict(type='PackPoseInputs'),
]
# World seed 0 as make_toy_coco.py's default; training images start at index
# 10**6, past every on-disk split, so val images are never trained on.
train_dataloader = dict(
    batch_size=batch_size,
    # i.i.d. samples already: a sequential sampler lets consecutive samples
    # share a render (ToyOnlineDataset's one-image cache).
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(
        _delete_=True,
        type='ToyOnlineDataset',
        num_samples=max_iters * batch_size,
        seed=0,
        mode='day',
        pipeline=train_pipeline))
val_dataloader = dict(dataset=dict(pipeline=val_pipeline))
test_dataloader = val_dataloader
