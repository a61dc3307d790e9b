# A small top-down baseline on the procedural toy world: ResNet-18 (from
# scratch; nothing can be downloaded) with mmpose's HeatmapHead at 128x96.
# It is the reference the toy SIKR config (sikr_fastpose-r18_toy-128x96.py)
# inherits from. The schedule is ours, sized for a CPU.
_base_ = ['mmpose::_base_/default_runtime.py']

custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
default_scope = 'mmpose'

# A few hundred iterations: 790 training people / batch 32 = 25 iters/epoch.
train_cfg = dict(by_epoch=True, max_epochs=12, val_interval=12)
# bf16 autocast (lowlight_mm's BF16OptimWrapper): on an AMX / AVX512-BF16 CPU
# a step is about 1.8x faster than fp32, and the toy AP did not drop (0.096
# vs 0.084; docs/benchmarks.md). CPUs without those units emulate bf16 and
# are slower: use --cfg-options optim_wrapper.type=OptimWrapper there. The
# head's last conv hands fp32 to HeatmapHead.loss, whose accuracy uses numpy.
optim_wrapper = dict(type='BF16OptimWrapper', fp32_modules=['head.final_layer'],
                     optimizer=dict(type='Adam', lr=2e-3))
param_scheduler = [
    dict(type='LinearLR', begin=0, end=30, start_factor=0.01, by_epoch=False),
    dict(type='MultiStepLR', begin=0, end=12, milestones=[9, 11], gamma=0.2,
         by_epoch=True),
]
default_hooks = dict(
    logger=dict(type='LoggerHook', interval=25),
    checkpoint=dict(type='CheckpointHook', interval=12, save_best='coco/AP',
                    rule='greater', max_keep_ckpts=1))
env_cfg = dict(dist_cfg=dict(backend='gloo'))  # CPU-friendly default
randomness = dict(seed=0)

codec = dict(type='MSRAHeatmap', input_size=(96, 128), heatmap_size=(24, 32), sigma=2)

model = dict(
    type='TopdownPoseEstimator',
    data_preprocessor=dict(
        type='PoseDataPreprocessor',
        mean=[123.675, 116.28, 103.53],
        std=[58.395, 57.12, 57.375],
        bgr_to_rgb=True),
    backbone=dict(type='ResNet', depth=18),
    head=dict(
        type='HeatmapHead',
        in_channels=512,
        out_channels=17,
        deconv_out_channels=(128, 128, 128),
        deconv_kernel_sizes=(4, 4, 4),
        loss=dict(type='KeypointMSELoss', use_target_weight=True),
        decoder=codec),
    test_cfg=dict(flip_test=True, flip_mode='heatmap', shift_heatmap=True))

# The toy world, rendered by
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
# It is COCO-format person keypoints, read by mmpose's CocoDataset unchanged.
dataset_type = 'CocoDataset'
data_mode = 'topdown'
data_root = 'data/toy_coco/'

train_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale'),
    dict(type='RandomFlip', direction='horizontal'),
    dict(type='RandomBBoxTransform', rotate_factor=30),
    dict(type='TopdownAffine', input_size=codec['input_size']),
    dict(type='GenerateTarget', encoder=codec),
    dict(type='PackPoseInputs'),
]
val_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale'),
    dict(type='TopdownAffine', input_size=codec['input_size']),
    dict(type='PackPoseInputs'),
]

# No loader workers: on 2 cores they take CPU from the 2 compute threads
# (docs/benchmarks.md, "Set-up and the demo").
train_dataloader = dict(
    batch_size=32,
    num_workers=0,
    persistent_workers=False,
    sampler=dict(type='DefaultSampler', shuffle=True),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        data_mode=data_mode,
        ann_file='annotations/toy_train.json',
        data_prefix=dict(img='images/train/'),
        pipeline=train_pipeline))
val_dataloader = dict(
    batch_size=32,
    num_workers=0,
    persistent_workers=False,
    drop_last=False,
    sampler=dict(type='DefaultSampler', shuffle=False, round_up=False),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        data_mode=data_mode,
        ann_file='annotations/toy_val.json',
        bbox_file=data_root + 'annotations/toy_val_dets.json',
        data_prefix=dict(img='images/val/'),
        test_mode=True,
        pipeline=val_pipeline))
test_dataloader = val_dataloader

val_evaluator = dict(type='CocoMetric', ann_file=data_root + 'annotations/toy_val.json')
test_evaluator = val_evaluator
