"""tools/train.py and tools/test.py end to end on the toy world."""
import json
import os
import os.path as osp
import subprocess
import sys

import pytest
import torch

from helpers import ROOT, load_tool, toy_cfg_options
from lowlight_mm.utils.cli import EXIT_BAD_INPUT, CLIError

CONFIG = osp.join(ROOT, 'configs/pose/td-hm_res18_toy-128x96.py')


def _untrained_checkpoint(path):
    from mmengine.config import Config
    from mmpose.apis import init_model
    torch.manual_seed(0)
    model = init_model(Config.fromfile(CONFIG), checkpoint=None, device='cpu')
    torch.save({'state_dict': model.state_dict(), 'meta': {}}, path)


def test_train_rejects_a_missing_config(tmp_path, capsys):
    train = load_tool('train.py')
    assert train.main([str(tmp_path / 'nope.py')]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err == f'train: error: {tmp_path / "nope.py"}: config file not found'


def test_test_rejects_a_missing_checkpoint(tmp_path, capsys):
    test = load_tool('test.py')
    assert test.main([CONFIG, str(tmp_path / 'nope.pth')]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err == f'test: error: {tmp_path / "nope.pth"}: checkpoint file not found'


def test_amp_flag_picks_the_mixed_precision_this_machine_has():
    from mmengine.config import Config
    train = load_tool('train.py')
    cfg = Config(dict(optim_wrapper=dict(type='OptimWrapper', optimizer=dict(type='Adam'))))
    train.apply_amp(cfg)
    if torch.cuda.is_available():
        assert cfg.optim_wrapper.type == 'AmpOptimWrapper'
    else:
        assert cfg.optim_wrapper.type == 'BF16OptimWrapper'
        assert cfg.optim_wrapper.fp32_modules == ['*final_layer']
    kept = Config(dict(optim_wrapper=dict(type='BF16OptimWrapper', optimizer={})))
    train.apply_amp(kept)
    assert kept.optim_wrapper.type == 'BF16OptimWrapper'
    other = Config(dict(optim_wrapper=dict(type='MyWrapper', optimizer={})))
    with pytest.raises(CLIError, match="does not support the optimizer wrapper 'MyWrapper'"):
        train.apply_amp(other)


def test_amp_trains_a_heatmap_head_without_cuda(toy_world, tmp_path, monkeypatch):
    """--amp on a plain fp32 config where CUDA is absent (made so on a GPU
    machine too): bf16 autocast, and HeatmapHead's numpy accuracy still gets
    fp32 (the final_layer pattern)."""
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: False)
    train = load_tool('train.py')
    work = tmp_path / 'amp'
    opts = toy_cfg_options(toy_world) + [
        'optim_wrapper.type=OptimWrapper', 'optim_wrapper.fp32_modules=None',
        'train_cfg.max_epochs=1', 'train_dataloader.batch_size=8',
        'train_dataloader.dataset.indices=16']
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate', '--amp',
                       '--cfg-options'] + opts) == 0
    assert (work / 'epoch_1.pth').is_file()


@pytest.mark.slow
def test_train_then_test_beats_untrained(toy_world, tmp_path):
    train, test = load_tool('train.py'), load_tool('test.py')
    opts = toy_cfg_options(toy_world)
    work = tmp_path / 'work'
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate',
                       '--cfg-options'] + opts) == 0
    ckpt = work / 'epoch_12.pth'
    assert ckpt.is_file()

    trained, untrained = tmp_path / 'trained.json', tmp_path / 'untrained.json'
    dump = tmp_path / 'preds.pkl'
    assert test.main([CONFIG, str(ckpt), '--work-dir', str(work), '--out', str(trained),
                      '--dump', str(dump), '--cfg-options'] + opts) == 0
    _untrained_checkpoint(tmp_path / 'init.pth')
    assert test.main([CONFIG, str(tmp_path / 'init.pth'), '--work-dir', str(work),
                      '--out', str(untrained), '--cfg-options'] + opts) == 0
    m, m0 = json.load(open(trained)), json.load(open(untrained))
    # 300 CPU iterations from scratch: AP ~0.08, AP@.5 ~0.3; untrained ~0.
    assert m['coco/AP'] > m0['coco/AP'] + 0.04, (m, m0)
    assert m['coco/AP .5'] > m0['coco/AP .5'] + 0.15, (m, m0)
    import pickle
    preds = pickle.load(open(dump, 'rb'))
    assert len(preds) > 0 and preds[0]['pred_instances']['keypoints'].shape[-2:] == (17, 2)

    # --resume continues from the saved state (weights-only load through compat).
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate', '--resume',
                       str(ckpt), '--cfg-options', 'train_cfg.max_epochs=13'] + opts) == 0
    assert (work / 'epoch_13.pth').is_file()


@pytest.mark.slow
def test_dist_train_two_processes_on_cpu(toy_world, tmp_path):
    work = tmp_path / 'dist'
    env = dict(os.environ, PYTHON=sys.executable, PORT='29517', OMP_NUM_THREADS='1')
    opts = toy_cfg_options(toy_world) + ['train_cfg.max_epochs=1',
                                        'train_dataloader.batch_size=16']
    res = subprocess.run(
        ['bash', osp.join(ROOT, 'tools/dist_train.sh'), CONFIG, '2', '--work-dir',
         str(work), '--no-validate', '--cfg-options'] + opts,
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert (work / 'epoch_1.pth').is_file()
    logs = [osp.join(dp, f) for dp, _, fs in os.walk(work) for f in fs if f.endswith('.log')]
    text = open(logs[0]).read()
    assert 'Distributed training: True' in text
    # Two ranks split the data: each runs ceil(people / 2 / 16) iterations.
    people = len(json.load(open(toy_world / 'annotations' / 'toy_train.json'))['annotations'])
    iters = -(-(-(-people // 2)) // 16)
    assert f'[1][{iters}/{iters}]' in text, text[-2000:]
