# M_b: AlphaPose FastPose ResNet-50 trained with Symmetric Integral Keypoint
# Regression (SIKR) on COCO train2017, evaluated on val2017.
#
# Every schedule number below (Adam, lr 1e-4, batch 76 on one GPU, 120 epochs,
# lr x0.1 at epochs 90 and 120) is the paper's, Section 4.2. The augmentation
# is AlphaPose's own (SimpleTransform of its FastPose COCO configs).
#
# M_a (the same model on COCO + COCO-night for 240 epochs) inherits this file
# and replaces `train_dataloader.dataset`; the top-level `codec`,
# `train_pipeline`, `val_pipeline` and `data_root` are there for it.
_base_ = ['mmpose::_base_/default_runtime.py']

custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
default_scope = 'mmpose'

# runtime (paper, Section 4.2)
train_cfg = dict(by_epoch=True, max_epochs=120, val_interval=10)
optim_wrapper = dict(optimizer=dict(type='Adam', lr=1e-4))
param_scheduler = [
    # The paper's milestones; the one at 120 coincides with the end of M_b's
    # schedule and only takes effect in longer schedules built on this one.
    dict(
        type='MultiStepLR',
        begin=0,
        end=train_cfg['max_epochs'],
        milestones=[90, 120],
        gamma=0.1,
        by_epoch=True)
]
auto_scale_lr = dict(base_batch_size=76)
default_hooks = dict(checkpoint=dict(save_best='coco/AP', rule='greater'))

# codec: labels are input-space coordinates normalised to [0, 1].
codec = dict(type='RegressionLabel', input_size=(192, 256))

# model
model = dict(
    type='TopdownPoseEstimator',
    # AlphaPose: RGB / 255 - (0.406, 0.457, 0.480), no std division.
    data_preprocessor=dict(
        type='PoseDataPreprocessor',
        mean=[0.406 * 255, 0.457 * 255, 0.480 * 255],
        std=[255.0, 255.0, 255.0],
        bgr_to_rgb=True),
    backbone=dict(
        type='FastPoseResNet',
        depth=50,
        # AlphaPose starts from torchvision's ImageNet ResNet; the SE blocks,
        # which torchvision lacks, keep their initialisation.
        init_cfg=dict(type='Pretrained', checkpoint='torchvision://resnet50')),
    neck=dict(type='DUCNeck', in_channels=2048, conv_dim=128),
    head=dict(
        type='SIKRHead',
        in_channels=128,
        num_joints=17,
        amplitude=2.0,
        loss=dict(type='SIKRLoss', reduction='alphapose'),
        decoder=codec),
    test_cfg=dict(flip_test=True, shift_coords=True))

# data
dataset_type = 'CocoDataset'
data_mode = 'topdown'
data_root = 'data/coco/'

train_pipeline = [
    dict(type='LoadImage'),
    # AlphaPose pads the box by 1.25.
    dict(type='GetBBoxCenterScale', padding=1.25),
    dict(type='RandomFlip', direction='horizontal', prob=0.5),
    dict(type='RandomHalfBody', prob=0.3),
    # AlphaPose: scale x clip(N(1, 0.35), 0.65, 1.35); rotation
    # clip(N(0, 45), -90, 90) with p = 0.6; no shift. Clipped normals, as
    # AlphaPose draws them (mmpose's RandomBBoxTransform draws truncated ones).
    dict(type='AlphaPoseBBoxTransform', scale_factor=0.35, rotate_factor=45.0,
         rotate_prob=0.6),
    dict(type='TopdownAffine', input_size=codec['input_size']),
    dict(type='GenerateTarget', encoder=codec),
    dict(type='PackPoseInputs')
]
val_pipeline = [
    dict(type='LoadImage'),
    dict(type='GetBBoxCenterScale', padding=1.25),
    dict(type='TopdownAffine', input_size=codec['input_size']),
    dict(type='PackPoseInputs')
]

train_dataloader = dict(
    batch_size=76,  # paper, Section 4.2: batch 76 on one GPU
    num_workers=4,
    persistent_workers=True,
    sampler=dict(type='DefaultSampler', shuffle=True),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        data_mode=data_mode,
        ann_file='annotations/person_keypoints_train2017.json',
        data_prefix=dict(img='train2017/'),
        pipeline=train_pipeline,
    ))
val_dataloader = dict(
    batch_size=32,
    num_workers=4,
    persistent_workers=True,
    drop_last=False,
    sampler=dict(type='DefaultSampler', shuffle=False, round_up=False),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        data_mode=data_mode,
        ann_file='annotations/person_keypoints_val2017.json',
        bbox_file='data/coco/person_detection_results/'
        'COCO_val2017_detections_AP_H_56_person.json',
        data_prefix=dict(img='val2017/'),
        test_mode=True,
        pipeline=val_pipeline,
    ))
test_dataloader = val_dataloader

val_evaluator = dict(
    type='CocoMetric',
    ann_file=data_root + 'annotations/person_keypoints_val2017.json')
test_evaluator = val_evaluator
