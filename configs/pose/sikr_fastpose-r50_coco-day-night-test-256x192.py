# Score one pose checkpoint on COCO val2017 and on its night twin in one run:
#   python tools/dataset_converters/coco_to_night.py \
#       --ann data/coco/annotations/person_keypoints_val2017.json \
#       --img-dir data/coco/val2017 --out-img-dir data/coco/val2017_night \
#       --out-ann data/coco/annotations/person_keypoints_val2017_night.json --seed 0
#   python tools/test.py configs/pose/sikr_fastpose-r50_coco-day-night-test-256x192.py \
#       CKPT --out metrics.json
# gives coco/AP ... and coco-night/AP ... (DomainCocoMetric per domain over a
# CocoNightDataset in mode='both': every detection box twice, day then night),
# and writes each domain's results, with per-keypoint scores, to
# work_dirs/coco_day_night/scores/{day,night}.keypoints.json for
#   python tools/analysis/score_histogram.py work_dirs/coco_day_night/scores/night.keypoints.json --out fig3.png
# The model is M_b's (sikr_fastpose-r50_1xb76-120e_coco-256x192.py); M_a has
# the same architecture, so this config scores its checkpoints too.
_base_ = ['./sikr_fastpose-r50_1xb76-120e_coco-256x192.py', '../_base_/day_night_test.py']

test_pipeline = [
    dict(t, meta_keys=_base_.pack_keys) if t['type'] == 'PackPoseInputs' else t
    for t in _base_.val_pipeline
]
test_dataloader = dict(
    dataset=dict(
        type='CocoNightDataset',
        mode='both',
        night_data_prefix=dict(img='val2017_night/'),
        pipeline=test_pipeline))
# Each domain's results file (COCO results, per-keypoint scores) goes to
# <score_prefix>{day,night}.keypoints.json; move it with
#   --cfg-options test_evaluator.0.outfile_prefix=DIR/day test_evaluator.1.outfile_prefix=DIR/night
score_prefix = 'work_dirs/coco_day_night/scores/'
test_evaluator = [
    dict(type='DomainCocoMetric', domain=d, ann_file=_base_.val_evaluator.ann_file,
         outfile_prefix=score_prefix + d) for d in ('day', 'night')
]
