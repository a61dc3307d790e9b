"""`import lowlight_mm` registers every plugin module into the right registry."""
import os.path as osp

import pytest

import lowlight_mm
from helpers import ROOT

POSE_MODELS = ('FastPoseResNet', 'DUCNeck', 'SIKRHead', 'SIKRLoss')


def test_pose_side_names_are_in_mmpose_registries():
    from mmpose.registry import DATASETS, MODELS, TRANSFORMS
    for name in POSE_MODELS:
        assert MODELS.get(name) is not None, name
    assert TRANSFORMS.get('RandomLowLight') is not None
    assert DATASETS.get('CocoNightDataset') is not None
    # Pose-side modules do not leak into the action registries.
    from mmaction.registry import MODELS as ACTION_MODELS
    assert 'SIKRHead' not in ACTION_MODELS.module_dict


def test_action_side_names_are_in_mmaction_registries():
    from mmaction.registry import TRANSFORMS
    assert TRANSFORMS.get('KeypointScoreFilter') is not None
    from mmpose.registry import TRANSFORMS as POSE_TRANSFORMS
    assert 'KeypointScoreFilter' not in POSE_TRANSFORMS.module_dict


@pytest.mark.parametrize('name', ['pose/sikr_fastpose-r18_toy-128x96.py',
                                  'action/stgcn_toy5-keypoint-2d.py'])
def test_configs_with_custom_imports_build(name):
    from mmengine.config import Config
    from mmengine.registry import DefaultScope, init_default_scope
    cfg = Config.fromfile(osp.join(ROOT, 'configs', name))
    assert cfg.custom_imports == dict(imports=['lowlight_mm'], allow_failed_imports=False)
    init_default_scope(cfg.default_scope)
    if cfg.default_scope == 'mmpose':
        from mmpose.registry import MODELS
    else:
        from mmaction.registry import MODELS
    model = MODELS.build(cfg.model)
    assert DefaultScope.get_current_instance().scope_name == cfg.default_scope
    if cfg.default_scope == 'mmpose':
        assert type(model.head).__name__ == 'SIKRHead'
        assert type(model.backbone).__name__ == 'FastPoseResNet'
    else:
        assert type(model).__name__ == 'RecognizerGCN'


def test_bad_custom_import_fails_loudly(tmp_path):
    from mmengine.config import Config
    cfg_file = tmp_path / 'cfg.py'
    cfg_file.write_text("custom_imports = dict(imports=['lowlight_mm_nope'], "
                        "allow_failed_imports=False)\n")
    with pytest.raises(ImportError):
        Config.fromfile(str(cfg_file))


def test_shipped_configs_are_found_by_name():
    path = lowlight_mm.get_config_path('pose/td-hm_res18_toy-128x96.py')
    assert osp.samefile(path, osp.join(ROOT, 'configs/pose/td-hm_res18_toy-128x96.py'))
    with pytest.raises(FileNotFoundError, match='ships no config'):
        lowlight_mm.get_config_path('pose/nope.py')


