"""tools/dataset_converters/arid_to_mmaction.py: ARID-5 clips, ARID-5 labels, the hold-out."""
import json
import pickle

import numpy as np
import pytest

from helpers import load_tool

from lowlight_mm.datasets import arid
from lowlight_mm.testing.poses import alphapose_records, dump_json, synthetic_tracks

tool = load_tool('dataset_converters/arid_to_mmaction.py')

# Split-1 test of ARID v1, per class (ARID-5 classes as the issue states them).
TEST1 = {'Drink': 79, 'Jump': 78, 'Pick': 50, 'Sit': 51, 'Stand': 44,
         'Pour': 40, 'Push': 30, 'Run': 33, 'Turn': 41, 'Walk': 52, 'Wave': 29}


def _make_split(tmp_path, counts, name='ARID1_split1_test.txt', poses=True, frames=4):
    """A split list in ARID's format and, for the ARID-5 clips, pose files."""
    lines, i = [], 0
    root = tmp_path / 'poses'
    for cls, n in counts.items():
        label = arid.ARID_CLASSES.index(cls)
        for k in range(n):
            clip = f'{cls}/{cls}_{k // 10 + 1}_{k % 10 + 1}.avi'
            lines.append(f'{i}\t{label}\t{clip}')
            i += 1
            if poses and cls in arid.ARID5_CLASSES:
                p = root / cls / f'{cls}_{k // 10 + 1}_{k % 10 + 1}.json'
                p.parent.mkdir(parents=True, exist_ok=True)
                kp, sc, pr = synthetic_tracks(frames, 1, (240, 320), seed=i)
                dump_json(alphapose_records(kp, sc, pr), str(p))
    lst = tmp_path / name
    lst.write_text('\n'.join(lines) + '\n')
    return root, lst


def test_split1_test_gives_302_arid5_clips(tmp_path, capsys):
    root, lst = _make_split(tmp_path, TEST1)
    out = str(tmp_path / 'arid5.pkl')
    rc = tool.main(['--results', str(root), '--split-list', str(lst), '--out', out,
                    '--no-progress'])
    assert rc == 0
    with open(out, 'rb') as f:
        data = pickle.load(f)
    assert list(data['split']) == ['test1'] and len(data['split']['test1']) == 302
    anns = data['annotations']
    assert len(anns) == 302
    labels = [a['label'] for a in anns]
    # ARID-5 labels: drink, jump, pickup, sit down, stand up
    assert {lab: labels.count(lab) for lab in set(labels)} == {0: 79, 1: 78, 2: 50, 3: 51,
                                                               4: 44}
    a = anns[0]
    assert a['frame_dir'] == 'Drink/Drink_1_1' and a['label'] == 0
    assert a['img_shape'] == a['original_shape'] == (240, 320)
    assert a['keypoint'].shape == (1, 4, 17, 2)
    text = capsys.readouterr().out
    assert 'test1: 302 clips (Drink 79, Jump 78, Pick 50, Sit 51, Stand 44)' in text
    with open(str(tmp_path / 'arid5_classes.json')) as f:
        cmap = json.load(f)
    assert cmap['label_space'] == 'ARID-5'
    assert cmap['classes'][1] == dict(name='jump', arid='Jump', arid_label=1, ntu60=26,
                                      ntu60_name='jump up')
    assert [c['ntu60'] for c in cmap['classes']] == [0, 26, 5, 7, 8]


def test_ntu60_mapping():
    assert arid.ARID5_TO_NTU60 == {'Drink': 0, 'Pick': 5, 'Sit': 7, 'Stand': 8, 'Jump': 26}
    assert arid.ARID5_NAMES == ('drink', 'jump', 'pickup', 'sit down', 'stand up')
    assert arid.ARID5_NTU60 == (0, 26, 5, 7, 8)
    assert sum(arid.ARID5_TEST1_COUNTS.values()) == 302
    assert arid.ARID_CLASSES == ('Drink', 'Jump', 'Pick', 'Pour', 'Push', 'Run', 'Sit',
                                 'Stand', 'Turn', 'Walk', 'Wave')
    assert arid.split_name_of('a/ARID1.1_split2_train.txt') == 'train2'
    assert arid.split_name_of('list.txt') == 'list'


def test_two_splits_short_side_check_and_all_classes(tmp_path, capsys):
    root, test = _make_split(tmp_path, {'Drink': 2, 'Sit': 1, 'Walk': 1},
                             frames=6)
    train = tmp_path / 'split1_train.txt'
    train.write_text('0\t6\tSit/Sit_1_1.avi\n1\t0\tDrink/Drink_1_2.avi\n')
    out = str(tmp_path / 'a.pkl')
    rc = tool.main(['--results', str(root), '--split-list', str(test), str(train),
                    '--out', out, '--short-side', '480', '--check', '--no-progress'])
    assert rc == 0
    with open(out, 'rb') as f:
        data = pickle.load(f)
    assert data['split'] == {'test1': ['Drink/Drink_1_1', 'Drink/Drink_1_2', 'Sit/Sit_1_1'],
                             'train1': ['Sit/Sit_1_1', 'Drink/Drink_1_2']}
    assert len(data['annotations']) == 3  # each clip once
    assert data['annotations'][0]['img_shape'] == (480, 640)
    assert 'check: Drink/Drink_1_1: inputs (10, 2, 100, 17, 3)' in capsys.readouterr().out
    # every class, ARID labels: the Walk clip has no poses -> reported, others converted
    rc = tool.main(['--results', str(root), '--split-list', str(test), '--out', out,
                    '--all-classes', '--no-progress'])
    assert rc == 3  # EXIT_PARTIAL
    assert 'line 4: no pose file for Walk/Walk_1_1.avi' in capsys.readouterr().err
    with open(out, 'rb') as f:
        assert [a['label'] for a in pickle.load(f)['annotations']] == [0, 0, 6]


