"""convert_coco_to_night from Python, and the one backend interface."""
import json
import os.path as osp

import cv2
import numpy as np
import pytest
import torch

from lowlight_mm.datasets import toy
from lowlight_mm.lowlight import isp
from lowlight_mm.lowlight.night_backends import (BACKENDS, CycleGANTurboBackend,
                                           ISPBackend, NightBackend,
                                           UnknownBackendError, backend_settings,
                                           build_backend)
from lowlight_mm.lowlight.convert import (NightConversionError,
                                          convert_coco_to_night, parse_ranges)
from lowlight_mm.utils.cli import InputError


@pytest.fixture(scope='module')
def split(tmp_path_factory):
    root = str(tmp_path_factory.mktemp('conv'))
    coco = toy.make_split(root, 'train', 5, seed=3)
    # One image that cannot be read: a partial result.
    coco['images'].append(dict(id=99, file_name='missing.png', width=8, height=8))
    ann = osp.join(root, 'annotations', 'with_missing.json')
    with open(ann, 'w') as f:
        json.dump(coco, f)
    return dict(root=root, ann=ann, img_dir=osp.join(root, 'images', 'train'),
                coco=coco)


def _same_jpeg(path, img):
    """The file holds exactly ``img`` encoded as JPEG at quality 95 (the toy
    images are JPEG; the encoder is deterministic)."""
    ok, buf = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    with open(path, 'rb') as f:
        return ok and f.read() == buf.tobytes()


def test_python_call_with_the_isp_backend(split, tmp_path):
    out_img = str(tmp_path / 'night')
    lines = []
    res = convert_coco_to_night(split['ann'], split['img_dir'],
                                str(tmp_path / 'night.json'), out_img,
                                backend='isp', backend_cfg=dict(preset='mild'),
                                seed=5, progress=False, log=lines.append)
    assert res.finalised and res.n_ok == 5 and not res.complete
    assert [r['file_name'] for r in res.failed] == ['missing.png']
    assert res.failed[0]['reason'] == 'missing file'
    assert any('5 image(s) converted, 1 failed' in line for line in lines)
    for im in split['coco']['images'][:5]:
        day = cv2.imread(osp.join(split['img_dir'], im['file_name']))
        # Independently: the ISP chain itself on the decoded image, seeded by
        # (seed, image id), in cv2's BGR order.
        expected, _ = isp.synthesize(day, 5, im['id'], preset='mild',
                                     channel_order='bgr')
        assert _same_jpeg(osp.join(out_img, im['file_name']), expected)
    with open(tmp_path / 'night.json') as f:
        info = json.load(f)['info']['night_synthesis']
    assert info['backend'] == 'isp' and info['seed'] == 5
    assert info['backend_settings']['preset'] == 'mild'
    assert info['ranges']['darkness_range'] == list(isp.PRESETS['mild']['darkness_range'])


