"""compat.py: the mmaction2 DRN placeholder and weights-only checkpoint loading."""
import os
import os.path as osp
import pickle
import subprocess
import sys

import pytest
import torch
from torch import nn

import lowlight_mm  # noqa: F401
from lowlight_mm import compat


def test_mmaction_models_imports_and_drn_fails_clearly():
    import mmaction.models  # noqa: F401  (fails without the placeholder)
    from mmaction.registry import MODELS
    from mmengine.registry import DefaultScope

    # In mmaction's scope, whatever scope another test left current.
    with DefaultScope.overwrite_default_scope('mmaction'):
        with pytest.raises(compat.MissingUpstreamModuleError, match='localizers/drn'):
            MODELS.build(dict(type='DRN'))


def test_drn_placeholder_only_where_the_module_is_missing(tmp_path):
    # The placeholder is installed because this mmaction2 release lacks the file.
    root = compat._mmaction_dir()
    assert not osp.exists(osp.join(root, 'models', 'localizers', 'drn', 'drn.py'))
    mod = sys.modules['mmaction.models.localizers.drn.drn']
    assert getattr(mod, '__lowlight_mm_placeholder__', False)
    # Calling it again is a no-op, not a second registration.
    assert compat.install_drn_placeholder() is False


def _make_runner(work_dir, max_epochs, **kwargs):
    from mmengine.model import BaseModel
    from mmengine.runner import Runner
    from torch.utils.data import DataLoader, TensorDataset

    class Net(BaseModel):
        def __init__(self):
            super().__init__()
            self.fc = nn.Linear(2, 1)

        def forward(self, x, y, mode='loss'):
            return dict(loss=((self.fc(x) - y) ** 2).mean())

    data = TensorDataset(torch.randn(16, 2), torch.randn(16, 1))
    loader = DataLoader(data, batch_size=4, collate_fn=lambda b: dict(
        x=torch.stack([s[0] for s in b]), y=torch.stack([s[1] for s in b])))
    return Runner(
        model=Net(), work_dir=str(work_dir), train_dataloader=loader,
        optim_wrapper=dict(optimizer=dict(type='SGD', lr=0.01)),
        train_cfg=dict(by_epoch=True, max_epochs=max_epochs),
        default_hooks=dict(checkpoint=dict(type='CheckpointHook', interval=1)),
        # a name per work dir: mmengine hands a second Runner the visualizer (and
        # save_dir) made under the same name, and the default name is to the second
        default_scope='mmengine', experiment_name=osp.basename(str(work_dir)), **kwargs)


@pytest.fixture(scope='module')
def runner_checkpoint(tmp_path_factory):
    work = tmp_path_factory.mktemp('ckpt')
    runner = _make_runner(work, max_epochs=1)
    runner.train()
    path = osp.join(work, 'epoch_1.pth')
    assert osp.isfile(path)
    return path


def test_runner_checkpoint_needs_the_allowlist(runner_checkpoint):
    # In a fresh interpreter without lowlight_mm, torch's weights-only default
    # refuses mmengine's own checkpoint: the work-around is really needed.
    code = ('import torch, sys\n'
            f'try:\n    torch.load({runner_checkpoint!r})\n'
            'except Exception as e:\n    print(type(e).__name__); sys.exit(3)\n')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert res.returncode == 3, res.stdout + res.stderr
    assert 'UnpicklingError' in res.stdout


@pytest.mark.parametrize('imports', ['lowlight_mm, mmengine, torch',
                                     'mmengine, torch, lowlight_mm'])
def test_runner_checkpoint_loads_in_a_fresh_process(runner_checkpoint, imports):
    # No HistoryBuffer exists yet there: the allowlist must not depend on one.
    # It is installed when mmengine is imported (import lowlight_mm stays
    # torch-free), in either order of the two imports.
    code = (f'import {imports}\n'
            f'ckpt = torch.load({runner_checkpoint!r})\n'
            'print(sorted(ckpt["message_hub"]["log_scalars"])[:1])\n')
    res = subprocess.run([sys.executable, '-W', 'ignore', '-c', code],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert 'train/' in res.stdout


def test_runner_checkpoint_loads_weights_only(runner_checkpoint):
    from mmengine.runner import load_checkpoint
    ckpt = torch.load(runner_checkpoint, weights_only=True)
    assert 'message_hub' in ckpt and 'state_dict' in ckpt
    net = _make_runner(osp.dirname(runner_checkpoint) + '_x', 1).model
    load_checkpoint(net, runner_checkpoint)
    assert torch.equal(net.fc.weight, ckpt['state_dict']['fc.weight'])


def test_resume_from_runner_checkpoint(runner_checkpoint, tmp_path):
    runner = _make_runner(tmp_path, max_epochs=2, resume=True, load_from=runner_checkpoint)
    runner.train()
    assert runner.epoch == 2
    assert osp.isfile(tmp_path / 'epoch_2.pth')


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f'touch {self.marker}',))