@pytest.mark.parametrize('line,msg', [
    ('0\t0\tDrink/Drink_1_1.avi\n1 0 Drink/Drink_1_2.avi\n', 'line 2: expected idx<TAB>label'),
    ('0\t3\tDrink/Drink_1_1.avi\n', "line 1: label 3 does not match class 'Drink'"),
    ('0\t0\tDance/Dance_1_1.avi\n', "line 1: unknown ARID class 'Dance'"),
])
def test_malformed_split_lists(tmp_path, capsys, line, msg):
    lst = tmp_path / 'split1_test.txt'
    lst.write_text(line)
    rc = tool.main(['--results', str(tmp_path), '--split-list', str(lst),
                    '--out', str(tmp_path / 'a.pkl')])
    assert rc == 2  # EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert msg in err and str(lst) in err
    assert not (tmp_path / 'a.pkl').exists()


def test_stratified_holdout_by_hand():
    labels = [0] * 10 + [1] * 5 + [2] * 1
    idx = arid.stratified_holdout(labels, 0.2, seed=3)
    # round(0.2 * n) per class, at least one: 2 of class 0, 1 of class 1, 1 of class 2
    got = np.asarray(labels)[idx]
    assert (got == 0).sum() == 2 and (got == 1).sum() == 1 and (got == 2).sum() == 1
    assert idx == sorted(idx) and len(set(idx)) == len(idx)
    # the draw is numpy's default_rng(seed), class by class in label order
    rng = np.random.default_rng(3)
    expect = sorted(rng.choice(np.arange(10), 2, replace=False).tolist()
                    + rng.choice(np.arange(10, 15), 1, replace=False).tolist() + [15])
    assert idx == expect
    assert arid.stratified_holdout(labels, 1.0) == list(range(16))
    with pytest.raises(ValueError):
        arid.stratified_holdout(labels, 0)


def test_holdout_writes_a_stratified_val_split(tmp_path, capsys):
    root, test = _make_split(tmp_path, {'Drink': 10, 'Jump': 5, 'Walk': 3}, frames=4)
    train = tmp_path / 'split1_train.txt'
    train.write_text(test.read_text())  # same clips: only the split names differ here
    out = str(tmp_path / 'a.pkl')
    args = ['--results', str(root), '--split-list', str(test), str(train), '--out', out,
            '--holdout', 'train1', '--holdout-fraction', '0.4', '--seed', '1', '--no-progress']
    assert tool.main(args) == 0
    with open(out, 'rb') as f:
        split = pickle.load(f)['split']
    assert sorted(split) == ['test1', 'train1', 'val1']
    val = split['val1']
    assert set(val) <= set(split['train1'])
    assert sum(v.startswith('Drink/') for v in val) == 4 and sum(
        v.startswith('Jump/') for v in val) == 2
    assert 'val1: 6 clips (Drink 4, Jump 2)' in capsys.readouterr().out
    assert tool.main(args) == 0
    with open(out, 'rb') as f:
        assert pickle.load(f)['split']['val1'] == val  # seeded: the same hold-out again
    rc = tool.main(args[:-7] + ['--holdout', 'test9'])
    assert rc == 2 and '--holdout test9: no such split' in capsys.readouterr().err


def test_write_holdout_list_is_the_same_val_split(tmp_path, capsys):
    root, train = _make_split(tmp_path, {'Drink': 10, 'Sit': 6, 'Wave': 4},
                              name='split1_train.txt')
    val = tmp_path / 'split1_val.txt'
    assert tool.main(['--split-list', str(train), '--write-holdout', str(val)]) == 0
    lines = val.read_text().splitlines()
    assert len(lines) == 2 + 1  # round(0.2 * 10), round(0.2 * 6); Wave is not ARID-5
    assert set(lines) <= set(train.read_text().splitlines())
    out = str(tmp_path / 'a.pkl')
    assert tool.main(['--results', str(root), '--split-list', str(train), str(val),
                      '--out', out, '--no-progress']) == 0
    with open(out, 'rb') as f:
        from_list = pickle.load(f)['split']['val1']
    out2 = str(tmp_path / 'b.pkl')
    assert tool.main(['--results', str(root), '--split-list', str(train), '--holdout',
                      'train1', '--out', out2, '--no-progress']) == 0
    with open(out2, 'rb') as f:
        assert pickle.load(f)['split']['val1'] == from_list
    assert tool.main(['--split-list', str(train)]) == 2
    assert '--results and --out are required' in capsys.readouterr().err
