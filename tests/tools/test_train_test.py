"""tools/train.py and tools/test.py end to end on the toy world."""
import copy
import json
import os
import os.path as osp
import re
import subprocess
import sys

import pytest
import torch

from helpers import HALF_WIDTH, ROOT, half_width_options, load_tool, toy_cfg_options
from lowlight_mm.utils.cli import EXIT_BAD_INPUT, CLIError

CONFIG = osp.join(ROOT, 'configs/pose/td-hm_res18_toy-128x96.py')


def _untrained_checkpoint(path, options=None):
    from mmengine.config import Config
    from mmpose.apis import init_model
    cfg = Config.fromfile(CONFIG)
    cfg.merge_from_dict(options or {})
    torch.manual_seed(0)
    model = init_model(cfg, checkpoint=None, device='cpu')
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


def test_two_runs_in_one_process_log_into_their_own_work_dirs(toy_world, tmp_path,
                                                               monkeypatch):
    """mmengine hands a second Runner the logger, message hub and visualizer made under
    the same name, save_dir and log file and all. mmpose fixes the visualizer's name, so
    run 2's config and scalars went into run 1's work dir; the rest is named by config
    and second, so its log did too within one second, pinned here by the runner's clock
    (compat.own_run_names)."""
    import glob
    import time
    import types
    import mmengine.runner.runner as mm_runner
    second = time.time()
    monkeypatch.setattr(mm_runner, 'time', types.SimpleNamespace(
        time=lambda: second, strftime=time.strftime, localtime=time.localtime))
    train = load_tool('train.py')
    opts = toy_cfg_options(toy_world) + ['train_cfg.max_epochs=1', 'train_dataloader.batch_size=8',
                                         'train_dataloader.dataset.indices=8']
    works = [tmp_path / 'one', tmp_path / 'two']
    for work in works:
        assert train.main([CONFIG, '--work-dir', str(work), '--no-validate',
                           '--cfg-options'] + opts) == 0
    for work in works:
        logged = glob.glob(str(work / '*' / 'vis_data' / 'config.py'))
        assert len(logged) == 1, (work, logged)
        assert glob.glob(str(work / '*' / 'vis_data' / 'scalars.json'))
        logs = glob.glob(str(work / '*' / '*.log'))
        assert len(logs) == 1 and 'Saving checkpoint at 1 epochs' in open(logs[0]).read()


@pytest.mark.slow
def test_train_then_test_beats_untrained(toy_world, tmp_path):
    train, test = load_tool('train.py'), load_tool('test.py')
    opts = toy_cfg_options(toy_world) + half_width_options()
    work = tmp_path / 'work'
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate',
                       '--cfg-options'] + opts) == 0
    ckpt = work / 'epoch_12.pth'
    assert ckpt.is_file()

    trained, untrained = tmp_path / 'trained.json', tmp_path / 'untrained.json'
    dump = tmp_path / 'preds.pkl'
    assert test.main([CONFIG, str(ckpt), '--work-dir', str(work), '--out', str(trained),
                      '--dump', str(dump), '--cfg-options'] + opts) == 0
    _untrained_checkpoint(tmp_path / 'init.pth', HALF_WIDTH)
    assert test.main([CONFIG, str(tmp_path / 'init.pth'), '--work-dir', str(work),
                      '--out', str(untrained), '--cfg-options'] + opts) == 0
    m, m0 = json.load(open(trained)), json.load(open(untrained))
    # 300 CPU iterations from scratch at half width: AP 0.064, AP@.5 0.29
    # (full width: ~0.08, ~0.3); untrained 0.
    assert m['coco/AP'] > m0['coco/AP'] + 0.04, (m, m0)
    assert m['coco/AP .5'] > m0['coco/AP .5'] + 0.15, (m, m0)
    import pickle
    preds = pickle.load(open(dump, 'rb'))
    assert len(preds) > 0 and preds[0]['pred_instances']['keypoints'].shape[-2:] == (17, 2)


def _expected_lr(it, iters_per_epoch, base, warmup_end, start_factor, milestones, gamma):
    """The toy schedule's lr at 1-based iteration ``it``, in closed form.

    LinearLR over iterations [0, warmup_end): factor start + (1 - start) * i / (end - 1),
    then 1; MultiStepLR per epoch: gamma ** (milestones passed). mmengine logs the
    lr an iteration runs with, i.e. after ``it - 1`` iteration steps.
    """
    i = it - 1
    epoch = i // iters_per_epoch
    linear = start_factor + (1 - start_factor) * min(i, warmup_end - 1) / (warmup_end - 1)
    return base * linear * gamma ** sum(epoch >= m for m in milestones)


def _logged_lrs(run_dir):
    """(epoch, iteration in epoch, lr) of every train line of a run's text log.

    (The scalars file is no witness here: mmengine's visualizer is a process-wide
    instance, so a second run in one process writes into the first run's folder.)
    """
    log, = run_dir.glob('*.log')
    pattern = re.compile(r'Epoch\(train\)\s*\[(\d+)\]\[\s*(\d+)/\d+\].*?(?<!base_)lr: (\S+)')
    return [(int(m[1]), int(m[2]), float(m[3])) for m in pattern.finditer(log.read_text())]


