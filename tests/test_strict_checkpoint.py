"""A checkpoint of the wrong model, a truncated one, a file that is not one, or none at all:
each refused by name (strict loading gives the key counts and names), a tool in one line.

The crossed-over cases use the zoo's trained checkpoints (checkpoints/): the
SIKR pose config with the ST-GCN checkpoint, and the ST-GCN config with the
pose checkpoint. The counts a refusal must give are derived here from the two
state dicts with plain set arithmetic (torch.load and the model's own
``state_dict()``), not from the code under test.
"""
import json
import os.path as osp
import re

import pytest
import torch

from helpers import ZOO_M_B, ZOO_STGCN, load_tool

POSE_CFG, POSE_CKPT = ZOO_M_B
ACT_CFG, ACT_CKPT = ZOO_STGCN


def _keys(model):
    return {k for k in model.state_dict() if 'num_batches_tracked' not in k}


def _file_keys(path):
    return set(torch.load(path, map_location='cpu', weights_only=False)['state_dict'])


def _pose_model():
    import lowlight_mm  # noqa: F401
    from mmpose.apis import init_model
    return init_model(POSE_CFG, None, device='cpu')


def _action_model():
    import lowlight_mm  # noqa: F401
    from mmaction.apis import init_recognizer
    return init_recognizer(ACT_CFG, None, device='cpu')


def _counts(msg):
    """(missing, unexpected, shape mismatches) as the message states them."""
    m = re.search(r'(\d+) missing', msg), re.search(r'(\d+) unexpected', msg), \
        re.search(r'(\d+) (?:with a )?shape mismatch', msg)
    return tuple(int(x.group(1)) if x else None for x in m)


def test_pose_config_with_the_stgcn_checkpoint_is_refused_with_counts_and_names():
    from lowlight_mm.apis.inference import init_upstream
    from lowlight_mm.checkpoint import CheckpointMismatchError
    from mmpose.apis import init_model
    model_keys, file_keys = _keys(_pose_model()), _file_keys(ACT_CKPT)
    missing, unexpected = sorted(model_keys - file_keys), sorted(file_keys - model_keys)
    assert missing and unexpected  # the two models share no parameter name
    with pytest.raises(CheckpointMismatchError) as e:
        init_upstream(init_model, POSE_CFG, ACT_CKPT, device='cpu')
    msg = str(e.value)
    assert '\n' not in msg and ACT_CKPT in msg
    assert _counts(msg)[:2] == (len(missing), len(unexpected))
    assert missing[0] in msg and unexpected[0] in msg


def test_action_model_with_the_pose_checkpoint_is_refused():
    """The online recogniser (apis.stream.ActionModel) loads through the same check."""
    from lowlight_mm.apis.stream import ActionModel
    from lowlight_mm.checkpoint import CheckpointMismatchError
    model_keys, file_keys = _keys(_action_model()), _file_keys(POSE_CKPT)
    with pytest.raises(CheckpointMismatchError) as e:
        ActionModel((ACT_CFG, POSE_CKPT), device='cpu')
    assert _counts(str(e.value))[:2] == (len(model_keys - file_keys), len(file_keys - model_keys))


def test_the_right_checkpoint_loads_strictly_with_its_weights():
    from lowlight_mm.apis.inference import init_upstream
    from mmpose.apis import init_model
    model = init_upstream(init_model, POSE_CFG, POSE_CKPT, device='cpu')
    sd = torch.load(POSE_CKPT, map_location='cpu', weights_only=False)['state_dict']
    got = model.state_dict()
    assert all(torch.equal(got[k], v) for k, v in sd.items())


def test_a_shape_mismatch_is_named_with_both_shapes(tmp_path):
    from lowlight_mm.checkpoint import CheckpointMismatchError, check_checkpoint_fits
    ckpt = torch.load(POSE_CKPT, map_location='cpu', weights_only=False)
    name = next(k for k, v in ckpt['state_dict'].items() if v.ndim == 4)
    shape = tuple(ckpt['state_dict'][name].shape)
    ckpt['state_dict'][name] = torch.zeros(shape[0] + 1, *shape[1:])
    torch.save(ckpt, tmp_path / 'other.pth')
    with pytest.raises(CheckpointMismatchError) as e:
        check_checkpoint_fits(_pose_model(), str(tmp_path / 'other.pth'))
    msg = str(e.value)
    assert _counts(msg) == (0, 0, 1) or _counts(msg)[2] == 1
    assert name in msg and str((shape[0] + 1, *shape[1:])) in msg and str(shape) in msg


