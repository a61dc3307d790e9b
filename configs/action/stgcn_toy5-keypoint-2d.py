# ST-GCN on toy-world action clips (drink, jump, pick up, sit down, stand up;
# lowlight_mm/datasets/toy_actions.py), written by
#   python tools/dataset_converters/make_toy_actions.py
# mmaction2's NTU-60 ST-GCN config with a 5-class head, 48-frame clips and a
# CPU-sized schedule. It shows the action side running through the same
# tools/train.py and tools/test.py as the pose configs.
_base_ = ['mmaction::skeleton/stgcn/stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py']

custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
default_scope = 'mmaction'

ann_file = 'data/toy_actions/toy_actions_2d.pkl'
clip_len = 48
model = dict(cls_head=dict(num_classes=5))

train_pipeline = [
    dict(type='PreNormalize2D'),
    dict(type='GenSkeFeat', dataset='coco', feats=['j']),
    dict(type='UniformSampleFrames', clip_len=clip_len),
    dict(type='PoseDecode'),
    dict(type='FormatGCNInput', num_person=2),
    dict(type='PackActionInputs'),
]
val_pipeline = [
    dict(type='PreNormalize2D'),
    dict(type='GenSkeFeat', dataset='coco', feats=['j']),
    dict(type='UniformSampleFrames', clip_len=clip_len, num_clips=1, test_mode=True),
    dict(type='PoseDecode'),
    dict(type='FormatGCNInput', num_person=2),
    dict(type='PackActionInputs'),
]
train_dataloader = dict(
    batch_size=16, num_workers=0, persistent_workers=False,
    dataset=dict(times=2, dataset=dict(ann_file=ann_file, pipeline=train_pipeline,
                                       split='toy_train')))
val_dataloader = dict(
    batch_size=16, num_workers=0, persistent_workers=False,
    dataset=dict(ann_file=ann_file, pipeline=val_pipeline, split='toy_val'))
test_dataloader = val_dataloader

# The schedule is ours, not the paper's: 6 epochs over the training clips
# repeated twice (times=2), cosine lr, sized for a CPU test run on the toy world.
train_cfg = dict(max_epochs=6, val_begin=6, val_interval=6)
param_scheduler = [dict(type='CosineAnnealingLR', eta_min=0, T_max=6, by_epoch=True,
                        convert_to_iter_based=True)]
default_hooks = dict(checkpoint=dict(interval=6, max_keep_ckpts=1), logger=dict(interval=10))
env_cfg = dict(dist_cfg=dict(backend='gloo'))
randomness = dict(seed=0)
