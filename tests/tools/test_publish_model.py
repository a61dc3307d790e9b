"""tools/model_converters/publish_model.py, and the hash check through tools/test.py and tools/train.py."""
import hashlib
import os.path as osp

import pytest
import torch

from helpers import ROOT, load_tool, toy_cfg_options

POSE_CFG = osp.join(ROOT, 'configs/pose/td-hm_res18_toy-128x96.py')
ACTION_CFG = osp.join(ROOT, 'configs/action/stgcn_toy5-keypoint-2d.py')


def _training_checkpoint(model, path, seed):
    """A checkpoint as the Runner writes one: weights, meta, optimizer state,
    message hub (HistoryBuffers) and scheduler state."""
    from mmengine.logging import MessageHub
    from mmengine.runner.checkpoint import save_checkpoint, weights_to_cpu
    torch.manual_seed(seed)
    for p in model.parameters():  # far from any init: a load that silently failed shows
        p.data.normal_(0, 0.05)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sum(p.sum() for p in model.parameters()).backward()
    opt.step()  # fills exp_avg / exp_avg_sq: a state as large as the weights
    opt.zero_grad()
    hub = MessageHub.get_instance(f'publish-test-{seed}')
    hub.update_scalar('train/loss', 0.5)
    sched = torch.optim.lr_scheduler.StepLR(opt, 1)
    save_checkpoint(dict(meta=dict(epoch=1, iter=10, seed=seed),
                         state_dict=weights_to_cpu(model.state_dict()),
                         optimizer=opt.state_dict(), message_hub=hub.state_dict(),
                         param_schedulers=[sched.state_dict()]), str(path))


def _publish(tmp_path, src, capsys):
    pub = load_tool('model_converters/publish_model.py')
    assert pub.main([str(src), str(tmp_path / 'pub' / 'model')]) == 0
    out = dict(ln.split(None, 1) for ln in capsys.readouterr().out.splitlines())
    path = out['path']
    assert out['sha256'] == hashlib.sha256(open(path, 'rb').read()).hexdigest()
    assert osp.basename(path).endswith(f'-{out["sha256"][:8]}.pth')
    assert sorted(out['dropped'].split(', ')) == ['message_hub', 'optimizer', 'param_schedulers']
    before, after = (float(x.split()[0]) for x in out['size'].split('->'))
    assert after < 0.6 * before  # Adam's two moments were two thirds of the file
    return path


def _pose_outputs(model, seed=1):
    torch.manual_seed(seed)
    x = torch.rand(2, 3, 128, 96)
    with torch.no_grad():
        return model(x, None, mode='tensor')


def test_published_pose_model_loads_with_init_model_and_gives_the_same_heatmaps(
        tmp_path, capsys):
    from mmpose.apis import init_model
    src_model = init_model(POSE_CFG, None, device='cpu').eval()
    _training_checkpoint(src_model, tmp_path / 'epoch_1.pth', seed=3)
    published = _publish(tmp_path, tmp_path / 'epoch_1.pth', capsys)

    ref = _pose_outputs(src_model)
    original = init_model(POSE_CFG, str(tmp_path / 'epoch_1.pth'), device='cpu')  # no suffix
    again = init_model(POSE_CFG, published, device='cpu')
    assert torch.equal(_pose_outputs(original), ref)
    assert torch.equal(_pose_outputs(again), ref)
    assert not torch.allclose(_pose_outputs(init_model(POSE_CFG, None, device='cpu')), ref)


def test_published_action_model_loads_with_init_recognizer_and_gives_the_same_scores(
        tmp_path, capsys):
    from mmaction.apis import init_recognizer
    src_model = init_recognizer(ACTION_CFG, None, device='cpu').eval()
    _training_checkpoint(src_model, tmp_path / 'epoch_1.pth', seed=4)
    published = _publish(tmp_path, tmp_path / 'epoch_1.pth', capsys)

    torch.manual_seed(0)
    x = torch.rand(2, 1, 2, 48, 17, 3)  # N, clips, persons, T, V, C (x, y, score)

    def scores(m):
        with torch.no_grad():
            return m(x, mode='tensor', stage='head')  # class scores

    ref = scores(src_model)
    assert ref.shape[-1] == 5
    assert torch.equal(scores(init_recognizer(ACTION_CFG, published, device='cpu')), ref)
    assert not torch.allclose(scores(init_recognizer(ACTION_CFG, None, device='cpu')), ref)