def _fresh_python(code):
    """Run ``code`` in a fresh interpreter (registration state is per process)."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, '-W', 'ignore', '-c', code], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_registration_is_lazy_and_resolves_on_first_lookup():
    out = _fresh_python(
        'import sys, lowlight_mm\n'
        'heavy = ["mmpose.models", "mmpose.datasets", "mmaction.models",\n'
        '         "lowlight_mm.models", "lowlight_mm.datasets"]\n'
        'print("before", [m for m in heavy if m in sys.modules])\n'
        'from mmpose.registry import MODELS, DATASETS, TRANSFORMS\n'
        'from mmaction.registry import TRANSFORMS as ATRANSFORMS\n'
        'from lowlight_mm.models import SIKRHead\n'
        'assert MODELS.get("SIKRHead") is SIKRHead\n'
        'assert "CocoNightDataset" in DATASETS and "RandomLowLight" in TRANSFORMS\n'
        'assert "KeypointScoreFilter" in ATRANSFORMS\n'
        'assert "mmpose.models" in sys.modules  # upstream modules still come first\n'
        'print("ok")\n')
    assert 'before []' in out and 'ok' in out


def test_registry_already_imported_gets_plugin_modules_at_once():
    out = _fresh_python(
        'import sys\n'
        'from mmpose.registry import MODELS\n'
        'assert MODELS.get("HeatmapHead") is not None  # imports its locations\n'
        'import lowlight_mm\n'
        'assert "SIKRHead" in MODELS.module_dict\n'
        'print("ok")\n')
    assert 'ok' in out


def test_bf16_wrapper_lives_in_the_root_registry_and_both_stacks_find_it():
    out = _fresh_python(
        'import sys, lowlight_mm\n'
        'from mmengine.registry import OPTIM_WRAPPERS as ROOT\n'
        'from mmpose.registry import OPTIM_WRAPPERS as P\n'
        'from mmaction.registry import OPTIM_WRAPPERS as A\n'
        'cls = P.get("BF16OptimWrapper")\n'
        'assert cls is not None and A.get("BF16OptimWrapper") is cls\n'
        'assert ROOT.module_dict["BF16OptimWrapper"] is cls\n'
        'assert "BF16OptimWrapper" not in P.module_dict and "BF16OptimWrapper" not in A.module_dict\n'
        'print("ok")\n')
    assert 'ok' in out


def test_pure_subpackages_import_neither_torch_nor_the_mm_stack():
    # The bridge and the thresholds are documented torch-free: a user fitting a
    # threshold or converting AlphaPose JSON needs no deep-learning stack.
    out = _fresh_python(
        'import sys\n'
        'import lowlight_mm.bridge, lowlight_mm.thresholds, lowlight_mm.utils, lowlight_mm.testing\n'
        'import lowlight_mm.social\n'
        'import lowlight_mm.datasets.toy, lowlight_mm.datasets.toy_actions\n'
        'heavy = sorted(m for m in sys.modules if m.split(".")[0] in\n'
        '               ("torch", "mmengine", "mmcv", "mmpose", "mmaction", "mmdet"))\n'
        'print("heavy", heavy)\n')
    assert 'heavy []' in out, out


def test_registration_leaves_other_registries_locations_alone():
    from mmengine.registry import MODELS as ROOT_MODELS
    from mmpose.registry import LOOPS, MODELS
    assert 'lowlight_mm.models' in MODELS._locations or 'SIKRHead' in MODELS.module_dict
    for registry in (ROOT_MODELS, LOOPS):
        assert not any(loc.startswith('lowlight_mm') for loc in registry._locations)


def test_subpackages_are_attributes():
    assert lowlight_mm.bridge.read_alphapose is not None
    assert lowlight_mm.thresholds.fit_threshold is not None
    with pytest.raises(AttributeError, match='no attribute'):
        lowlight_mm.nope


def test_every_registered_plugin_class_is_reachable_lazily():
    """Importing every lowlight_mm module after the lazy lookups registers
    nothing new: each register_module call sits in a REGISTRATIONS location."""
    out = _fresh_python(
        'import importlib, pkgutil, lowlight_mm\n'
        'from mmengine.registry import Registry\n'
        'import mmengine.registry as E, mmpose.registry as P, mmaction.registry as A\n'
        'for mod, name, _ in lowlight_mm.REGISTRATIONS:\n'
        '    getattr(importlib.import_module(mod), name).get("NoSuchModule")\n'
        'regs = [v for m in (E, P, A) for v in vars(m).values() if isinstance(v, Registry)]\n'
        'before = {id(r): set(r.module_dict) for r in regs}\n'
        'for m in pkgutil.walk_packages(lowlight_mm.__path__, "lowlight_mm."):\n'
        '    importlib.import_module(m.name)\n'
        'missed = [(r.scope, r.name, k) for r in regs for k in set(r.module_dict) - before[id(r)]\n'
        '          if getattr(r.module_dict[k], "__module__", "").startswith("lowlight_mm")]\n'
        'print("missed", sorted(missed))\n')
    assert 'missed []' in out, out
