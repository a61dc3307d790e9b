# The demo's M_b: FastPose (SE-ResNet-18 at 3/16 width + DUC neck) with
# the SIKR head at 128x96, trained from scratch on the toy world rendered on
# the fly (ToyOnlineDataset: every sample a new person, so nothing repeats)
# and validated on the on-disk toy val split from
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
# Its counterpart M_a (sikr_fastpose-r18w12_toy-online-night-128x96.py) has
# the same model and iterations and adds the night twin.
#
# The recipe is ours, sized for one CPU core in about five minutes; each
# change below was measured against the one before on the toy val split
# (docs/demo.md, "The pose recipe"): fp32, Adam at 1e-2, no rotation
# augmentation, the backbone's last two stages at stride 1 (output stride 8),
# the SIKR logits' bias initialised at -8, and 128x96 at width 12 rather than
# 64x48 at width 16 (0.31 vs 0.27 AP in the same time: the figures' faces,
# which tell their left from their right, are a few pixels at 64x48).
_base_ = ['./sikr_fastpose-r18_toy-128x96.py']

input_size = (96, 128)
codec = dict(type='RegressionLabel', input_size=input_size)

# Iterations, not epochs: the online set has no natural epoch.
max_iters = 650
batch_size = 32
train_cfg = dict(_delete_=True, type='IterBasedTrainLoop', max_iters=max_iters,
                 val_interval=max_iters)
# fp32: bf16 is emulated, and far slower, on CPUs without AVX512-BF16 or AMX,
# and the iterations are sized for fp32 on this project's 2-core EPYC.
optim_wrapper = dict(_delete_=True, type='OptimWrapper',
                     optimizer=dict(type='Adam', lr=1e-2))
param_scheduler = [
    dict(type='LinearLR', begin=0, end=50, start_factor=0.01, by_epoch=False),
    dict(type='CosineAnnealingLR', begin=0, end=max_iters, T_max=max_iters,
         eta_min=1e-5, by_epoch=False),
]
default_hooks = dict(
    logger=dict(type='LoggerHook', interval=50),
    checkpoint=dict(type='CheckpointHook', by_epoch=False, interval=max_iters,
                    save_best=None, max_keep_ckpts=1))
log_processor = dict(by_epoch=False)

width = 12
model = dict(
    # Output stride 8: stage 4 keeps 16x12 cells (at 64x48, stride 32 left a
    # padded 2x2, and stride 8 gave 1.8x the AP in the same time).
    backbone=dict(base_channels=width, strides=(1, 2, 1, 1)),
    # Stage 4 has 8 * width channels; the leading PixelShuffle(2) alone brings
    # stride 8 to the head's stride 4 (32x24 logits), so no DUC follows it.
    neck=dict(in_channels=8 * width, duc_channels=()),
    # A bias of -8 starts every pixel's sigmoid near 0 (3e-4), where the
    # normalised map behaves like a softmax: the background holds almost no
    # mass from the first step, instead of every pixel's 0.5 pulling the
    # integral to the centre (AlphaPose starts at 0, from an ImageNet
    # backbone). 2.1x the AP in the same time at 64x48.
    head=dict(in_channels=2 * width, decoder=codec,
              init_cfg=[dict(type='Normal', layer=['Conv2d'], std=0.001, bias=-8.0)]))

train_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale'),
    dict(type='RandomFlip', direction='horizontal'),
    # AlphaPose's box augmentation (numpy draws; mmpose's truncated normals
    # go through scipy and cost as much as rendering the image), mild: every
    # sample is new, so it only needs to cover the val boxes' 5 % jitter.
    # Rotation (AlphaPose: 30 degrees) cost 2.7x the AP in the same time.
    dict(type='AlphaPoseBBoxTransform', scale_factor=0.1, rotate_factor=0),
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
