"""End to end: the toy SIKR config trains through tools/train.py and beats an untrained model.

The toy world is rendered into a temporary directory with the generator CLI
and the model is trained with ``tools/train.py``; the trained checkpoint and the
same model at its initial weights are both run by ``tools/test.py --dump``.

It is scored on **held-out images** (the toy world's val split, never
trained on), from their ground-truth boxes and without the flip test: the
fraction of visible keypoints within 0.1 of the box size of the truth
(PCK@0.1), computed here from the dumped predictions and the annotation file.
The trained model must beat the untrained one by a wide margin and also the
training set's mean pose put in each box, the prior a model that ignores the
image would learn. That runs every piece a user relies on (codec, symmetric
backward, decoding, the affine back to the image) on unseen images and fails
if any is broken.

The budget is 180 steps at batch 8 from scratch, without augmentation, at
half the config's width (a quarter of its compute; it learns as well here). They
are spread over many images (180 training images, 4 epochs): on 24 images for
30 epochs the model fits them but stays at the mean pose's level on new
ones. The flip test is covered by tests/models/test_sikr_head.py.
"""
import json
import os
import os.path as osp
import pickle
import subprocess
import sys

import numpy as np
import pytest
import torch

ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
TOY_CONFIG = osp.join(ROOT, 'configs/pose/sikr_fastpose-r18_toy-128x96.py')
EPOCHS = 4  # about 46 iterations an epoch: 180 steps at batch 8
NUM_TRAIN, NUM_VAL = 180, 48

CHILD_CONFIG = """
_base_ = [{base!r}]
data_root = {root!r}
train_cfg = dict(max_epochs={epochs}, val_interval={epochs})
param_scheduler = [
    dict(type='LinearLR', begin=0, end=10, start_factor=0.1, by_epoch=False),
    dict(type='MultiStepLR', begin=0, end={epochs}, milestones=[{epochs} - 1],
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
# half the config's width (32 base channels): a quarter of the compute
model = dict(backbone=dict(base_channels=32),
             neck=dict(in_channels=256, duc_channels=(256, 256)),
             head=dict(in_channels=64), test_cfg=dict(flip_test=False))
# scored on the held-out images, from their ground-truth boxes
val_dataloader = dict(
    batch_size=32, num_workers=0, persistent_workers=False,
    dataset=dict(data_root=data_root,
                 ann_file='annotations/toy_val.json',
                 data_prefix=dict(img='images/val/'),
                 bbox_file=None))
test_dataloader = val_dataloader
val_evaluator = dict(ann_file=data_root + 'annotations/toy_val.json')
test_evaluator = val_evaluator
"""


def _run(*args):
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get('OMP_NUM_THREADS', '1'))
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def _test(tmp_path, cfg, ckpt, name, *options):
    out, dump = tmp_path / f'{name}.json', tmp_path / f'{name}.pkl'
    _run('tools/test.py', str(cfg), str(ckpt), '--out', str(out), '--dump', str(dump),
         '--work-dir', str(tmp_path / f'test_{name}'), *options)
    return json.loads(out.read_text()), pickle.load(open(dump, 'rb'))


def _boxed(truth_ann):
    """(17, 2) keypoints of an annotation in box units, and the (17,) visibility."""
    k = np.asarray(truth_ann['keypoints'], float).reshape(17, 3)
    x, y, w, h = truth_ann['bbox']
    return (k[:, :2] - [x, y]) / [w, h], k[:, 2] > 0


def pck(preds, ann_file, mean_pose=None, alpha=0.1):
    """Fraction of visible keypoints within ``alpha * max(box w, h)`` of the truth.

    Args:
        preds (list[dict]): dumped predictions, one per instance (ground-truth
            boxes), each with the annotation ``id`` and
            ``pred_instances.keypoints`` (1, 17, 2).
        ann_file (str): the COCO annotation file.
        mean_pose (np.ndarray, optional): (17, 2) keypoints in box units; if
            given, it is scored in place of the predictions (in each box).
    """
    anns = {a['id']: a for a in json.load(open(ann_file))['annotations']}
    assert sorted(p['id'] for p in preds) == sorted(anns)  # every instance, once
    hits = []
    for p in preds:
        a = anns[p['id']]
        truth, vis = _boxed(a)
        x, y, w, h = a['bbox']
        kp = np.asarray(p['pred_instances']['keypoints'])[0]
        if mean_pose is not None:
            kp = mean_pose * [w, h] + [x, y]
        dist = np.linalg.norm(kp - (truth * [w, h] + [x, y]), axis=1) / max(w, h)
        hits.extend((dist[vis] < alpha).tolist())
    return float(np.mean(hits))


@pytest.mark.slow
def test_toy_sikr_training_beats_untrained_model(tmp_path):
    root = tmp_path / 'toy_coco'
    _run('tools/dataset_converters/make_toy_coco.py', '--out', str(root),
         '--num-train', str(NUM_TRAIN), '--num-val', str(NUM_VAL), '--seed', '3')
    cfg = tmp_path / 'sikr_toy_test.py'
    cfg.write_text(CHILD_CONFIG.format(base=TOY_CONFIG, root=str(root) + '/',
                                       epochs=EPOCHS))
    val_json = str(root / 'annotations' / 'toy_val.json')
    train_json = str(root / 'annotations' / 'toy_train.json')
    train_ids = {im['file_name'] for im in json.load(open(train_json))['images']}
    val_ids = {im['file_name'] for im in json.load(open(val_json))['images']}
    assert len(val_ids) == NUM_VAL and not train_ids & val_ids  # truly held out

    work = tmp_path / 'work'
    _run('tools/train.py', str(cfg), '--work-dir', str(work), '--no-validate')
    ckpt = work / f'epoch_{EPOCHS}.pth'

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

    # A fresh process loads the Runner checkpoint weights-only (compat).
    _, trained_preds = _test(tmp_path, cfg, ckpt, 'trained')
    _, untrained_preds = _test(tmp_path, cfg, untrained_ckpt, 'untrained')
    mean_pose = np.mean([_boxed(a)[0] for a in json.load(open(train_json))['annotations']], 0)
    held_out = dict(trained=pck(trained_preds, val_json),
                    untrained=pck(untrained_preds, val_json),
                    mean_pose=pck(trained_preds, val_json, mean_pose=mean_pose))
    # Seen on CPU (90 held-out people), at half width: 0.46 trained, 0.37 mean
    # pose, 0.07 untrained (0.43 / 0.37 / 0.07 at the config's full width).
    assert held_out['untrained'] < 0.15, held_out
    assert held_out['trained'] > held_out['untrained'] + 0.2, held_out
    assert held_out['trained'] > held_out['mean_pose'], held_out
