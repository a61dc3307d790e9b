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
