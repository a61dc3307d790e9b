"""run_demo: stage selection, --skip-train, dry runs, and the report's schema."""
import json

import pytest

from helpers import load_tool

demo = load_tool('demo/run_demo.py')
from lowlight_mm.evaluation import demo_report  # noqa: E402


def _args(*argv):
    return demo.parse_args(list(argv))


def test_stage_selection_keeps_the_pipeline_order(tmp_path):
    args = _args('--work-dir', str(tmp_path), '--stage', 'report', 'world', 'table1')
    assert demo.selected_stages(args, demo.Demo(args)) == ['world', 'table1', 'report']
    args = _args('--work-dir', str(tmp_path))
    assert demo.selected_stages(args, demo.Demo(args)) == list(demo.STAGES)


def test_skip_train_needs_and_reuses_checkpoints(tmp_path):
    args = _args('--work-dir', str(tmp_path), '--skip-train')
    d = demo.Demo(args)
    with pytest.raises(demo.CLIError, match='train_mb'):
        demo.selected_stages(args, d)
    for sub in ('pose/M_b', 'pose/M_a', 'action'):
        (tmp_path / sub).mkdir(parents=True)
        (tmp_path / sub / 'iter_5.pth').write_bytes(b'x')
    stages = demo.selected_stages(args, d)
    assert not set(stages) & set(demo.TRAIN_STAGES)
    assert stages[0] == 'world' and stages[-1] == 'report'
    assert d.pose_ckpt('M_a').endswith('pose/M_a/iter_5.pth')


def test_dry_run_prints_every_tool_once_and_writes_nothing(tmp_path, capsys):
    wd = tmp_path / 'wd'
    for sub in ('pose/M_b', 'pose/M_a', 'action'):
        (wd / sub).mkdir(parents=True)
        (wd / sub / 'epoch_1.pth').write_bytes(b'x')
    assert demo.main(['--work-dir', str(wd), '--dry-run']) == 0
    out = capsys.readouterr().out
    for tool in ('make_toy_coco.py', 'coco_to_night.py', 'tools/train.py', 'tools/test.py',
                 'pose_ap_bootstrap.py', 'make_toy_videos.py', 'extract_poses.py',
                 'score_histogram.py', 'threshold_sweep.py', 'compare_pipelines.py'):
        assert tool in out, tool
    assert out.count('extract_poses.py') == 6  # M_b x 4 sets, M_a x 2 dark sets
    assert '[13/13] report' in out
    assert not (wd / 'report.json').exists() and not (wd / 'logs').exists()


def test_report_json_has_exactly_the_issue_schema(tmp_path):
    wd = tmp_path
    (wd / 'pose' / 'M_b' / 'test').mkdir(parents=True)
    (wd / 'pose' / 'M_a' / 'test').mkdir(parents=True)
    json.dump({'coco/AP': 0.5, 'coco-night/AP': 0.2},
              open(wd / 'pose/M_b/test/metrics.json', 'w'))
    json.dump({'coco/AP': 0.52, 'coco-night/AP': 0.3},
              open(wd / 'pose/M_a/test/metrics.json', 'w'))
    json.dump({'diff': 0.1, 'ci95': [0.05, 0.15]}, open(wd / 'pose/night_gain.json', 'w'))
    (wd / 'table1').mkdir()
    rows = [dict(model=m, method=k, threshold=None if k == 'none' else 0.4 + i / 10,
                 val_top1=0.5 + i / 20, test_top1=0.6 if k == 'otsu' else None,
                 chosen=k == 'otsu')
            for m in ('M_b', 'M_a') for i, k in enumerate(('none', 'otsu', 'gmm', 'wmm'))]
    json.dump(dict(table=rows), open(wd / 'table1/table1.json', 'w'))
    (wd / 'compare').mkdir()
    conf = [[1, 0, 0, 0, 0]] * 5
    json.dump(dict(n_clips=10, accuracy=dict(M_b=0.4, M_a=0.6),
                   mcnemar=dict(b=1, c=3, p_value=0.625),
                   difference=dict(low=-0.1, high=0.5), confusion=dict(M_b=conf, M_a=conf)),
              open(wd / 'compare/compare.json', 'w'))
    doc = demo_report.write_report(str(wd), dict(timings=dict(world=1.0, report=0.0)))
    got = json.load(open(wd / 'report.json'))
    assert got == doc
    assert set(got) == {'pose', 'thresholds', 'action', 'significance', 'wall_s'}
    assert set(got['pose']) == {'M_b', 'M_a', 'night_gain'}
    assert got['pose']['M_a'] == {'day': {'AP': 0.52}, 'night': {'AP': 0.3}}
    assert got['pose']['night_gain'] == {'AP': 0.1, 'ci95': [0.05, 0.15]}
    assert set(got['thresholds']['M_b']) == {'none', 'otsu', 'gmm', 'wmm'}
    assert got['thresholds']['M_b']['none'] == {'threshold': 0.0, 'val_top1': 0.5}
    assert set(got['action']) == {'well_lit_top1', 'classes', 'M_b', 'M_a'}
    assert got['action']['classes'] == ['drink', 'jump', 'pickup', 'sit down', 'stand up']
    assert set(got['action']['M_b']) == {'method', 'threshold', 'test_top1', 'confusion',
                                         'predictions'}
    assert got['action']['M_a']['method'] == 'otsu' and got['action']['M_a']['test_top1'] == 0.6
    assert got['significance'] == dict(n=10, b=1, c=3, mcnemar_p=0.625,
                                       diff=pytest.approx(0.2), ci95=[-0.1, 0.5])
    assert got['wall_s'] == 1.0
    md = (wd / 'REPORT.md').read_text()
    assert '42.63%' in md and '**paper**' in md
    verdicts = {c.split('.')[0]: ok for c, ok, _ in demo_report.claims(got)}
    assert verdicts['1'] is True and verdicts['5'] is False  # p = 0.625: not significant
