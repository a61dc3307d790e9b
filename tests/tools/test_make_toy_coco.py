"""tools/dataset_converters/make_toy_coco.py."""
import json

from helpers import load_tool


def test_writes_the_layout_the_toy_configs_read(tmp_path, capsys):
    tool = load_tool('dataset_converters/make_toy_coco.py')
    out = tmp_path / 'toy'
    assert tool.main(['--out', str(out), '--num-train', '6', '--num-val', '3']) == 0
    train = json.load(open(out / 'annotations' / 'toy_train.json'))
    val = json.load(open(out / 'annotations' / 'toy_val.json'))
    assert len(train['images']) == 6 and len(val['images']) == 3
    # Splits never share images or annotation ids.
    assert not {i['id'] for i in train['images']} & {i['id'] for i in val['images']}
    assert not {a['id'] for a in train['annotations']} & {a['id'] for a in val['annotations']}
    for split, coco in (('train', train), ('val', val)):
        for im in coco['images']:
            assert (out / 'images' / split / im['file_name']).is_file()
    dets = json.load(open(out / 'annotations' / 'toy_val_dets.json'))
    assert len(dets) == len(val['annotations'])
    assert all(0.5 <= d['score'] <= 1.0 for d in dets)
    # A second run leaves a finished world alone.
    assert tool.main(['--out', str(out), '--num-train', '6', '--num-val', '3']) == 0
    assert 'already' in capsys.readouterr().out


def test_rejects_bad_counts(tmp_path, capsys):
    tool = load_tool('dataset_converters/make_toy_coco.py')
    assert tool.main(['--out', str(tmp_path), '--num-train', '0']) == 2
    assert '--num-train' in capsys.readouterr().err
