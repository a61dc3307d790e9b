"""A checkpoint's meta.cfg read as data: mmengine's reading of the same text is the peer."""
import glob
import os.path as osp

import pytest
import torch

from helpers import ROOT
from lowlight_mm.utils.config_text import literal_config


@pytest.mark.parametrize('path', sorted(glob.glob(osp.join(ROOT, 'checkpoints', '*.pth'))))
def test_published_meta_cfg_equals_mmengines_reading(path):
    from mmengine.config import Config
    text = torch.load(path, map_location='cpu', weights_only=False)['meta']['cfg']
    ours = Config(literal_config(text)).to_dict()
    assert ours == Config.fromstring(text, '.py').to_dict()
    assert ours['model']['type'] in ('TopdownPoseEstimator', 'RecognizerGCN')


def test_plain_values_by_hand():
    text = ("a = dict(b=[1, -2.5, (3, 'x')], c={'k': None}, d=True)\n"
            "e = -7\n"
            "f = 'done'\n")
    assert literal_config(text) == dict(a=dict(b=[1, -2.5, (3, 'x')], c={'k': None}, d=True),
                                        e=-7, f='done')


@pytest.mark.parametrize('text, where', [
    ("import os\n", 'line 1: Import statement'),
    ("a = 1\nmodel = dict(type=__import__('os').system('touch {mark}'))\n", 'line 2: model'),
    ("x = open('{mark}', 'w')\n", 'line 1: x'),
    ("base = dict(a=1)\nm = dict(**base)\n", '** unpacking'),
    ("m = {{**dict(a=1)}}\n", '** unpacking'),
    ("m = os.path\n", 'Attribute is not plain data'),
    ("m = inf\n", 'Name is not plain data'),
    ("a, b = 1, 2\n", 'not "name = value"'),
    ("m = dict(a=1\n", 'not Python'),
])
def test_anything_but_data_is_refused_and_nothing_runs(text, where, tmp_path):
    mark = tmp_path / 'ran'
    with pytest.raises(ValueError, match=where.replace('*', r'\*')):
        literal_config(text.format(mark=mark))
    assert not mark.exists()


def test_custom_imports_are_read_not_imported(tmp_path, monkeypatch):
    # mmengine imports custom_imports while reading; a missing module fails there
    import tempfile
    from mmengine.config import Config
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))  # fromstring leaves its file then
    text = "custom_imports = dict(imports=['no_such_module_here'], allow_failed_imports=False)\n"
    with pytest.raises(ImportError):
        Config.fromstring(text, '.py')
    assert literal_config(text)['custom_imports']['imports'] == ['no_such_module_here']


def test_not_text():
    with pytest.raises(ValueError, match='a bytes, not text'):
        literal_config(b'a = 1')
