"""A 0-byte or truncated results file fails by name, in the reader and through the
conversion tool, like any malformed file (docs/data_preparation.md: a torn write makes
that video fail); a 0-byte file was taken as a video with no detection, exit 0."""
import json

import pytest

from helpers import load_tool

REC = {'image_id': '0.jpg', 'category_id': 1, 'score': 0.9, 'box': [1, 2, 30, 60],
       'keypoints': [10.0, 20.0, 0.8] * 17}


@pytest.mark.parametrize('content', [b'', b'  \n', json.dumps([REC, REC]).encode()[:-40]],
                         ids=['0-byte', 'whitespace', 'truncated'])
@pytest.mark.parametrize('reader', ['read_poses', 'read_alphapose'])
def test_a_torn_results_file_fails_by_name(tmp_path, content, reader):
    import lowlight_mm.bridge as bridge
    f = tmp_path / 'clip.json'
    f.write_bytes(content)
    with pytest.raises(bridge.BridgeInputError) as e:
        getattr(bridge, reader)(str(f))
    assert str(f) in str(e.value) and '\n' not in str(e.value)


def test_an_empty_list_is_still_a_video_without_people(tmp_path):
    import lowlight_mm.bridge as bridge
    f = tmp_path / 'clip.json'
    f.write_text('[]')
    assert len(bridge.read_poses(str(f))) == 0


@pytest.mark.parametrize('content', [b'', json.dumps([REC]).encode()[:-30]],
                         ids=['0-byte', 'truncated'])
def test_the_bridge_cli_fails_a_torn_video_by_name_and_converts_the_rest(tmp_path, content,
                                                                         capsys):
    # before: a 0-byte file was a video with no detection, exit 0
    tool = load_tool('dataset_converters/alphapose_to_mmaction.py')
    root = tmp_path / 'results'
    root.mkdir()
    (root / 'good.json').write_text(json.dumps([REC]))
    (root / 'torn.json').write_bytes(content)
    out = tmp_path / 'ann.pkl'
    rc = tool.main(['--results', str(root), '--label', '0', '--img-shape', '240', '320',
                    '--out', str(out), '--no-progress'])
    captured = capsys.readouterr()
    assert rc == 3, captured
    assert 'torn.json' in captured.err and 'empty_videos=1' not in captured.out
    import pickle
    with open(out, 'rb') as f:
        assert [a['frame_dir'] for a in pickle.load(f)['annotations']] == ['good']