def test_tools_test_refuses_the_crossed_checkpoint_and_writes_no_metrics(tmp_path, capsys):
    tool = load_tool('test.py')
    out = tmp_path / 'm.json'
    rc = tool.main([POSE_CFG, ACT_CKPT, '--out', str(out), '--work-dir', str(tmp_path / 'wd')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists()
    assert len(err) == 1 and err[0].startswith('test: error: ') and 'missing' in err[0]


def test_tools_test_on_a_truncated_unpublished_checkpoint_is_one_line_as_publish_model(
        tmp_path, capsys):
    """The same one-line check publish_model.py makes, before any config is printed (it was
    the whole config, then a PytorchStreamReader traceback, exit 1)."""
    bad = tmp_path / 'epoch_3.pth'  # no published hash suffix: no hash check to catch it
    bad.write_bytes(open(POSE_CKPT, 'rb').read()[:100_000])
    rc = load_tool('test.py').main([POSE_CFG, str(bad), '--work-dir', str(tmp_path / 'wd')])
    cap = capsys.readouterr()
    assert rc == 2 and 'Traceback' not in cap.err and 'model = dict' not in cap.out
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('test: error: ')
    rc = load_tool('model_converters/publish_model.py').main([str(bad), str(tmp_path / 'p')])
    pub = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(pub) == 1
    assert err[0].split(': error: ', 1)[1] == pub[0].split(': error: ', 1)[1]
    assert 'truncated' in err[0]


@pytest.mark.parametrize('content, says', [
    (b'hello world\n', 'neither a zip archive'),  # torch.load: KeyError '101'
    (b'', 'empty'),                                # torch.load: EOFError ''
])
def test_publish_model_says_what_a_non_checkpoint_file_is(tmp_path, capsys, content, says):
    """A text file is named for what it is (it was reported as '(101)', torch.load's KeyError)."""
    f = tmp_path / 'notes.pth'
    f.write_bytes(content)
    rc = load_tool('model_converters/publish_model.py').main([str(f), str(tmp_path / 'p')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and says in err[0] and str(f) in err[0]
    assert '(101)' not in err[0]


def test_train_strict_load_refuses_a_crossed_load_from_and_says_the_mode(tmp_path, capsys):
    tool = load_tool('train.py')
    rc = tool.main([POSE_CFG, '--work-dir', str(tmp_path / 'wd'), '--strict-load',
                    '--cfg-options', f'load_from={ACT_CKPT}'])
    cap = capsys.readouterr()
    assert rc == 2 and 'strict' in cap.out
    assert 'missing' in cap.err and len(cap.err.strip().splitlines()) == 1
    assert not osp.exists(tmp_path / 'wd' / 'epoch_1.pth')


def test_train_says_partial_loading_is_in_force_without_the_flag():
    from lowlight_mm.checkpoint import load_mode_line
    line = load_mode_line(ACT_CKPT, strict=False)
    assert 'partial' in line and '--strict-load' in line and ACT_CKPT in line
    assert 'strict' in load_mode_line(ACT_CKPT, strict=True)


def test_extract_poses_refuses_the_stgcn_checkpoint_as_pose_model(tmp_path, capsys):
    from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
    a = write_toy_video(str(tmp_path / 'clips' / 'a.avi'), [ToyActor('drink', (0.5, 0.5))], 3,
                        seed=1)
    (tmp_path / 'boxes.json').write_text(json.dumps(boxes_records('a', a.boxes)))
    out = tmp_path / 'ann.pkl'
    rc = load_tool('dataset_converters/extract_poses.py').main([
        str(tmp_path / 'clips'), '--boxes', str(tmp_path / 'boxes.json'), '--pose-config',
        POSE_CFG, '--pose-checkpoint', ACT_CKPT, '--out', str(out), '--no-progress'])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists() and not (tmp_path / 'ann_poses').exists()
    assert len(err) == 1 and 'missing' in err[0] and ACT_CKPT in err[0]


def test_video_actions_refuses_the_pose_checkpoint_as_action_model(tmp_path, capsys):
    from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
    toy = write_toy_video(str(tmp_path / 'clip.avi'), [ToyActor('drink', (0.4, 0.5))], 4, seed=3)
    (tmp_path / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    rc = load_tool('demo/video_actions.py').main([
        str(tmp_path / 'clip.avi'), '--boxes', str(tmp_path / 'boxes.json'), '--pose-config',
        POSE_CFG, '--pose-checkpoint', POSE_CKPT, '--action-config', ACT_CFG,
        '--action-checkpoint', POSE_CKPT, '--backend', 'torch', '--print-every', '0',
        '--out-jsonl', str(tmp_path / 'ev.jsonl')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and 'missing' in err[0]
    assert not (tmp_path / 'ev.jsonl').exists()


@pytest.mark.parametrize('keep', [20_000, 100_000, -100])
def test_a_checkpoint_cut_anywhere_is_called_truncated(tmp_path, keep):
    # before: a cut early in the archive gave "a zip archive torch cannot read
    # ([Errno 22] Invalid argument)", which does not say what is wrong with the file
    from lowlight_mm.checkpoint import read_checkpoint
    from lowlight_mm.utils.cli import InputError
    data = open(ACT_CKPT, 'rb').read()
    bad = tmp_path / 'epoch_1.pth'
    bad.write_bytes(data[:keep])
    with pytest.raises(InputError) as e:
        read_checkpoint(str(bad))
    msg = str(e.value)
    assert '\n' not in msg and str(bad) in msg and 'truncated zip archive' in msg
    assert f'ends after {len(data[:keep])} bytes' in msg


def test_a_missing_checkpoint_file_is_one_line(tmp_path, capsys):
    rc = load_tool('test.py').main([POSE_CFG, str(tmp_path / 'nope.pth'),
                                    '--work-dir', str(tmp_path / 'wd')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith('test: error: ')
    assert 'nope.pth' in err[0] and 'not found' in err[0]
