"""tools/dataset_converters/alphapose_to_mmaction.py."""
import json
import os
import pickle

import numpy as np
import pytest
from helpers import load_tool

from lowlight_mm.apis.skeleton_conversion import check_annotations, find_results
from lowlight_mm.testing.poses import alphapose_records, dump_json, synthetic_tracks
from lowlight_mm.utils.cli import CLIError

tool = load_tool('dataset_converters/alphapose_to_mmaction.py')


@pytest.fixture
def results(tmp_path):
    """Three videos: a.json, b.json and c/alphapose-results.json; their tracks."""
    root = tmp_path / 'results'
    root.mkdir()
    truth = {}
    for i, name in enumerate(['a', 'b', 'c']):
        kp, sc, pr = synthetic_tracks(12 + i, 2, (240, 320), missing=0.1, seed=i)
        if name == 'c':
            (root / 'c').mkdir()
            path = root / 'c' / 'alphapose-results.json'
        else:
            path = root / f'{name}.json'
        dump_json(alphapose_records(kp, sc, pr, tracked=(i != 1)), str(path))
        truth[name] = (kp, sc, pr)
    return root, truth


def _ranked(kp, sc, pr, factor=1.0):
    """Expected (M, T, 17, 2) keypoints and scores: persons by summed score, best first."""
    kp = np.where(pr[..., None, None], kp, 0) * np.float32(factor)
    sc = np.where(pr[..., None], sc, 0)
    order = np.argsort(-sc.sum((1, 2)), kind='stable')
    return kp[order], sc[order]


def _load(path):
    with open(path, 'rb') as f:
        return pickle.load(f)


def test_folder_with_labels_csv_and_short_side(tmp_path, results, capsys):
    root, truth = results
    labels = tmp_path / 'labels.csv'
    labels.write_text('frame_dir,label\na,3\nb,4\nc,5\n')
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root), '--labels', str(labels), '--img-shape', '240',
                    '320', '--short-side', '480', '--split-name', 'xsub_val', '--out', out,
                    '--no-progress'])
    assert rc == 0
    data = _load(out)
    assert data['split'] == {'xsub_val': ['a', 'b', 'c']}
    anns = {a['frame_dir']: a for a in data['annotations']}
    assert [anns[n]['label'] for n in 'abc'] == [3, 4, 5]
    for n, (kp, sc, pr) in truth.items():
        a = anns[n]
        assert a['img_shape'] == (480, 640) and a['original_shape'] == (240, 320)
        exp, _ = _ranked(kp, sc, pr, 2.0)
        np.testing.assert_allclose(a['keypoint'], exp, rtol=1e-6, atol=1e-4)
    text = capsys.readouterr().out
    assert 'videos=3' in text and 'persons=6' in text and 'splits: xsub_val=3' in text


def test_check_loads_through_posedataset(tmp_path, results, capsys):
    root, _ = results
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root / 'a.json'), '--label', '7', '--img-shape', '240',
                    '320', '--out', out, '--check', '--no-progress'])
    assert rc == 0
    text = capsys.readouterr().out
    assert 'check: a: inputs (10, 2, 100, 17, 3) (num_clips, M, T, V, C), label 7' in text
    shapes = check_annotations(out, 'test', num_person=3, clip_len=20, num_clips=2)
    assert shapes == [('a', (2, 3, 20, 17, 3), 7)]


def test_glob_and_labels_with_shape_columns(tmp_path, results):
    root, _ = results
    labels = tmp_path / 'labels.csv'
    labels.write_text('a,1,20,480,640\nb,2,13,240,320\n')
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root / '*.json'), '--labels', str(labels), '--out', out,
                    '--no-progress'])
    assert rc == 0
    anns = {a['frame_dir']: a for a in _load(out)['annotations']}
    assert sorted(anns) == ['a', 'b']
    assert anns['a']['total_frames'] == 20 and anns['a']['img_shape'] == (480, 640)
    assert anns['b']['total_frames'] == 13 and anns['b']['img_shape'] == (240, 320)


def test_bad_files_are_reported_together_and_the_rest_converted(tmp_path, results, capsys):
    root, _ = results
    (root / 'd.json').write_text('[{"image_id": "0.jpg", "keypoints": [1, 2, }]')
    (root / 'e.json').write_text('[{"image_id": "0.jpg", "keypoints": [1, 2, 0.5]}]')
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root), '--label', '0', '--img-shape', '240', '320',
                    '--out', out, '--no-progress'])
    assert rc == 3
    assert [a['frame_dir'] for a in _load(out)['annotations']] == ['a', 'b', 'c']
    err = capsys.readouterr().err
    assert '2 file(s) could not be converted' in err
    assert "d.json: record 0, field 'keypoints': malformed JSON" in err
    assert 'e.json: record 0' in err and 'none of the supported layouts' in err


def test_empty_results_are_kept_or_dropped_and_reported(tmp_path, results, capsys):
    root, _ = results
    (root / 'z.json').write_text('[]')  # a video without a person; 0 bytes is a torn write
    out = str(tmp_path / 'ann.pkl')
    args = ['--results', str(root), '--label', '0', '--img-shape', '240', '320', '--out', out,
            '--no-progress']
    assert tool.main(args) == 0
    anns = {a['frame_dir']: a for a in _load(out)['annotations']}
    assert anns['z']['keypoint'].shape == (0, 1, 17, 2)
    assert 'empty_videos=1' in capsys.readouterr().out
    assert tool.main(args + ['--drop-empty']) == 0
    assert 'z' not in {a['frame_dir'] for a in _load(out)['annotations']}
    text = capsys.readouterr().out
    assert 'dropped_empty=1' in text and 'had no detection and were left out: z' in text


