# ST-GCN trained on NTU-60 (xsub, 2D COCO keypoints) tested on ARID-5 without
# retraining, as in the paper: the 60-way head is cut down to the five classes
# ARID shares with NTU-60, and keypoints scoring below the threshold T are
# dropped before the features are built.
#
#   python tools/test.py configs/action/stgcn_ntu60-xsub-keypoint-2d_arid5.py \
#       stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d_20221129-484a394a.pth \
#       --cfg-options test_dataloader.dataset.ann_file=data/skeleton/arid5_ma.pkl \
#           test_dataloader.dataset.pipeline.1.threshold=0.507 \
#       --out metrics.json --dump preds.pkl
#
# T = 0.507 is the paper's Otsu threshold for M_a; the default 0 keeps every
# keypoint (no filter). A thresholds JSON from fit_threshold.py:
#   test_dataloader.dataset.pipeline.1.threshold.file=thresholds.json
#   test_dataloader.dataset.pipeline.1.threshold.method=otsu
_base_ = ['mmaction::skeleton/stgcn/stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d.py']

custom_imports = dict(imports=['lowlight_mm'], allow_failed_imports=False)
default_scope = 'mmaction'

# The published checkpoint of the base config (mmaction2's
# configs/skeleton/stgcn/metafile.yml: top-1 88.95 on NTU-60 xsub 2D).
load_from = ('https://download.openmmlab.com/mmaction/v1.0/skeleton/stgcn/'
             'stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d/'
             'stgcn_8xb16-joint-u100-80e_ntu60-xsub-keypoint-2d_20221129-484a394a.pth')

# ARID-5 in label order, and the NTU-60 class of each (0-based): drink water,
# jump up, pickup, sitting down, standing up (lowlight_mm/datasets/arid.py).
arid5_classes = ('drink', 'jump', 'pickup', 'sit down', 'stand up')
arid5_ntu60 = (0, 26, 5, 7, 8)
model = dict(cls_head=dict(type='ClassSubsetGCNHead', class_subset=arid5_ntu60))

# Written by tools/dataset_converters/arid_to_mmaction.py (--holdout train1):
# split test1 is ARID v1.0 split 1's test list, val1 the hold-out of train1.
ann_file = 'data/skeleton/arid5.pkl'
# mmaction2's test_pipeline, plus KeypointScoreFilter before GenSkeFeat (it
# needs keypoint and keypoint_score apart) and the clip id in each prediction
# (PackActionInputs.meta_keys), so that --dump can be compared clip by clip.
test_pipeline = [
    dict(type='PreNormalize2D'),
    dict(type='KeypointScoreFilter', threshold=0.0),
    dict(type='GenSkeFeat', dataset='coco', feats=['j']),
    dict(type='UniformSampleFrames', clip_len=100, num_clips=10, test_mode=True),
    dict(type='PoseDecode'),
    dict(type='FormatGCNInput', num_person=2),
    dict(type='PackActionInputs',
         meta_keys=('frame_dir', 'img_shape', 'keypoint_threshold', 'num_dropped_keypoints')),
]
metainfo = dict(classes=arid5_classes)
val_dataloader = dict(dataset=dict(ann_file=ann_file, split='val1', metainfo=metainfo,
                                   pipeline=test_pipeline))
test_dataloader = dict(dataset=dict(ann_file=ann_file, split='test1', metainfo=metainfo,
                                    pipeline=test_pipeline))
val_evaluator = [dict(type='PerClassAccMetric')]
test_evaluator = val_evaluator
# The confusion matrix as a PNG in the work dir (confusion_test.png).
custom_hooks = [dict(type='ConfusionFigureHook')]