def test_malicious_pickle_is_refused_and_never_runs(tmp_path):
    from mmengine.runner import load_checkpoint
    marker = tmp_path / 'pwned'
    path = tmp_path / 'evil.pth'
    torch.save({'state_dict': {}, 'meta': _Payload(marker)}, path)
    with pytest.raises(pickle.UnpicklingError, match='system'):
        torch.load(path)
    with pytest.raises(pickle.UnpicklingError):
        load_checkpoint(nn.Linear(2, 1), str(path))
    assert not marker.exists()


class _AttrChain:
    """A pickle that walks from an allowlisted class towards its globals."""

    def __reduce__(self):
        from mmengine.logging.history_buffer import HistoryBuffer
        return (getattr, (HistoryBuffer, '__init__'))


def test_getattr_in_checkpoints_is_restricted_to_history_buffer(tmp_path):
    path = tmp_path / 'chain.pth'
    torch.save({'meta': _AttrChain()}, path)
    with pytest.raises(pickle.UnpicklingError, match='refused getattr'):
        torch.load(path)
    assert getattr not in compat.CHECKPOINT_SAFE_GLOBALS


@pytest.mark.parametrize('module,owner,attr,kind', compat.MMENGINE_PRIVATES,
                         ids=[f'{o}.{a}' for _, o, a, _ in compat.MMENGINE_PRIVATES])
def test_mmengine_private_attributes_are_as_compat_expects(module, owner, attr, kind):
    import importlib

    import mmengine
    obj = getattr(importlib.import_module(module), owner)
    assert hasattr(obj, attr), (
        f'mmengine {mmengine.__version__} has no {module}.{owner}.{attr}; '
        'lowlight_mm.compat relies on it')
    assert isinstance(getattr(obj, attr), kind), (
        f'mmengine {mmengine.__version__}: {module}.{owner}.{attr} is a '
        f'{type(getattr(obj, attr)).__name__}, not a {kind.__name__}; lowlight_mm.compat relies on it')
    assert compat.mmengine_privates_problems() == []


def test_the_privates_table_names_what_the_code_touches():
    # Hand-listed: the attributes read or written by compat's functions.
    assert {(o, a) for _, o, a, _ in compat.MMENGINE_PRIVATES} == {
        ('MODELS', '_imported'), ('MODELS', '_locations'), ('CheckpointLoader', '_schemes'),
        ('HistoryBuffer', '_statistics_methods')}


def test_mmengine_privates_problems_names_a_missing_or_changed_attribute(monkeypatch):
    monkeypatch.setattr(compat, 'MMENGINE_PRIVATES', (
        ('mmengine.registry', 'MODELS', '_no_such_attribute', bool),
        ('mmengine.registry', 'MODELS', '_locations', dict)))
    assert compat.mmengine_privates_problems() == [
        'mmengine.registry.MODELS._no_such_attribute: missing in this mmengine; '
        'lowlight_mm.compat relies on it',
        'mmengine.registry.MODELS._locations: a list, not a dict; '
        'lowlight_mm.compat relies on it']


def test_add_registry_location_and_checkpoint_scheme_loader():
    from mmengine.registry import Registry
    from mmengine.runner.checkpoint import CheckpointLoader
    shared = []
    reg = Registry('lowlight_mm_test', locations=shared)
    compat.add_registry_location(reg, 'lowlight_mm.bridge')
    compat.add_registry_location(reg, 'lowlight_mm.bridge')  # once only
    assert reg._locations == ['lowlight_mm.bridge'] and shared == []
    loader = compat.checkpoint_scheme_loader('')
    assert loader is CheckpointLoader._schemes['']
    assert compat.checkpoint_scheme_loader('no-such-scheme://') is None


def test_numpys_inv_gufunc_is_there_and_is_np_linalg_inv():
    import numpy as np
    inv = compat.numpy_inv_gufunc()
    assert inv is not None, (f'numpy {np.__version__} has no numpy.linalg._umath_linalg.inv; '
                             'lowlight_mm.compat item 7 relies on it')
    m = np.array([[2.0, 1.0, 0.5], [0.3, 1.7, 0.2], [0.1, 0.4, 1.1]])
    assert np.array_equal(inv(m, signature='d->d'), np.linalg.inv(m))