def test_score_filter_and_one_person(tmp_path, results):
    root, truth = results
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root / 'a.json'), '--label', '0', '--img-shape', '240',
                    '320', '--num-person', '1', '--score-thr', '0.85', '--out', out,
                    '--no-progress'])
    assert rc == 0
    a = _load(out)['annotations'][0]
    _, sc = _ranked(*truth['a'])
    assert a['keypoint'].shape == (1, 12, 17, 2)
    np.testing.assert_allclose(a['keypoint_score'][0], np.where(sc[0] >= 0.85, sc[0], 0),
                               rtol=1e-6)


def test_bad_command_lines(tmp_path, results, capsys):
    root, _ = results
    out = str(tmp_path / 'ann.pkl')
    assert tool.main(['--results', str(tmp_path / 'none'), '--label', '0', '--img-shape',
                      '2', '2', '--out', out]) == 2
    assert 'no result files' in capsys.readouterr().err
    assert tool.main(['--results', str(root), '--label', '0', '--out', out,
                      '--no-progress']) == 2
    err = capsys.readouterr().err
    assert 'frame size unknown; give --img-shape' in err and 'nothing converted' in err
    labels = tmp_path / 'l.csv'
    labels.write_text('a,x\n')
    labels.write_text('frame_dir,label\na,notanint\n')
    assert tool.main(['--results', str(root), '--labels', str(labels), '--out', out]) == 2
    assert 'line 2: expected frame_dir,label' in capsys.readouterr().err
    assert tool.main(['--results', str(root), '--label', '0', '--img-shape', '2', '2',
                      '--num-person', '0', '--out', out]) == 2
    assert '--num-person must be >= 1' in capsys.readouterr().err
    assert not os.path.exists(out)
    with pytest.raises(SystemExit) as e:
        tool.main(['--help'])
    assert e.value.code == 0


def test_video_not_in_labels_is_reported(tmp_path, results, capsys):
    root, _ = results
    labels = tmp_path / 'labels.csv'
    labels.write_text('a,1\n')
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root), '--labels', str(labels), '--img-shape', '240',
                    '320', '--out', out, '--no-progress'])
    assert rc == 3
    assert [a['frame_dir'] for a in _load(out)['annotations']] == ['a']
    assert "frame_dir 'b' is not in the labels CSV" in capsys.readouterr().err


def test_frame_map(tmp_path, results, capsys):
    root, truth = results
    kp, sc, pr = truth['a']
    names = [f'{t}.jpg' for t in range(12)]
    fmap = tmp_path / 'fmap.json'
    # frames stored in reverse order of their file names
    fmap.write_text(json.dumps({'a': {n: 11 - i for i, n in enumerate(names)}}))
    out = str(tmp_path / 'ann.pkl')
    rc = tool.main(['--results', str(root), '--label', '0', '--img-shape', '240', '320',
                    '--frame-map', str(fmap), '--out', out, '--no-progress'])
    assert rc == 3  # b and c are not in the map
    assert "frame_dir 'b' is not in the --frame-map" in capsys.readouterr().err
    (a,) = _load(out)['annotations']
    exp, _ = _ranked(kp, sc, pr)
    np.testing.assert_allclose(a['keypoint'], exp[:, ::-1], rtol=1e-6)
    fmap.write_text(json.dumps({'0.jpg': -1}))
    assert tool.main(['--results', str(root), '--label', '0', '--img-shape', '240', '320',
                      '--frame-map', str(fmap), '--out', out]) == 2
    assert "image '0.jpg': expected a frame index >= 0" in capsys.readouterr().err


def test_per_frame_dirs_of_mmpose_predictions(tmp_path):
    """The inferencer's pred_out_dir for folders of frames: one .json per frame."""
    from lowlight_mm.testing.poses import mmpose_video_json
    root = tmp_path / 'preds'
    truth = {}
    for i, name in enumerate(['Jump/Jump_1_1', 'Sit/Sit_2_3']):
        kp, sc, pr = synthetic_tracks(10, 2, (240, 320), missing=0.0, seed=10 + i)
        folder = root / name
        folder.mkdir(parents=True)
        for frame in mmpose_video_json(kp, sc, pr):
            dump_json(frame['instances'], str(folder / f'{frame["frame_id"]:06d}.json'))
        truth[name] = (kp, sc, pr)
    out = str(tmp_path / 'ann.pkl')
    assert tool.main(['--results', str(root), '--per-frame-dirs', '--label', '1',
                      '--img-shape', '240', '320', '--out', out, '--no-progress']) == 0
    anns = {a['frame_dir']: a for a in _load(out)['annotations']}
    assert sorted(anns) == sorted(truth)
    for name, (kp, sc, pr) in truth.items():
        a = anns[name]
        assert a['total_frames'] == 10 and a['keypoint'].shape == (2, 10, 17, 2)
        exp_kp, exp_sc = _ranked(kp, sc, pr)
        np.testing.assert_allclose(a['keypoint'], exp_kp, rtol=1e-6, atol=1e-4)
        np.testing.assert_allclose(a['keypoint_score'], exp_sc, rtol=1e-6, atol=1e-6)
    # Without the flag the same folder is read as one file per frame: every
    # frame becomes its own one-frame "video", so the flag is needed.
    assert find_results(str(root))[0][1].endswith('000000')
    with pytest.raises(CLIError, match='needs a folder'):
        find_results(out, per_frame_dirs=True)
    with pytest.raises(CLIError, match='no folder holds .json'):
        empty = tmp_path / 'empty'
        empty.mkdir()
        find_results(str(empty), per_frame_dirs=True)