class Halve:
    """A user-defined backend: the interface, no ISP."""

    name = 'halve'
    batch_size = 2
    parallel = False

    def __init__(self):
        self.batches = []

    def settings(self):
        return dict(backend=self.name, factor=0.5)

    def __call__(self, img_bgr, key):
        return self.batch([img_bgr], [key])[0]

    def batch(self, imgs_bgr, keys):
        self.batches.append(list(keys))
        return [(img // 2, dict(key=key)) for img, key in zip(imgs_bgr, keys)]


def test_a_rerun_removes_only_the_temporaries_of_dead_writers(split, tmp_path):
    # Another shard converting into the same folder holds a temporary in flight: it
    # must survive this run's clean-up; a killed run's leftover must not.
    import socket
    import subprocess
    import sys

    from lowlight_mm.lowlight import twin
    out_img = tmp_path / 'night'
    out_img.mkdir()
    dead = subprocess.Popen([sys.executable, '-c', 'pass'])
    dead.wait()
    live = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    try:
        host = socket.gethostname()
        live_tmp = out_img / f'{twin.TMP_PREFIX}{live.pid}@{host}~abc.jpg'
        dead_tmp = out_img / f'{twin.TMP_PREFIX}{dead.pid}@{host}~abc.jpg'
        live_tmp.write_bytes(b'in flight')
        dead_tmp.write_bytes(b'left by a killed run')
        convert_coco_to_night(split['ann'], split['img_dir'], str(tmp_path / 'n.json'),
                              str(out_img), backend='isp', seed=5, progress=False,
                              log=lambda *a: None, limit=1)
        assert live_tmp.read_bytes() == b'in flight'
        assert not dead_tmp.exists()
    finally:
        live.kill()
        live.wait()


def test_any_backend_instance_and_its_batches(split, tmp_path):
    b = Halve()
    assert isinstance(b, NightBackend)
    out_img = str(tmp_path / 'half')
    res = convert_coco_to_night(split['ann'], split['img_dir'],
                                str(tmp_path / 'half.json'), out_img, backend=b,
                                progress=False, log=None)
    ids = [im['id'] for im in split['coco']['images']]
    # Batches of two readable images; the unreadable one is left out.
    assert b.batches == [ids[0:2], ids[2:4], ids[4:5]]
    assert res.n_ok == 5
    for im in split['coco']['images'][:5]:
        day = cv2.imread(osp.join(split['img_dir'], im['file_name']))
        assert _same_jpeg(osp.join(out_img, im['file_name']), day // 2)
    with open(osp.join(out_img, 'manifest.jsonl')) as f:
        man = [json.loads(line) for line in f]
    assert [m['params'] for m in man] == [dict(key=i) for i in ids[:5]]


def test_bad_input_raises_input_errors(split, tmp_path):
    with pytest.raises(NightConversionError, match='annotation file not found'):
        convert_coco_to_night(str(tmp_path / 'none.json'), split['img_dir'],
                              str(tmp_path / 'o.json'), str(tmp_path / 'o'))
    with pytest.raises(NightConversionError, match='must differ from the input'):
        convert_coco_to_night(split['ann'], split['img_dir'], split['ann'],
                              str(tmp_path / 'o'))
    with pytest.raises(InputError, match='unknown night-synthesis backend'):
        convert_coco_to_night(split['ann'], split['img_dir'],
                              str(tmp_path / 'o.json'), str(tmp_path / 'o'),
                              backend='gan')
    assert issubclass(NightConversionError, InputError)
    assert issubclass(UnknownBackendError, InputError)


def test_parse_ranges_of_the_command_line():
    assert parse_ranges(None) == {} and parse_ranges('') == {}
    assert parse_ranges('{"darkness_range": [0.02, 0.2]}') == {'darkness_range': [0.02, 0.2]}
    with pytest.raises(NightConversionError, match='--ranges is not valid JSON'):
        parse_ranges('{"darkness_range": [0.02,')
    with pytest.raises(NightConversionError, match='--ranges must be a JSON object'):
        parse_ranges('[0.02, 0.2]')


class StandIn(torch.nn.Module):
    def forward(self, x_t, direction=None, caption=None):
        return x_t * 0.5 - 0.5


def test_build_backend_and_settings_without_building():
    assert sorted(BACKENDS) == ['cyclegan_turbo', 'isp']
    b = build_backend('isp', seed=3, preset='dark')
    assert isinstance(b, ISPBackend) and isinstance(b, NightBackend)
    assert b.settings() == backend_settings('isp', seed=3, preset='dark')
    img = np.random.default_rng(0).integers(0, 256, (16, 20, 3), dtype=np.uint8)
    out, params = b(img, 42)
    exp, exp_params = isp.synthesize(img, 3, 42, preset='dark', channel_order='bgr')
    assert np.array_equal(out, exp) and params == exp_params
    with pytest.raises(InputError, match='unknown low-light preset'):
        build_backend('isp', preset='night')

    c = build_backend('cyclegan_turbo', seed=1, model=StandIn(), device='cpu',
                      size=32, batch_size=3)
    assert isinstance(c, CycleGANTurboBackend) and c.batch_size == 3
    assert c.settings() == backend_settings('cyclegan_turbo', seed=1, size=32,
                                            batch_size=3, device='cuda',
                                            repo='/not/needed')
    outs = c.batch([np.full((10, 12, 3), 200, np.uint8)] * 2, [1, 2])
    assert [o.shape for o, _ in outs] == [(10, 12, 3)] * 2
    assert np.abs(outs[0][0].astype(int) - 100).max() <= 1  # brightness x 0.5
    assert outs[0][1] == c.settings()


def test_workers_share_a_noise_pool_built_before_they_fork(split, tmp_path, monkeypatch):
    # the parent builds the pool right before forking its workers (each would
    # build its own 16 MB copy otherwise); the twins are the same
    monkeypatch.setattr(isp, '_POOL', [])
    res = convert_coco_to_night(split['ann'], split['img_dir'], str(tmp_path / 'n.json'),
                                str(tmp_path / 'night'), backend='isp', seed=5, workers=2,
                                progress=False, log=lambda s: None)
    assert res.n_ok == 5
    assert len(isp._POOL) == 2 and isp._POOL[0].size == isp._POOL_SIZE
    for im in split['coco']['images'][:5]:
        day = cv2.imread(osp.join(split['img_dir'], im['file_name']))
        expected, _ = isp.synthesize(day, 5, im['id'], channel_order='bgr')
        assert _same_jpeg(osp.join(str(tmp_path / 'night'), im['file_name']), expected)


def test_workers_start_after_opencv_ran_threads_in_this_process(split, tmp_path):
    # compat item 8: a child forked while OpenCV's thread pool runs hangs in
    # cv2.setNumThreads; in a fresh process (a hang stops at the timeout,
    # not the suite) a large blur runs the pool first, then 2 workers convert
    code = f"""
import cv2, numpy as np
from lowlight_mm.lowlight.convert import convert_coco_to_night
cv2.setNumThreads(2)
big = np.random.default_rng(0).integers(0, 255, (1500, 1500, 3)).astype(np.uint8)
cv2.GaussianBlur(big, (0, 0), 3); cv2.resize(big, (2500, 2500))
n = cv2.getNumThreads()
res = convert_coco_to_night({split['ann']!r}, {split['img_dir']!r}, {str(tmp_path / 'n.json')!r},
                            {str(tmp_path / 'night')!r}, seed=5, workers=2, progress=False,
                            log=lambda s: None)
print(res.n_ok, n, cv2.getNumThreads())
"""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    assert out == ['5', '2', '2']  # all converted; the caller's thread count back