def test_publish_model_rejects_a_non_checkpoint_with_one_line(tmp_path, capsys):
    bad = tmp_path / 'notes.pth'
    bad.write_text('hello')
    pub = load_tool('model_converters/publish_model.py')
    assert pub.main([str(bad), str(tmp_path / 'x')]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and 'not a loadable' in err


@pytest.fixture
def tampered(tmp_path, capsys):
    """A published toy pose checkpoint with one byte flipped."""
    from mmpose.apis import init_model
    _training_checkpoint(init_model(POSE_CFG, None, device='cpu'), tmp_path / 'e.pth', seed=5)
    path = _publish(tmp_path, tmp_path / 'e.pth', capsys)
    data = bytearray(open(path, 'rb').read())
    data[len(data) // 2] ^= 0x01
    open(path, 'wb').write(bytes(data))
    return path


def _assert_refused(code, err, path):
    lines = err.strip().splitlines()
    assert code == 2, err[-2000:]
    line = lines[-1]
    prefix = osp.basename(path)[-12:-4]
    assert osp.basename(path) in line and f'promises {prefix}' in line
    assert 'sha256 starts with' in line and 'refusing to load it' in line


def test_tools_test_refuses_a_tampered_checkpoint(tampered, toy_world, tmp_path, capsys):
    test = load_tool('test.py')
    code = test.main([POSE_CFG, tampered, '--work-dir', str(tmp_path / 'w'),
                      '--out', str(tmp_path / 'm.json'), '--cfg-options']
                     + toy_cfg_options(toy_world))
    _assert_refused(code, capsys.readouterr().err, tampered)
    assert not (tmp_path / 'm.json').exists()


@pytest.mark.parametrize('how', ['resume', 'load_from'])
def test_tools_train_refuses_a_tampered_checkpoint(how, tampered, toy_world, tmp_path, capsys):
    train = load_tool('train.py')
    extra = ['--resume', tampered] if how == 'resume' else []
    opts = toy_cfg_options(toy_world) + (
        [f'load_from={tampered}'] if how == 'load_from' else [])
    code = train.main([POSE_CFG, '--work-dir', str(tmp_path / 'w'), '--no-validate', *extra,
                       '--cfg-options', 'train_cfg.max_epochs=1', *opts])
    _assert_refused(code, capsys.readouterr().err, tampered)
    assert not (tmp_path / 'w' / 'epoch_1.pth').exists()


def test_publish_model_in_a_fresh_process(tmp_path):
    """As a user runs it: nothing imported mmengine before the weights-only load of a
    checkpoint whose message hub holds HistoryBuffers."""
    import subprocess
    import sys
    from mmengine.logging import MessageHub
    hub = MessageHub.get_instance('publish-fresh')
    hub.update_scalar('train/loss', 0.25)
    torch.save({'meta': {'epoch': 1}, 'state_dict': {'w': torch.ones(3)},
                'message_hub': hub.state_dict()}, tmp_path / 'e.pth')
    env = dict(__import__('os').environ, PYTHONPATH=ROOT)
    res = subprocess.run([sys.executable, osp.join(ROOT, 'tools/model_converters/publish_model.py'),
                          str(tmp_path / 'e.pth'), str(tmp_path / 'p')],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert 'dropped  message_hub' in res.stdout


def test_publish_model_classes_go_into_the_dataset_meta(tmp_path, capsys):
    # ActionModel and video_actions.py read meta['dataset_meta']['classes'], where
    # mmengine's Runner keeps the training dataset's metainfo
    weights = {'cls_head.fc.weight': torch.arange(10.).reshape(5, 2)}
    src = tmp_path / 'epoch_1.pth'
    torch.save(dict(meta=dict(epoch=1, dataset_meta=dict(num_classes=5)), state_dict=weights,
                    optimizer={'state': {}}), str(src))
    before = open(src, 'rb').read()
    pub = load_tool('model_converters/publish_model.py')
    names = ['drink', 'jump', 'pick', 'pour', 'push']
    assert pub.main([str(src), str(tmp_path / 'pub' / 'act'), '--classes', *names]) == 0
    path = dict(ln.split(None, 1) for ln in capsys.readouterr().out.splitlines())['path']
    out = torch.load(path, map_location='cpu', weights_only=False)
    assert out['meta']['dataset_meta'] == dict(num_classes=5, classes=names)
    assert out['meta']['epoch'] == 1 and 'optimizer' not in out
    assert torch.equal(out['state_dict']['cls_head.fc.weight'], weights['cls_head.fc.weight'])
    assert open(src, 'rb').read() == before  # the training checkpoint is not edited
    # without --classes the meta is as it was
    assert pub.main([str(src), str(tmp_path / 'pub' / 'plain')]) == 0
    path = dict(ln.split(None, 1) for ln in capsys.readouterr().out.splitlines())['path']
    assert torch.load(path, map_location='cpu', weights_only=False)['meta']['dataset_meta'] == \
        dict(num_classes=5)
