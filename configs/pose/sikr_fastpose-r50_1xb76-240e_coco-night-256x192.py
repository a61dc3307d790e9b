# M_a: M_b's model (FastPose ResNet-50 + DUC + SIKR head) trained on COCO
# train2017 plus its low-light twin, I_d u I_l (2N samples), for 240 epochs.
#
# The model, optimiser (Adam, lr 1e-4), batch (76 on one GPU) and the lr
# milestones (x0.1 at epochs 90 and 120) are M_b's, i.e. the paper's
# (Section 4.2); the 240 epochs of M_a are the paper's too.
#
# The twin directory is made once with
#   python tools/dataset_converters/coco_to_night.py \
#       --ann data/coco/annotations/person_keypoints_train2017.json \
#       --img-dir data/coco/train2017 --out-img-dir data/coco/train2017_night \
#       --out-ann data/coco/annotations/person_keypoints_train2017_night.json \
#       --workers 8 --seed 0
# (--backend cyclegan_turbo reproduces the paper's CycleGAN-Turbo twin).
# No disk copy: set night_data_prefix=None and put
# dict(type='RandomLowLight', seed=0) after TopdownAffine in the pipeline,
# as the toy variant sikr_fastpose-r18_toy-night-128x96.py does.
_base_ = ['./sikr_fastpose-r50_1xb76-120e_coco-256x192.py']

train_cfg = dict(max_epochs=240)  # paper: M_a trains for 240 epochs
param_scheduler = [
    dict(
        type='MultiStepLR',
        begin=0,
        end=240,
        milestones=[90, 120],  # paper, Section 4.2 (M_b's milestones)
        gamma=0.1,
        by_epoch=True)
]

train_dataloader = dict(
    dataset=dict(
        _delete_=True,
        type='CocoNightDataset',
        mode='both',  # paper: I_d u I_l
        night_data_prefix=dict(img='train2017_night/'),
        data_root=_base_.data_root,
        data_mode=_base_.data_mode,
        ann_file='annotations/person_keypoints_train2017.json',
        data_prefix=dict(img='train2017/'),
        pipeline=_base_.train_pipeline))
# Validation stays on COCO val2017 (day), as M_b. For night val2017, convert
# val2017 the same way and set, in val_dataloader.dataset,
#   type='CocoNightDataset', mode='night', night_data_prefix=dict(img='val2017_night/')
# (same ids and ground truth, so CocoMetric needs no change).
