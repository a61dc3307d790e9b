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
from lowlight_mm.utils.day_night_test import day_night_test  # noqa: E402

# Each domain's results file (COCO results, per-keypoint scores) goes to
# <score_prefix>{day,night}.keypoints.json; move it with
#   --cfg-options test_evaluator.0.outfile_prefix=DIR/day test_evaluator.1.outfile_prefix=DIR/night
score_prefix = 'work_dirs/coco_day_night/scores/'
test_pipeline, test_dataloader, test_evaluator = day_night_test(
    _base_, night_img='val2017_night/', score_prefix=score_prefix)
