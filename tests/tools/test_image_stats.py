"""tools/analysis/image_stats.py, and coco_to_night.py --calibrate-to with
the JSON it writes."""
import json
import os
import os.path as osp

import cv2
import numpy as np
import pytest

from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import isp

from helpers import load_tool

stats_tool = load_tool('analysis/image_stats.py')
c2n = load_tool('dataset_converters/coco_to_night.py')


@pytest.fixture(scope='module')
def night_frames(tmp_path_factory):
    """Six 'night' frames of known statistics: flat (20, 16, 12) of 255 plus
    Gaussian noise of std 3 levels, independent per channel."""
    d = tmp_path_factory.mktemp('night')
    rng = np.random.default_rng(0)
    for i in range(6):
        rgb = np.array([20.0, 16.0, 12.0]) + 3.0 * rng.standard_normal((90, 120, 3))
        cv2.imwrite(str(d / f'{i}.png'), np.clip(np.rint(rgb), 0, 255).astype(np.uint8)[..., ::-1])
    return str(d)


def test_writes_json_and_png_with_the_known_statistics(night_frames, tmp_path, capsys):
    out = str(tmp_path / 'st.json')
    assert stats_tool.main([night_frames, '--out', out]) == 0
    with open(out) as f:
        d = json.load(f)
    np.testing.assert_allclose(d['mean'], np.array([20, 16, 12]) / 255, rtol=0.01)
    # std: 3 levels of noise plus the rounding's 1/12 level^2
    np.testing.assert_allclose(d['std'], np.sqrt(9 + 1 / 12) / 255, rtol=0.03)
    sig = [v for v in d['noise_curve']['sigma'] if v is not None]
    np.testing.assert_allclose(sig, np.sqrt(9 + 1 / 12) / 255, rtol=0.08)
    png = cv2.imread(str(tmp_path / 'st.png'))
    assert png is not None and png.shape[1] > png.shape[0] > 200
    assert 'image_stats: 6 frame(s)' in capsys.readouterr().out


def test_bad_counts_exit_2(night_frames, tmp_path, capsys):
    assert stats_tool.main([night_frames, '--out', str(tmp_path / 'x.json'),
                            '--max-frames', '0']) == 2
    assert 'max-frames' in capsys.readouterr().err
    assert not osp.exists(tmp_path / 'x.json')


def test_coco_to_night_calibrates_to_the_stats_json(tmp_path, capsys):
    """The stats JSON of 'night' frames made by a known ISP setting steers
    the converter's twins to those statistics (per-channel mean within 10 %,
    std within 15 %, computed here with numpy)."""
    root = str(tmp_path)
    toy.make_split(root, 'val', 6, seed=5)
    img_dir = osp.join(root, 'images', 'val')
    ann = osp.join(root, 'annotations', 'toy_val.json')
    known = dict(darkness='loguniform', darkness_range=(0.02, 0.08), black=0.002,
                 tint=(1.1, 1.0, 0.9), chroma_nr=9)
    night = tmp_path / 'target'
    night.mkdir()
    names = sorted(os.listdir(img_dir))
    target = []
    for i, n in enumerate(names):
        out, _ = isp.synthesize(cv2.imread(osp.join(img_dir, n)), 11, i,
                                channel_order='bgr', **known)
        cv2.imwrite(str(night / (n[:-4] + '.png')), out)
        target.append(out[..., ::-1])
    stats_json = str(tmp_path / 'target.json')
    assert stats_tool.main([str(night), '--out', stats_json, '--noise-bins', '8']) == 0
    out_dir = osp.join(root, 'night')
    rc = c2n.main(['--ann', ann, '--img-dir', img_dir, '--out-img-dir', out_dir,
                   '--out-ann', osp.join(root, 'night.json'), '--calibrate-to',
                   stats_json, '--calibrate-frames', '6', '--no-progress'])
    assert rc == 0
    assert 'calibrated to' in capsys.readouterr().out
    twins = [cv2.imread(osp.join(out_dir, n))[..., ::-1] for n in names]

    def mean_std(frames):
        px = np.concatenate([f.reshape(-1, 3) for f in frames]).astype(float) / 255
        return px.mean(0), px.std(0)
    (m, s), (tm, ts) = mean_std(twins), mean_std(target)
    assert np.all(np.abs(m / tm - 1) <= 0.10), (m, tm)
    assert np.all(np.abs(s / ts - 1) <= 0.15), (s, ts)
    with open(osp.join(root, 'night.json')) as f:
        info = json.load(f)['info']['night_synthesis']
    assert info['preset'] == 'arid' and info['calibration']['target_source'] == stats_json


def _degenerate(tmp_path, case):
    """A folder of one degenerate 'night' image."""
    rng = np.random.default_rng(4)
    img = {'2x2': rng.integers(0, 256, (2, 2, 3)),
           'flat64': np.full((64, 64, 3), 30),
           '3x3': rng.integers(0, 256, (3, 3, 3))}[case].astype(np.uint8)
    d = tmp_path / f'night_{case}'
    d.mkdir()
    cv2.imwrite(str(d / 'a.png'), img)
    return str(d)


DEGENERATE = [('2x2', 'a.png: the frame is 2x2 pixels; the noise estimator needs at least 3x3'),
              ('flat64', 'no texture: the std of channel(s) R, G, B is 0'),
              ('3x3', 'too few pixels: the fullest intensity bin of the noise curve holds')]


@pytest.mark.parametrize('case, why', DEGENERATE)
def test_degenerate_footage_is_refused_by_name(tmp_path, capsys, case, why):
    """Before: an IndexError traceback (2x2), exit 0 with meaningless stats
    (flat, 3x3). Now one line naming the rule, exit 2, nothing written."""
    d = _degenerate(tmp_path, case)
    out = str(tmp_path / 'st.json')
    assert stats_tool.main([d, '--out', out]) == 2
    err = capsys.readouterr().err
    assert err.startswith('image_stats: error: ') and why in err, err
    assert case != '3x3' or 'under the 2000 an estimate needs' in err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert not osp.exists(out)


@pytest.mark.parametrize('case, why', DEGENERATE)
def test_coco_to_night_refuses_degenerate_calibration_footage(tmp_path, capsys, case, why):
    """Before: IndexError (2x2), 'math domain error' (flat), a fit 'within:
    false' far off (3x3). Now the footage and its failed rule, before any
    image is converted."""
    root = str(tmp_path)
    toy.make_split(root, 'val', 2, seed=5)
    d = _degenerate(tmp_path, case)
    out_dir = osp.join(root, 'night')
    rc = c2n.main(['--ann', osp.join(root, 'annotations', 'toy_val.json'),
                   '--img-dir', osp.join(root, 'images', 'val'), '--out-img-dir', out_dir,
                   '--out-ann', osp.join(root, 'night.json'), '--calibrate-to', d,
                   '--calibrate-frames', '2', '--no-progress'])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f'coco_to_night: error: calibration to {d}: ' in err and why in err, err
    assert 'Traceback' not in err and not osp.exists(osp.join(root, 'night.json'))
