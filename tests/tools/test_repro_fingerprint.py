"""repro_fingerprint.py: hashes of the data and weights two machines compare."""
import hashlib
import json
import os.path as osp

import numpy as np
import torch

from helpers import ROOT, load_tool

TOOL = load_tool('misc/repro_fingerprint.py')


def _sha(arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def test_hashes_are_those_of_the_data_and_weights(tmp_path, monkeypatch, capsys):
    from mmengine.config import Config
    from mmengine.registry import init_default_scope
    from mmpose.registry import MODELS
    from lowlight_mm.datasets import toy
    from lowlight_mm.lowlight import isp
    monkeypatch.chdir(ROOT)
    out = tmp_path / 'fp.json'
    assert TOOL.main(['--images', '3', '--steps', '0', '--out', str(out)]) == 0
    doc = json.loads(out.read_text())
    imgs = [toy.render_image(0, i).image for i in range(3)]
    assert doc['toy_images'] == _sha(imgs)
    assert doc['night_twins'] == _sha(
        [isp.synthesize(im, 0, i, preset='arid15', channel_order='bgr')[0]
         for i, im in enumerate(imgs)])
    # no step: the weights of the model as built from seed 0
    init_default_scope('mmpose')
    torch.manual_seed(0)
    model = MODELS.build(Config.fromfile(TOOL.DEFAULT_CONFIG).model)
    assert doc['train_steps'] == _sha([v.detach().numpy() for _, v in
                                       sorted(model.state_dict().items())])
    assert doc['cpu']['torch_capability'] == torch.backends.cpu.get_cpu_capability()
    # one step moves the weights; a second run of it gives the same hash
    runs = []
    capsys.readouterr()
    for _ in range(2):
        assert TOOL.main(['--images', '1', '--steps', '1']) == 0
        runs.append(json.loads(capsys.readouterr().out)['train_steps'])
    assert runs[0] == runs[1] != doc['train_steps']


def test_the_callers_threads_random_state_and_scope_are_kept():
    from mmengine.registry import DefaultScope
    from lowlight_mm.evaluation.repro import model_hashes
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        torch.manual_seed(123)
        expected = torch.rand(3)  # the draw after seed 123, without the call between
        torch.manual_seed(123)
        with DefaultScope.overwrite_default_scope('mmaction'):
            model_hashes(osp.join(ROOT, TOOL.DEFAULT_CONFIG), 0)
            assert DefaultScope.get_current_instance().scope_name == 'mmaction'
        assert torch.get_num_threads() == 2
        assert torch.equal(torch.rand(3), expected)
    finally:
        torch.set_num_threads(threads)
