"""run_demo: stage selection, the zoo and --train runs, --skip-train, dry runs, the report."""
import hashlib
import json
import os.path as osp

import pytest

from helpers import load_tool
from lowlight_mm.evaluation import demo_report

demo = load_tool('demo/run_demo.py')


def _args(*argv):
    return demo.parse_args(list(argv))


def test_stage_selection_keeps_the_pipeline_order(tmp_path):
    args = _args('--work-dir', str(tmp_path), '--stage', 'report', 'world', 'table1', '--train')
    assert demo.selected_stages(args, demo.Demo(args)) == ['world', 'table1', 'report']
    args = _args('--work-dir', str(tmp_path), '--train')
    assert demo.selected_stages(args, demo.Demo(args)) == list(demo.STAGES)


def test_skip_train_needs_and_reuses_checkpoints(tmp_path):
    args = _args('--work-dir', str(tmp_path), '--train', '--skip-train')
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
    assert demo.main(['--work-dir', str(wd), '--dry-run', '--train']) == 0
    out = capsys.readouterr().out
    for tool in ('make_toy_coco.py', 'coco_to_night.py', 'tools/train.py', 'tools/test.py',
                 'pose_ap_bootstrap.py', 'make_toy_videos.py', 'extract_poses.py',
                 'score_histogram.py', 'threshold_sweep.py', 'compare_pipelines.py'):
        assert tool in out, tool
    assert out.count('extract_poses.py') == 6  # M_b x 4 sets, M_a x 2 dark sets
    assert f'[{len(demo.STAGES)}/{len(demo.STAGES)}] report' in out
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
    rows = [dict(model=m, method=k, threshold=None if k == 'none' else 0.4 + i / 10 + 3.7e-6,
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
    assert set(got) == {'models', 'pose', 'thresholds', 'action', 'significance', 'wall_s'}
    assert got['models'] == {}
    assert set(got['pose']) == {'M_b', 'M_a', 'night_gain'}
    assert got['pose']['M_a'] == {'day': {'AP': 0.52}, 'night': {'AP': 0.3}}
    assert got['pose']['night_gain'] == {'AP': 0.1, 'ci95': [0.05, 0.15]}
    assert set(got['thresholds']['M_b']) == {'none', 'otsu', 'gmm', 'wmm'}
    assert got['thresholds']['M_b']['none'] == {'threshold': 0.0, 'val_top1': 0.5}
    # fitted thresholds to 1e-4: 0.5 + 3.7e-6 reads 0.5 (the CPU's last bits stay out)
    assert got['thresholds']['M_a']['otsu']['threshold'] == 0.5
    assert got['thresholds']['M_b']['wmm']['threshold'] == 0.7
    assert got['action']['M_a']['threshold'] == 0.5
    assert set(got['action']) == {'well_lit_top1', 'classes', 'M_b', 'M_a'}
    assert got['action']['classes'] == ['drink', 'jump', 'pickup', 'sit down', 'stand up']
    assert set(got['action']['M_b']) == {'method', 'threshold', 'test_top1', 'confusion',
                                         'predictions'}
    assert got['action']['M_a']['method'] == 'otsu' and got['action']['M_a']['test_top1'] == 0.6
    # relative to the work dir: report.json reads the same on every machine
    assert got['action']['M_a']['predictions'] == 'table1/M_a_test_preds.pkl'
    assert got['significance'] == dict(n=10, b=1, c=3, mcnemar_p=0.625,
                                       diff=pytest.approx(0.2), ci95=[-0.1, 0.5])
    assert got['wall_s'] == 1.0
    md = (wd / 'REPORT.md').read_text()
    assert '42.63%' in md and '**paper**' in md
    assert "one training run of M_b, M_a and the ST-GCN (the configs' own seeds)" in md
    demo_report.write_report(str(wd), dict(timings=dict(world=1.0, report=0.0), seed=3))
    assert 'one training run of M_b, M_a and the ST-GCN (seed 3)' in (wd / 'REPORT.md').read_text()
    verdicts = {c.split('.')[0]: ok for c, ok, _ in demo_report.claims(got)}
    assert verdicts['1'] is True and verdicts['5'] is False  # p = 0.625: not significant


def test_every_stage_starts_after_what_it_needs(tmp_path, capsys):
    """The start order (printed '[i/n] stage') respects NEEDS, hand-listed
    from what each stage reads."""
    wd = tmp_path / 'wd'
    for sub in ('pose/M_b', 'pose/M_a', 'action'):
        (wd / sub).mkdir(parents=True)
        (wd / sub / 'epoch_1.pth').write_bytes(b'x')
    assert demo.main(['--work-dir', str(wd), '--dry-run', '--train']) == 0
    order = [line.split('] ')[1].split(':')[0] for line in capsys.readouterr().out.splitlines()
             if line.startswith('[')]
    assert sorted(order) == sorted(demo.STAGES)
    reads = {'night': ['world'], 'pose_test': ['night', 'train_mb', 'train_ma'],
             'extract_lit': ['videos', 'train_mb'],
             'extract_dark': ['videos', 'train_mb', 'train_ma'],
             'train_action': ['extract_lit'], 'fig3': ['extract_dark'],
             'test_action': ['extract_lit', 'train_action'],
             'table1': ['extract_dark', 'train_action'], 'fig4': ['table1'],
             'publish': ['pose_test', 'train_action']}
    for stage, needs in reads.items():
        for n in needs:
            assert order.index(n) < order.index(stage), (n, stage)
    assert order[-1] == 'report'


class _Clock:
    """Stage stand-ins that record when they start and end."""

    def __init__(self, durations):
        import threading
        self.durations, self.events, self.lock = durations, [], threading.Lock()

    def stage(self, name):
        def run(*_):
            import time
            with self.lock:
                self.events.append(('start', name))
            time.sleep(self.durations.get(name, 0.01))
            with self.lock:
                self.events.append(('end', name))
        return run


def test_two_jobs_overlap_the_pose_trainings_and_keep_the_needs(tmp_path, monkeypatch):
    clock = _Clock(dict(train_mb=0.4, train_ma=0.4))
    for s in demo.STAGES:
        if s != 'report':
            monkeypatch.setattr(demo.Demo, s, clock.stage(s))
    monkeypatch.setattr(demo.Demo, 'report', lambda self: None)
    assert demo.main(['--work-dir', str(tmp_path), '--jobs', '2', '--train']) == 0
    ev = clock.events
    pos = {e: i for i, e in enumerate(ev)}
    # M_a starts before M_b ends: the two trainings overlap.
    assert pos[('start', 'train_ma')] < pos[('end', 'train_mb')]
    for stage, needs in demo.NEEDS.items():
        if stage == 'report':
            continue
        for n in needs:
            assert pos[('end', n)] < pos[('start', stage)], (n, stage)
    # Never more than two at once.
    live = peak = 0
    for kind, _ in ev:
        live += 1 if kind == 'start' else -1
        peak = max(peak, live)
    assert peak == 2
    timings = json.load(open(tmp_path / 'stages.json'))['timings']
    assert timings['train_mb'] >= 0.4 and '_wall' in timings
    assert timings['_wall'] < timings['train_mb'] + timings['train_ma']


def test_a_failing_stage_stops_new_starts_and_exits_1(tmp_path, monkeypatch, capsys):
    clock = _Clock({})
    for s in demo.STAGES:
        monkeypatch.setattr(demo.Demo, s, clock.stage(s))

    def broken(self):
        raise RuntimeError('stage night: make believe')
    monkeypatch.setattr(demo.Demo, 'night', broken)
    assert demo.main(['--work-dir', str(tmp_path), '--jobs', '1', '--train']) == 1
    assert 'make believe' in capsys.readouterr().err
    started = [n for k, n in clock.events if k == 'start']
    assert 'pose_test' not in started and 'report' not in started


def test_jobs_must_be_positive(tmp_path):
    assert demo.main(['--work-dir', str(tmp_path), '--jobs', '0']) == 2


def _doc(ap_day, gain=0.1, ci=(0.05, 0.15)):
    none = dict(threshold=0.0, val_top1=0.8)
    thr = {m: dict(none=none, otsu=dict(threshold=0.3, val_top1=0.2),
                   gmm=dict(threshold=0.2, val_top1=0.3), wmm=dict(threshold=None, val_top1=None))
           for m in ('M_b', 'M_a')}
    act = dict(method='none', threshold=0.0, test_top1=0.7, confusion=None, predictions='p')
    return dict(pose=dict(M_b=dict(day=dict(AP=ap_day), night=dict(AP=0.1)),
                          M_a=dict(day=dict(AP=ap_day), night=dict(AP=0.2)),
                          night_gain=dict(AP=gain, ci95=list(ci))),
                thresholds=thr, action=dict(well_lit_top1=0.95, classes=[], M_b=act, M_a=act),
                significance=dict(n=10, b=0, c=1, mcnemar_p=1.0, diff=0.0, ci95=[0.0, 0.0]),
                wall_s=100.0)


def test_caveats_say_barely_learned_only_for_a_model_that_barely_learned():
    low = ' '.join(demo_report.caveats(_doc(0.05)))
    mid = ' '.join(demo_report.caveats(_doc(0.3)))
    assert 'barely learned' in low and 'AP 0.050 (goal >= 0.5)' in low
    assert 'barely learned' not in mid and 'AP 0.300 (goal >= 0.5)' in mid
    met = demo_report.caveats(_doc(0.6))
    assert not any('pose goal' in c for c in met)
    # The night-gain caveat prints its interval to 4 places.
    gain = ' '.join(demo_report.caveats(_doc(0.6, gain=0.02, ci=(0.0065271, 0.0406439))))
    assert 'CI [0.0065, 0.0406]' in gain


def test_a_method_without_a_threshold_is_named_not_none():
    claim3 = next(e for c, _, e in demo_report.claims(_doc(0.3)) if c.startswith('3.'))
    assert 'wmm no threshold' in claim3 and 'None' not in claim3


@pytest.mark.parametrize('quick', [False, True])
def test_seed_reaches_every_training_run_and_only_those(tmp_path, quick):
    (tmp_path / 'action').mkdir(exist_ok=True)
    (tmp_path / 'action' / 'epoch_1.pth').write_bytes(b'x')  # what train_action then tests

    def commands(*extra):
        args = _args('--work-dir', str(tmp_path), '--dry-run', '--train',
                     *(['--quick'] if quick else []), *extra)
        d = demo.Demo(args)
        d.train_mb(), d.train_ma(), d.train_action(), d.videos()
        return d.tools.commands

    seeded = commands('--seed', '3')
    for stage in ('train_mb', 'train_ma', 'train_action'):
        train, = [c.split() for c in seeded[stage] if 'tools/train.py' in c]
        # one --cfg-options, holding the seed (and, for --quick, the iterations too)
        assert train.count('--cfg-options') == 1, train
        assert 'randomness.seed=3' in train[train.index('--cfg-options') + 1:], train
    assert 'randomness.seed' not in ' '.join(seeded['videos'])
    assert 'randomness.seed' not in ' '.join(sum(commands().values(), []))
    if quick:
        train, = seeded['train_mb']
        assert 'train_cfg.max_iters=' in train.split('--cfg-options')[1], train


def test_summary_prints_a_tiny_p_value_in_significant_digits():
    doc = _doc(0.3)
    doc['significance']['mcnemar_p'] = 6.9e-8
    line = next(x for x in demo_report.summary_lines(doc) if 'McNemar' in x)
    assert line.endswith('McNemar p 6.9e-08'), line


def _fake_zoo(tmp_path, monkeypatch, with_weights=('M_b', 'M_a', 'stgcn')):
    """A model index of the three zoo entries, weights for those named."""
    import yaml
    models, shas = [], {}
    for role, name in demo.ZOO_MODELS.items():
        w = tmp_path / 'ck' / f'{name}_20261221-0000abcd.pth'
        if role in with_weights:
            w.parent.mkdir(exist_ok=True)
            w.write_bytes(role.encode())
            shas[role] = hashlib.sha256(role.encode()).hexdigest()
        models.append({'Name': name, 'Config': f'configs/{role}.py', 'Weights': str(w),
                       'Weights SHA256': shas.get(role, '0' * 64)})
    (tmp_path / 'metafile.yml').write_text(yaml.safe_dump({'Models': models}))
    (tmp_path / 'model-index.yml').write_text('Import:\n- metafile.yml\n')
    monkeypatch.setattr(demo, 'MODEL_INDEX', str(tmp_path / 'model-index.yml'))
    return shas


def test_the_default_run_uses_the_zoo_and_trains_nothing(tmp_path, monkeypatch, capsys):
    shas = _fake_zoo(tmp_path, monkeypatch)
    wd = tmp_path / 'wd'
    assert demo.main(['--work-dir', str(wd), '--dry-run']) == 0
    out = capsys.readouterr().out
    assert 'tools/train.py' not in out and 'publish_model.py' not in out
    # the zoo's weights and configs reach every tool that loads a model
    for role, name in demo.ZOO_MODELS.items():
        assert f'{name}_20261221-0000abcd.pth' in out, role
    assert 'configs/M_b.py' in out and 'configs/stgcn.py' in out
    # well-lit val only (lit_train is training data): M_b x 2 sets, M_a x 2 dark sets
    assert out.count('extract_poses.py') == 5
    zoo = [s for s in demo.STAGES if s not in demo.TRAIN_STAGES + ('publish',)]
    assert f'[{len(zoo)}/{len(zoo)}] report' in out
    models = demo.Demo(_args('--work-dir', str(wd))).models.describe()
    assert {k: (m['source'], m['sha256']) for k, m in models.items()} == {
        k: ('model zoo', v) for k, v in shas.items()}


def test_a_zoo_entry_without_its_weights_is_an_error_naming_it(tmp_path, monkeypatch):
    _fake_zoo(tmp_path, monkeypatch, with_weights=('M_b', 'stgcn'))
    with pytest.raises(demo.CLIError, match=demo.ZOO_MODELS['M_a'] + '.*--train'):
        demo.Demo(_args('--work-dir', str(tmp_path / 'wd')))


@pytest.mark.parametrize('flags', [['--seed', '1'], ['--skip-train'], ['--recipe', 'zoo']])
def test_training_flags_need_train(flags, capsys):
    with pytest.raises(SystemExit) as e:
        _args(*flags)
    assert e.value.code == 2 and '--train' in capsys.readouterr().err


def test_train_runs_default_to_their_own_work_dir_and_recipe():
    assert _args().work_dir == 'work_dirs/demo'
    assert _args('--train').work_dir == 'work_dirs/demo_train'
    d = demo.Demo(_args('--train', '--recipe', 'zoo', '--dry-run'))
    assert d.pose_config('M_a') == demo.RECIPES['zoo']['M_a'] != demo.RECIPES['demo']['M_a']


def test_the_report_names_the_models_it_used(tmp_path):
    zoo = dict(M_b=dict(name='mb', config='c.py', weights='checkpoints/mb.pth', sha256='ab' * 32,
                        source='model zoo'))
    doc = demo_report.write_report(str(tmp_path), dict(models=zoo))
    assert json.load(open(osp.join(tmp_path, 'report.json')))['models'] == zoo == doc['models']
    md = (tmp_path / 'REPORT.md').read_text()
    assert '| M_b | mb (model zoo) | `c.py` | `checkpoints/mb.pth` (`' + 'ab' * 32 + '`) |' in md
    assert "model zoo's published checkpoints" in md and 'one training run' not in md
    trained = dict(M_b=dict(config='c.py', source='trained in this run'))
    demo_report.write_report(str(tmp_path), dict(models=trained, seed=2))
    md = (tmp_path / 'REPORT.md').read_text()
    assert '| M_b | trained in this run | `c.py` | - |' in md and '(seed 2)' in md
