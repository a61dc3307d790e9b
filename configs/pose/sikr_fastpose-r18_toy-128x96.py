# The demo pose model: FastPose (SE-ResNet-18 + DUC neck) with the SIKR head
# at 128x96, trained from scratch on the procedural toy world. It shares the
# toy baseline's data, augmentation and runtime, and swaps in the method's
# model, codec and AlphaPose's input normalisation:
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
#   python tools/train.py configs/pose/sikr_fastpose-r18_toy-128x96.py
_base_ = ['./td-hm_res18_toy-128x96.py']

# 500 steps, more than the baseline's 300: from scratch, the integral head
# needs more of them (our schedule, not the paper's; docs/benchmarks.md has
# what it reached).
train_cfg = dict(max_epochs=20, val_interval=20)
param_scheduler = [
    dict(type='LinearLR', begin=0, end=30, start_factor=0.01, by_epoch=False),
    dict(type='MultiStepLR', begin=0, end=20, milestones=[15, 18], gamma=0.2,
         by_epoch=True),
]
default_hooks = dict(checkpoint=dict(interval=20))
# The base's bf16 autocast; SIKRHead computes its integral and loss in fp32
# itself, so no output needs casting back.
optim_wrapper = dict(fp32_modules=[])

# Regression labels in [0, 1]; the 32x24 logit map is stride 4.
codec = dict(type='RegressionLabel', input_size=(96, 128))

model = dict(
    # AlphaPose: RGB / 255 - (0.406, 0.457, 0.480), no std division.
    data_preprocessor=dict(
        mean=[0.406 * 255, 0.457 * 255, 0.480 * 255],
        std=[255.0, 255.0, 255.0],
        bgr_to_rgb=True),
    backbone=dict(_delete_=True, type='FastPoseResNet', depth=18),
    # ResNet-18 ends in 512 channels, a quarter of FastPose-R50's 2048, so
    # both DUCs are 128 -> 512 (output 128 channels, as in FastPose).
    neck=dict(type='DUCNeck', in_channels=512, duc_channels=(512, 512)),
    head=dict(
        _delete_=True,
        type='SIKRHead',
        in_channels=128,
        num_joints=17,
        amplitude=2.0,
        loss=dict(type='SIKRLoss'),
        decoder=codec),
    test_cfg=dict(_delete_=True, flip_test=True, shift_coords=True))

# Only the target encoder changes: the base's augmentation, val pipeline
# (same 128x96 input) and data loaders are kept.
train_pipeline = [
    dict(t, encoder=codec) if t['type'] == 'GenerateTarget' else t
    for t in _base_.train_pipeline
]
train_dataloader = dict(dataset=dict(pipeline=train_pipeline))
