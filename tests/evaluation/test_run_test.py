"""lowlight_mm.evaluation.run_test.apply_test_args: what tools/test.py's options do to a config."""
import pytest
from mmengine.config import Config

from lowlight_mm.evaluation.run_test import apply_test_args


def test_options_then_dump_then_defaults():
    cfg = Config(dict(test_evaluator=dict(type='AccMetric'), a=dict(b=1)))
    apply_test_args(cfg, 'ck.pth', config_path='configs/x/my_cfg.py',
                    cfg_options={'a.b': 2, 'test_evaluator.type': 'PerClassAccMetric'},
                    dump='p.pkl')
    assert cfg.a.b == 2 and cfg.load_from == 'ck.pth' and cfg.launcher == 'none'
    # --cfg-options reach the evaluator before --dump turns it into a list
    assert [e['type'] for e in cfg.test_evaluator] == ['PerClassAccMetric', 'DumpResults']
    assert cfg.test_evaluator[1]['out_file_path'] == 'p.pkl'
    assert cfg.work_dir == './work_dirs/my_cfg'
    cfg2 = Config(dict(test_evaluator=[dict(type='AccMetric')], work_dir='w'))
    apply_test_args(cfg2, 'ck.pth')
    assert cfg2.work_dir == 'w' and len(cfg2.test_evaluator) == 1
    with pytest.raises(ValueError, match='must name a .pkl'):
        apply_test_args(Config(dict(test_evaluator=[])), 'ck.pth', dump='p.json')

