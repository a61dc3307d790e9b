"""End to end: the toy SIKR config trains through tools/train.py and beats an untrained model.

The toy world is rendered into a temporary directory with the generator CLI
and the model is trained with ``tools/train.py``; the trained checkpoint and the
same model at its initial weights are both scored by ``tools/test.py --out``
(COCO AP).

Learning a held-out toy world from scratch takes far more than this test's
budget of a few hundred steps (random crops, flips and rotations included),
so here the model trains without augmentation and is scored on the images it
trained on, from their ground-truth boxes and without the flip test (neither
jittered detection crops nor mirrored people were seen in training): the
steps must fit them. That still runs every piece a user relies on (codec,
symmetric backward, decoding, the affine back to the image, real keypoint
scores, CocoMetric) and fails if any is broken; the flip test is covered by
tests/models/test_sikr_head.py.
"""
import json
import os
import os.path as osp
import subprocess
import sys

import pytest
import torch

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
TOY_CONFIG = osp.join(ROOT, 'configs/pose/sikr_fastpose-r18_toy-128x96.py')
EPOCHS = 30  # 6 iterations an epoch: 180 steps at batch 8

CHILD_CONFIG = """
_base_ = [{base!r}]
data_root = {root!r}
train_cfg = dict(max_epochs={epochs}, val_interval={epochs})
param_scheduler = [
    dict(type='LinearLR', begin=0, end=10, start_factor=0.1, by_epoch=False),
    dict(type='MultiStepLR', begin=0, end={epochs}, milestones=[{epochs} - 5],
         gamma=0.2, by_epoch=True),
]
default_hooks = dict(
    logger=dict(interval=10),
    checkpoint=dict(interval={epochs}, save_best=None, max_keep_ckpts=1))
train_pipeline = [t for t in _base_.train_pipeline
                  if t['type'] not in ('RandomFlip', 'RandomBBoxTransform')]
train_dataloader = dict(
    batch_size=8, num_workers=0, persistent_workers=False,
    dataset=dict(data_root=data_root, pipeline=train_pipeline))
model = dict(test_cfg=dict(flip_test=False))
# scored on the training images, from their ground-truth boxes
val_dataloader = dict(
    batch_size=32, num_workers=0, persistent_workers=False,
    dataset=dict(data_root=data_root,
                 ann_file='annotations/toy_train.json',
                 data_prefix=dict(img='images/train/'),
                 bbox_file=None))
test_dataloader = val_dataloader
val_evaluator = dict(ann_file=data_root + 'annotations/toy_train.json')
test_evaluator = val_evaluator
"""


def _run(*args):
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get('OMP_NUM_THREADS', '1'))
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def _test_metrics(tmp_path, cfg, ckpt, name):
    out = tmp_path / f'{name}.json'
    _run('tools/test.py', str(cfg), str(ckpt), '--out', str(out),
         '--work-dir', str(tmp_path / f'test_{name}'))
    return json.loads(out.read_text())


@pytest.mark.slow
def test_toy_sikr_training_beats_untrained_model(tmp_path):
    root = tmp_path / 'toy_coco'
    _run('tools/dataset_converters/make_toy_coco.py', '--out', str(root),
         '--num-train', '24', '--num-val', '1', '--seed', '3')
    cfg = tmp_path / 'sikr_toy_test.py'
    cfg.write_text(CHILD_CONFIG.format(base=TOY_CONFIG, root=str(root) + '/',
                                       epochs=EPOCHS))

    work = tmp_path / 'work'
    _run('tools/train.py', str(cfg), '--work-dir', str(work), '--no-validate')
    # A fresh process loads the Runner checkpoint weights-only (compat).
    trained = _test_metrics(tmp_path, cfg, work / f'epoch_{EPOCHS}.pth', 'trained')

    # The same model before any step: its initial weights, saved as a checkpoint.
    import lowlight_mm  # noqa: F401
    from mmengine.config import Config
    from mmengine.registry import init_default_scope
    from mmpose.registry import MODELS
    init_default_scope('mmpose')
    torch.manual_seed(0)
    model = MODELS.build(Config.fromfile(str(cfg)).model)
    model.init_weights()
    untrained_ckpt = tmp_path / 'untrained.pth'
    torch.save({'state_dict': model.state_dict()}, untrained_ckpt)
    untrained = _test_metrics(tmp_path, cfg, untrained_ckpt, 'untrained')

    assert untrained['coco/AP'] < 0.01, untrained
    # Seen on CPU: AP 0.14, AP .5 0.62, AR 0.22 trained; 0 untrained.
    for key, margin in (('coco/AP', 0.05), ('coco/AP .5', 0.3),
                        ('coco/AR', 0.1)):
        assert trained[key] > untrained[key] + margin, (key, trained, untrained)
