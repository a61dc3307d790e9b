"""video_actions.py names the actions with the class names the action checkpoint carries."""
import json

import pytest
import torch

from helpers import load_tool
from lowlight_mm.testing.videos import ToyActor, boxes_records, write_toy_video
from toy_models import (TOY_ACTION_CONFIG, TOY_POSE_CONFIG, save_random_action_checkpoint,
                        save_random_pose_checkpoint)

NAMES = ['drink', 'jump', 'pickup', 'sit down', 'stand up']


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp('video_actions_classes')
    toy = write_toy_video(str(d / 'clip.avi'), [ToyActor('drink', (0.3, 0.5))], 8, seed=3)
    (d / 'boxes.json').write_text(json.dumps(boxes_records('clip', toy.boxes)))
    plain = save_random_action_checkpoint(d / 'act.pth')
    # mmengine's Runner keeps the training dataset's metainfo here; publish_model.py
    # --classes writes the same key
    ckpt = torch.load(plain, map_location='cpu', weights_only=False)
    ckpt['meta'] = dict(ckpt['meta'], dataset_meta=dict(classes=NAMES))
    torch.save(ckpt, str(d / 'named.pth'))
    return dict(dir=d, video=str(d / 'clip.avi'), boxes=str(d / 'boxes.json'),
                pose=save_random_pose_checkpoint(d / 'pose.pth'), plain=plain,
                named=str(d / 'named.pth'), tool=load_tool('demo/video_actions.py'))


def _run(s, act, out, *extra):
    return s['tool'].main([s['video'], '--boxes', s['boxes'], '--pose-config', TOY_POSE_CONFIG,
                           '--pose-checkpoint', s['pose'], '--action-config',
                           TOY_ACTION_CONFIG, '--action-checkpoint', act, '--window', '4',
                           '--stride', '4', '--print-every', '0', '--out-jsonl', str(out),
                           *extra])


def _actions(path):
    return {t['action'] for ln in path.read_text().splitlines()
            for t in json.loads(ln)['tracks'] if t['action'] is not None}


def test_names_come_from_the_checkpoint_without_labels(setup, tmp_path, capsys):
    out = tmp_path / 'ev.jsonl'
    assert _run(setup, setup['named'], out) == 0
    printed = capsys.readouterr().out
    assert "class names drink, jump, pickup, sit down, stand up (the checkpoint's " \
           "meta['dataset_meta'])" in printed
    got = _actions(out)
    assert got and got <= set(NAMES)


def test_without_names_the_classes_are_numbered_and_it_says_so(setup, tmp_path, capsys):
    out = tmp_path / 'ev.jsonl'
    assert _run(setup, setup['plain'], out) == 0
    assert "class names none ('class <i>')" in capsys.readouterr().out
    got = _actions(out)
    assert got and all(a.startswith('class ') for a in got)


def test_given_labels_win_over_the_checkpoints(setup, tmp_path, capsys):
    labels = tmp_path / 'labels.txt'
    labels.write_text('a\nb\nc\nd\ne\n')
    out = tmp_path / 'ev.jsonl'
    assert _run(setup, setup['named'], out, '--labels', str(labels)) == 0
    assert 'class names a, b, c, d, e (--labels)' in capsys.readouterr().out
    assert _actions(out) <= set('abcde')
