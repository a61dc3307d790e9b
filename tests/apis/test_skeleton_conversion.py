"""The inputs of alphapose_to_mmaction.py (lowlight_mm.apis.skeleton_conversion): result files, frame maps, jobs."""
import json

import pytest

from lowlight_mm.apis.skeleton_conversion import find_results, make_jobs, read_frame_map
from lowlight_mm.utils.cli import CLIError
from lowlight_mm.utils.labels import LabelEntry


def _touch(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('[]')
    return str(path)


def test_find_results_in_a_folder_a_file_and_a_glob(tmp_path):
    root = tmp_path / 'res'
    a = _touch(root / 'a.json')
    b = _touch(root / 'Jump' / 'b.pkl')
    c = _touch(root / 'c' / 'alphapose-results.json')  # AlphaPose's own layout
    _touch(root / 'notes.txt')
    # sorted by path ('J' < 'a')
    assert find_results(str(root)) == [(b, 'Jump/b'), (a, 'a'), (c, 'c')]
    assert find_results(a) == [(a, 'a')]
    assert find_results(c) == [(c, 'c')]  # the file alone: its folder names the video
    # a glob: frame_dir relative to the common folder of the matches
    assert find_results(str(root / '*' / '*.json')) == [(c, 'c')]
    assert find_results(str(root / '**' / 'b.pkl')) == [(b, 'b')]
    with pytest.raises(CLIError, match='no result files'):
        find_results(str(tmp_path / 'none' / '*.json'))


def test_find_results_per_frame_dirs(tmp_path):
    root = tmp_path / 'preds'
    _touch(root / 'Sit' / 'Sit_1' / '000000.json')
    _touch(root / 'Sit' / 'Sit_1' / '000001.json')
    _touch(root / 'Jump_2' / '000000.json')
    assert find_results(str(root), per_frame_dirs=True) == [
        (str(root / 'Jump_2'), 'Jump_2'), (str(root / 'Sit' / 'Sit_1'), 'Sit/Sit_1')]
    one = root / 'Jump_2'
    assert find_results(str(one), per_frame_dirs=True) == [(str(one), 'Jump_2')]


def test_read_frame_map_nested_flat_and_bad(tmp_path):
    p = tmp_path / 'fmap.json'
    p.write_text(json.dumps({'a': {'x.jpg': 0, 'y.jpg': 2}, 'b': {'z.jpg': 1}}))
    assert read_frame_map(str(p)) == {'a': {'x.jpg': 0, 'y.jpg': 2}, 'b': {'z.jpg': 1}}
    p.write_text(json.dumps({'x.jpg': 0, 'y.jpg': 5}))
    assert read_frame_map(str(p)) == {None: {'x.jpg': 0, 'y.jpg': 5}}
    for text, msg in (('{}', 'non-empty JSON object'), ('[1]', 'non-empty JSON object'),
                      ('{"a": {"x": -1}}', "video 'a': image 'x': expected a frame index"),
                      ('{"x": true}', "image 'x': expected a frame index"),
                      ('{"x": ', 'cannot read')):
        p.write_text(text)
        with pytest.raises(CLIError, match=msg):
            read_frame_map(str(p))
    with pytest.raises(CLIError, match='--frame-map .*nope.json: cannot read'):
        read_frame_map(str(tmp_path / 'nope.json'))


def test_make_jobs_takes_labels_shapes_and_frame_maps():
    found = [('r/a.json', 'a'), ('r/b.json', 'b'), ('r/c.json', 'c')]
    labels = {'a': LabelEntry(1, 20, (480, 640)), 'b': LabelEntry(2), 'c': LabelEntry(3, 7)}
    jobs, errors = make_jobs(found, labels, None, (240, 320))
    assert errors == []
    assert [(j.frame_dir, j.label, j.img_shape, j.total_frames) for j in jobs] == [
        ('a', 1, (480, 640), 20), ('b', 2, (240, 320), None), ('c', 3, (240, 320), 7)]
    # without a frame size, only the video whose entry gives one is converted
    jobs, errors = make_jobs(found, labels, None, None)
    assert [j.frame_dir for j in jobs] == ['a']
    assert errors == [f'r/{n}.json: frame size unknown; give --img-shape H W or the '
                      'height,width columns of the labels CSV' for n in 'bc']
    # one label for all; a video missing from the labels or the frame map is an error
    jobs, errors = make_jobs(found, None, 5, [2, 3], frame_maps={'a': {'0.jpg': 0}})
    assert [(j.frame_dir, j.label, j.img_shape, j.frame_map) for j in jobs] == [
        ('a', 5, (2, 3), {'0.jpg': 0})]
    assert errors == ["r/b.json: frame_dir 'b' is not in the --frame-map",
                      "r/c.json: frame_dir 'c' is not in the --frame-map"]
    jobs, errors = make_jobs(found, {'a': LabelEntry(0)}, None, (1, 1),
                             frame_maps={None: {'0.jpg': 3}})
    assert [(j.frame_dir, j.frame_map) for j in jobs] == [('a', {'0.jpg': 3})]
    assert errors == ["r/b.json: frame_dir 'b' is not in the labels CSV",
                      "r/c.json: frame_dir 'c' is not in the labels CSV"]


def test_keypoint_filter_binds_the_threshold_and_mode():
    import numpy as np

    from lowlight_mm.apis.skeleton_conversion import keypoint_filter
    assert keypoint_filter(None) is None
    kp = np.ones((1, 3, 2, 2), np.float32)
    sc = np.array([[[0.9, 0.2], [0.9, 0.9], [0.9, 0.2]]], np.float32)
    # zero: the two 0.2 joints (below 0.5) lose coordinates and score
    new_kp, new_sc, n = keypoint_filter(0.5, 'zero')(kp, sc)
    assert n == 2 and new_sc[0, 0, 1] == 0 and new_sc[0, 1, 1] == np.float32(0.9)
    assert np.all(new_kp[0, 0, 1] == 0) and np.all(new_kp[0, 0, 0] == 1)
    # interpolate: joint 1 is kept only at t=1, so t=0 and t=2 hold that detection
    kp2 = kp.copy()
    kp2[0, 1, 1] = 7
    new_kp, new_sc, n = keypoint_filter(0.5, 'interpolate')(kp2, sc)
    assert n == 2 and np.all(new_kp[0, :, 1] == 7) and np.allclose(new_sc[0, :, 1], 0.9)
