"""Keypoint layouts and their mapping to COCO-17."""
import numpy as np
import pytest

from lowlight_mm.bridge.formats import (COCO17_SIGMAS, HALPE26_EXTRA_NAMES, LAYOUTS,
                                        OPENPOSE18_NAMES, coco17_to_openpose18, get_layout,
                                        layout_for_count, to_coco17)
from lowlight_mm.utils.coco_skeleton import COCO_KEYPOINTS


@pytest.mark.parametrize('k,name', [(17, 'coco17'), (18, 'openpose18'), (26, 'halpe26'),
                                    (133, 'coco_wholebody133'), (136, 'halpe136')])
def test_layout_for_count(k, name):
    lay = layout_for_count(k)
    assert lay.name == name and lay.num_keypoints == k
    assert len(lay.coco17_index) == 17


def test_unsupported_count_lists_the_supported_layouts():
    with pytest.raises(ValueError) as e:
        layout_for_count(20, 'f.json: record 3')
    msg = str(e.value)
    assert msg.startswith('f.json: record 3: 20 keypoints')
    for part in ('17 (coco17)', '18 (openpose18)', '26 (halpe26)',
                 '133 (coco_wholebody133)', '136 (halpe136)'):
        assert part in msg


def test_get_layout_unknown():
    with pytest.raises(ValueError, match="unknown keypoint layout 'mpii'.*halpe26"):
        get_layout('mpii')


@pytest.mark.parametrize('layout', ['halpe26', 'halpe136', 'coco_wholebody133'])
def test_first_17_layouts(layout):
    k = LAYOUTS[layout].num_keypoints
    kp = np.arange(3 * k * 2, dtype=np.float32).reshape(3, k, 2)
    sc = np.arange(3 * k, dtype=np.float32).reshape(3, k)
    np.testing.assert_array_equal(to_coco17(kp, layout), kp[:, :17])
    np.testing.assert_array_equal(to_coco17(sc, layout, axis=-1), sc[:, :17])


def test_halpe26_names():
    # Halpe-26: COCO-17 first, then head, neck, hip, big toes, small toes, heels.
    assert HALPE26_EXTRA_NAMES == ('head', 'neck', 'hip', 'left_big_toe', 'right_big_toe',
                                   'left_small_toe', 'right_small_toe', 'left_heel',
                                   'right_heel')
    assert 17 + len(HALPE26_EXTRA_NAMES) == LAYOUTS['halpe26'].num_keypoints


def test_openpose18_matches_alphapose_indexarr():
    # AlphaPose write_json(form='cmu'): flat offsets into [COCO-17 ..., neck].
    indexarr = [0, 51, 18, 24, 30, 15, 21, 27, 36, 42, 48, 33, 39, 45, 6, 3, 12, 9]
    coco = np.random.default_rng(0).uniform(0, 100, (4, 17, 3)).astype(np.float32)
    ext = np.concatenate([coco, (coco[:, 5:6] + coco[:, 6:7]) / 2], 1)
    expected = ext[:, [i // 3 for i in indexarr]]
    op = coco17_to_openpose18(coco)
    np.testing.assert_allclose(op, expected, rtol=1e-6)
    assert OPENPOSE18_NAMES[1] == 'neck'
    np.testing.assert_allclose(op[:, 1], (coco[:, 5] + coco[:, 6]) / 2, rtol=1e-6)


def test_openpose18_back_to_coco17_drops_the_neck():
    coco = np.random.default_rng(1).uniform(0, 100, (2, 5, 17, 2)).astype(np.float32)
    op = coco17_to_openpose18(coco)
    assert op.shape == (2, 5, 18, 2)
    np.testing.assert_array_equal(to_coco17(op, 'openpose18'), coco)
    # e.g. COCO right shoulder (6) is OpenPose 2, COCO left ear (3) is OpenPose 17.
    assert LAYOUTS['openpose18'].coco17_index[6] == 2
    assert LAYOUTS['openpose18'].coco17_index[3] == 17
    assert [OPENPOSE18_NAMES[i] for i in LAYOUTS['openpose18'].coco17_index] \
        == list(COCO_KEYPOINTS)


def test_the_oks_sigmas_are_cocoevals_in_float32():
    from xtcocotools.cocoeval import COCOeval
    ref = COCOeval(iouType='keypoints').sigmas  # the COCO benchmark's, float64
    assert COCO17_SIGMAS.dtype == np.float32 and COCO17_SIGMAS.shape == (17,)
    np.testing.assert_allclose(COCO17_SIGMAS, ref, rtol=2 ** -22)  # float32 rounding


def test_to_coco17_wrong_size():
    with pytest.raises(ValueError, match='does not hold 26 halpe26 keypoints'):
        to_coco17(np.zeros((2, 17, 2)), 'halpe26')


def test_bridge_modules_import_no_torch_or_openmmlab():
    # The bridge stays light: numpy, scipy and the stdlib at module level.
    import ast
    import glob
    import os.path as osp

    import lowlight_mm.bridge as bridge
    folder = osp.dirname(bridge.__file__)
    heavy = {'torch', 'mmaction', 'mmpose', 'mmengine', 'mmcv', 'mmdet'}
    modules = sorted(glob.glob(osp.join(folder, '*.py')))
    assert len(modules) >= 9, modules  # every module of the package, not a list to forget
    for path in modules:
        name = osp.basename(path)[:-3]
        with open(path) as f:
            tree = ast.parse(f.read())
        for node in tree.body:  # module level only; lazy imports inside functions are fine
            if isinstance(node, ast.Import):
                roots = {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                roots = {node.module.split('.')[0]}
            else:
                continue
            assert not roots & heavy, f'{name}.py imports {roots & heavy}'
            assert not ({'lowlight_mm'} & roots), f'{name}.py imports the package'