def test_resume_continues_iterations_optimizer_and_schedule(toy_world, tmp_path, monkeypatch):
    """--resume restores the iteration count, the optimizer state and the lr schedule.

    A run of 2 epochs (2 iterations each) is resumed to 4. The optimizer state
    and weights the resumed runner holds are compared with the checkpoint's, and
    every lr it logs with the schedule's closed form: a weights-only load would
    restart at iteration 1 with the warm-up lr 2e-5.
    """
    from mmengine.runner import Runner
    train = load_tool('train.py')
    base, warmup_end, start, milestones, gamma = 2e-3, 6, 0.01, [3], 0.2
    opts = toy_cfg_options(toy_world) + [
        'train_dataloader.batch_size=8', 'train_dataloader.dataset.indices=16',
        'default_hooks.logger.interval=1', 'default_hooks.checkpoint.interval=2',
        f'optim_wrapper.optimizer.lr={base}', f'param_scheduler.0.end={warmup_end}',
        f'param_scheduler.0.start_factor={start}',
        f'param_scheduler.1.milestones={milestones}', 'param_scheduler.1.end=4',
        f'param_scheduler.1.gamma={gamma}']
    work = tmp_path / 'work'
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate', '--cfg-options',
                       'train_cfg.max_epochs=2'] + opts) == 0
    ckpt_path = work / 'epoch_2.pth'
    ckpt = torch.load(ckpt_path, map_location='cpu', weights_only=False)
    first_runs = {p.name for p in work.iterdir() if p.is_dir()}

    resumed = {}
    original = Runner.load_or_resume

    def spy(runner):
        original(runner)
        resumed.update(
            iter=runner.iter, epoch=runner.epoch,
            optimizer=copy.deepcopy(runner.optim_wrapper.state_dict()),
            weights={k: v.detach().clone() for k, v in runner.model.state_dict().items()},
            schedulers=[s.state_dict() for s in runner.param_schedulers])

    monkeypatch.setattr(Runner, 'load_or_resume', spy)
    assert train.main([CONFIG, '--work-dir', str(work), '--no-validate', '--resume',
                       str(ckpt_path), '--cfg-options', 'train_cfg.max_epochs=4'] + opts) == 0
    assert (work / 'epoch_4.pth').is_file()

    assert (resumed['iter'], resumed['epoch']) == (4, 2)
    assert (ckpt['meta']['iter'], ckpt['meta']['epoch']) == (4, 2)
    # The Adam moments and step counts are the checkpoint's, tensor for tensor.
    saved = ckpt['optimizer']['state']
    assert saved and resumed['optimizer']['state'].keys() == saved.keys()
    for key, state in saved.items():
        for name, value in state.items():
            torch.testing.assert_close(resumed['optimizer']['state'][key][name], value,
                                       rtol=0, atol=0)
    assert resumed['optimizer']['param_groups'] == ckpt['optimizer']['param_groups']
    for name, value in ckpt['state_dict'].items():
        torch.testing.assert_close(resumed['weights'][name], value, rtol=0, atol=0)
    assert resumed['schedulers'] == ckpt['param_schedulers']

    # The resumed run logs iterations 5..8 with the lr the schedule gives them.
    run_dir, = [p for p in work.iterdir() if p.is_dir() and p.name not in first_runs]
    logged = _logged_lrs(run_dir)
    assert [(e, i) for e, i, _ in logged] == [(3, 1), (3, 2), (4, 1), (4, 2)]
    iters = [(e - 1) * 2 + i for e, i, _ in logged]
    expected = [_expected_lr(it, 2, base, warmup_end, start, milestones, gamma) for it in iters]
    # 2e-3 * (0.01 + 0.99 * 4/5), then 2e-3, then 2e-3 * 0.2 twice.
    assert expected == pytest.approx([1.604e-3, 2e-3, 4e-4, 4e-4])
    assert [lr for _, _, lr in logged] == pytest.approx(expected, rel=1e-3)  # log: 5 digits
    # and the first run's iterations 1..4 follow the same law from its start.
    first, = [work / name for name in first_runs]
    head = _logged_lrs(first)
    assert [(e, i) for e, i, _ in head] == [(1, 1), (1, 2), (2, 1), (2, 2)]
    assert [lr for _, _, lr in head] == pytest.approx(
        [_expected_lr((e - 1) * 2 + i, 2, base, warmup_end, start, milestones, gamma)
         for e, i, _ in head], rel=1e-3)


@pytest.mark.slow
def test_dist_train_two_processes_on_cpu(toy_world, tmp_path):
    work = tmp_path / 'dist'
    # TMPDIR: torchrun's agent leaves its torchelastic_* log dir in the temp dir
    env = dict(os.environ, PYTHON=sys.executable, PORT='29517', OMP_NUM_THREADS='1',
               TMPDIR=str(tmp_path))
    # Half width: the subject is how two ranks split the data, not the model.
    opts = toy_cfg_options(toy_world) + half_width_options() + [
        'train_cfg.max_epochs=1', 'train_dataloader.batch_size=16']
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
