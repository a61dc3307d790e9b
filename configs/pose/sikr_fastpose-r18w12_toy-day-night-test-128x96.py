# The toy counterpart of sikr_fastpose-r50_coco-day-night-test-256x192.py:
# one checkpoint of the demo's M_b or M_a scored on the toy val split and on
# its night twin in one tools/test.py run (coco/AP and coco-night/AP), with
# each domain's keypoint scores in work_dirs/toy_day_night/scores/{day,night}.keypoints.json.
#   python tools/dataset_converters/make_toy_coco.py --out data/toy_coco
#   python tools/dataset_converters/coco_to_night.py \
#       --ann data/toy_coco/annotations/toy_val.json --img-dir data/toy_coco/images/val \
#       --out-img-dir data/toy_coco/images/val_night \
#       --out-ann data/toy_coco/annotations/toy_val_night.json --seed 0
#   python tools/test.py configs/pose/sikr_fastpose-r18w12_toy-day-night-test-128x96.py CKPT
_base_ = ['./sikr_fastpose-r18w12_toy-online-128x96.py', '../_base_/day_night_test.py']
from lowlight_mm.utils.day_night_test import day_night_test  # noqa: E402

# Each domain's results file (COCO results, per-keypoint scores) goes to
# <score_prefix>{day,night}.keypoints.json; move it with
#   --cfg-options test_evaluator.0.outfile_prefix=DIR/day test_evaluator.1.outfile_prefix=DIR/night
score_prefix = 'work_dirs/toy_day_night/scores/'
test_pipeline, test_dataloader, test_evaluator = day_night_test(
    _base_, night_img='images/val_night/', score_prefix=score_prefix)
