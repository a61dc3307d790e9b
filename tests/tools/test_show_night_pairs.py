"""tools/analysis/show_night_pairs.py and lowlight_mm.evaluation.night_pairs: the Fig. 2 grid."""
import json
import os.path as osp
import shutil

import cv2
import numpy as np
import pytest

from lowlight_mm.datasets import toy
from lowlight_mm.evaluation.night_pairs import draw_keypoints, make_grid

from helpers import load_tool

snp = load_tool('analysis/show_night_pairs.py')


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    root = str(tmp_path_factory.mktemp('pairs'))
    coco = toy.make_split(root, 'val', 4, seed=9)
    return dict(root=root, coco=coco,
                ann=osp.join(root, 'annotations', 'toy_val.json'),
                img_dir=osp.join(root, 'images', 'val'))


def test_draw_keypoints_marks_labelled_joints_only():
    img = np.zeros((50, 60, 3), np.uint8)
    kps = [10, 10, 2, 40, 30, 1, 25, 25, 0]
    out = draw_keypoints(img, [dict(keypoints=kps)], [[1, 2], [1, 3]], 1.0)
    assert tuple(out[10, 10]) == (0, 255, 0)  # visible: green
    assert tuple(out[30, 40]) == (0, 165, 255)  # occluded: orange
    assert tuple(out[25, 25]) == (0, 0, 0)  # unlabelled: nothing
    mid = out[20, 25]  # on the 1-2 link
    assert mid.sum() > 0
    half = draw_keypoints(img, [dict(keypoints=kps)], [], 0.5)
    assert tuple(half[5, 5]) == (0, 255, 0)  # scaled with the thumbnail
    assert np.array_equal(img, np.zeros_like(img))  # input untouched


def test_grid_of_online_and_twin_pairs(world, tmp_path):
    out = str(tmp_path / 'fig2.png')
    rc = snp.main(['--ann', world['ann'], '--img-dir', world['img_dir'],
                   '--out', out, '--num', '3', '--cols', '2',
                   '--thumb-height', '100'])
    assert rc == 0
    grid = cv2.imread(out)
    assert grid.shape[0] == 2 * (100 + 4)  # 3 pairs, 2 a row
    # The night halves are darker than the day halves.
    first = world['coco']['images'][0]
    w = round(first['width'] * 100 / first['height'])
    day, night = grid[:100, :w], grid[:100, w + 4:2 * w + 4]
    assert night.mean() < day.mean()
    # With a twin directory the night half is the twin's image.
    twin = str(tmp_path / 'twin')
    shutil.copytree(world['img_dir'], twin)
    out2 = str(tmp_path / 'fig2b.png')
    assert snp.main(['--ann', world['ann'], '--img-dir', world['img_dir'],
                     '--night-img-dir', twin, '--out', out2, '--ids',
                     str(first['id']), '--thumb-height', '100']) == 0
    g2 = cv2.imread(out2)
    assert np.array_equal(g2[:100, :w], g2[:100, w + 4:2 * w + 4])


def test_bad_input(world, tmp_path, capsys):
    out = str(tmp_path / 'x.png')
    assert snp.main(['--ann', str(tmp_path / 'no.json'), '--img-dir', '.',
                     '--out', out]) == 2
    assert 'no.json: annotation file not found' in capsys.readouterr().err
    assert snp.main(['--ann', world['ann'], '--img-dir', world['img_dir'],
                     '--out', out, '--ids', '999999']) == 2
    assert 'no image with id 999999' in capsys.readouterr().err
    small = str(tmp_path / 'small')
    shutil.copytree(world['img_dir'], small)
    name = world['coco']['images'][0]['file_name']
    cv2.imwrite(osp.join(small, name), np.zeros((10, 10, 3), np.uint8))
    assert snp.main(['--ann', world['ann'], '--img-dir', world['img_dir'],
                     '--night-img-dir', small, '--out', out, '--ids',
                     str(world['coco']['images'][0]['id'])]) == 2
    assert 'night image is 10x10' in capsys.readouterr().err
    empty = tmp_path / 'empty.json'
    empty.write_text(json.dumps(dict(images=[], annotations=[])))
    assert snp.main(['--ann', str(empty), '--img-dir', '.', '--out', out]) == 2
    assert 'no image has keypoint annotations' in capsys.readouterr().err
    assert not osp.exists(out)


def test_grid_packs_pairs_of_different_widths_without_padding_cells():
    h, pad = 5, 4
    img = lambda w, v: np.full((h, w, 3), v, np.uint8)  # noqa: E731
    pairs = [(img(10, 1), img(20, 2)), (img(30, 3), img(30, 4)), (img(6, 5), img(6, 6))]
    grid = make_grid(pairs, cols=2, thumb_height=h, pad=pad)
    # Row 1 by hand: 10 + 4 + 20, a 12-wide gap, 30 + 4 + 30, a 12-wide gap.
    assert grid.shape == (2 * (h + pad), 34 + 12 + 64 + 12, 3)
    assert (grid[:h, 46:76] == 3).all() and (grid[:h, 80:110] == 4).all()
    assert (grid[:h, 34:46] == 255).all()
    # Row 2 starts at the left edge and its end is padded white.
    assert (grid[h + pad:2 * h + pad, :6] == 5).all()
    assert (grid[h + pad:2 * h + pad, 10:16] == 6).all()
    assert (grid[h + pad:, 28:] == 255).all()
