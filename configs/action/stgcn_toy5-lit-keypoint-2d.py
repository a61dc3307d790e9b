# The demo's action model: ST-GCN on the poses M_b extracts from the
# well-lit toy videos (the stand-in for NTU-60; it never sees a dark frame),
# tested on other clips with KeypointScoreFilter before GenSkeFeat, as the
# ARID-5 config (stgcn_ntu60-xsub-keypoint-2d_arid5.py) does, so that
# tools/analysis/threshold_sweep.py can set its threshold. The five classes
# are in ARID-5 order (drink, jump, pickup, sit down, stand up), so no class
# subset is needed. Annotation files come from
#   python tools/dataset_converters/make_toy_videos.py --out data/toy_videos
#   python tools/dataset_converters/extract_poses.py data/toy_videos/lit_train/videos \
#       --boxes data/toy_videos/lit_train/boxes.json --labels data/toy_videos/lit_train/labels.json \
#       --pose-config ... --pose-checkpoint ... --split-name lit_train --out lit_train_mb.pkl
_base_ = ['./stgcn_toy5-keypoint-2d.py']

train_ann = 'data/toy_videos/poses/lit_train_M_b.pkl'
test_ann = 'data/toy_videos/poses/lit_val_M_b.pkl'
clip_len = 24
train_pipeline = [
    dict(type='PreNormalize2D'),
    dict(type='GenSkeFeat', dataset='coco', feats=['j']),
    dict(type='UniformSampleFrames', clip_len=clip_len),
    dict(type='PoseDecode'),
    dict(type='FormatGCNInput', num_person=2),
    dict(type='PackActionInputs'),
]
test_pipeline = [
    dict(type='PreNormalize2D'),
    # threshold 0: nothing dropped; the sweep overrides it per method.
    dict(type='KeypointScoreFilter', threshold=0.0),
    dict(type='GenSkeFeat', dataset='coco', feats=['j']),
    dict(type='UniformSampleFrames', clip_len=clip_len, num_clips=1, test_mode=True),
    dict(type='PoseDecode'),
    dict(type='FormatGCNInput', num_person=2),
    # The clip id in every prediction, for compare_pipelines.py.
    dict(type='PackActionInputs', meta_keys=('frame_dir', 'img_shape', 'keypoint_threshold')),
]
train_dataloader = dict(
    dataset=dict(times=4, dataset=dict(ann_file=train_ann, split='lit_train',
                                       pipeline=train_pipeline)))
val_dataloader = dict(dataset=dict(ann_file=test_ann, split='lit_val', pipeline=test_pipeline))
test_dataloader = val_dataloader

# mmaction2's STGCN at a quarter width (base 16 channels, not 64) and 6 of
# its 10 stages, widening and striding at stages 3 and 5 as the full one does
# at 5 and 8: the toy world's five actions on 24 frames need no more, and it
# trains in about 30 s on one core (the full one took 224 s for 8 epochs).
model = dict(
    backbone=dict(base_channels=16, num_stages=6, inflate_stages=[3, 5], down_stages=[3, 5]),
    cls_head=dict(in_channels=64))

train_cfg = dict(max_epochs=8, val_begin=8, val_interval=8)
param_scheduler = [dict(type='CosineAnnealingLR', eta_min=0, T_max=8, by_epoch=True,
                        convert_to_iter_based=True)]
default_hooks = dict(checkpoint=dict(interval=8, max_keep_ckpts=1))
