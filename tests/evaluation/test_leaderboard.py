"""lowlight_mm.evaluation.leaderboard and tools/analysis/leaderboard.py on generated runs."""
import csv
import io
import json
import os

import pytest

from helpers import load_tool
from lowlight_mm.evaluation import leaderboard as lb

SHA_A = 'a' * 8 + '0' * 56
SHA_B = '0123abcd' + 'f' * 56


def _write(path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return path


@pytest.fixture
def runs(tmp_path):
    """Three test runs, a corrupt file, and two JSONs that are not metrics."""
    _write(tmp_path / 'runA' / 'metrics.json', {
        'coco/AP': 0.5, 'coco/AP .5': 0.8, 'coco-night/AP': 0.3,
        'meta': {'config': 'configs/pose/a.py', 'checkpoint': 'w/a_20261215-aaaaaaaa.pth',
                 'sha256': SHA_A, 'date': '2026-12-15T10:00:00+00:00'}})
    _write(tmp_path / 'runB' / 'metrics.json', {  # no 'AP .5': an empty cell, never 0
        'coco/AP': 0.7,
        'meta': {'config': 'configs/pose/b.py', 'checkpoint': 'w/b_20261214-0123abcd.pth',
                 'sha256': SHA_B, 'date': '2026-12-14T09:00:00+00:00'}})
    # an old-style run: no meta; sha8 from the published name is not available either
    _write(tmp_path / 'runC' / 'metrics.json', {'coco/AP': 0.6, 'coco/AP .5': 0.0})
    _write(tmp_path / 'runD' / 'metrics.json', '{"coco/AP": 0.4, ')  # cut short
    # mmengine's JSON-lines scalars and a non-metric JSON: neither a run nor corrupt
    _write(tmp_path / 'runA' / '20261215_101010' / 'vis_data' / 'scalars.json',
           '{"a": 1}\n{"b": 2}\n')
    # mmengine's per-run log: the test metrics again, without what was tested
    _write(tmp_path / 'runA' / '20261215_101010' / '20261215_101010.json', {'coco/AP': 0.5})
    _write(tmp_path / 'runE' / 'vis_data' / 'x.json', '{"a": 1}\n{"b": 2}\n')
    _write(tmp_path / 'runA' / 'classes.json', ['drink', 'jump'])
    return tmp_path


def test_collect_rows_metrics_and_skips(runs):
    rows, skipped, unmatched = lb.collect([str(runs)])
    assert unmatched == []
    assert [(str(p), r.split(' (')[0]) for p, r in skipped] == [
        (str(runs / 'runD' / 'metrics.json'), 'not valid JSON')]
    key = {(r['config'], r['dataset']): r for r in rows}
    assert set(key) == {('configs/pose/a.py', 'coco'), ('configs/pose/a.py', 'coco-night'),
                        ('configs/pose/b.py', 'coco'), ('', 'coco')}
    a = key['configs/pose/a.py', 'coco']
    assert a['metrics'] == {'AP': 0.5, 'AP .5': 0.8}
    assert a['checkpoint'] == 'a_20261215-aaaaaaaa.pth' and a['sha8'] == 'aaaaaaaa'
    assert key['configs/pose/b.py', 'coco']['metrics'] == {'AP': 0.7}
    assert lb.metric_columns(rows) == ['AP', 'AP .5']


def test_sort_puts_rows_without_the_metric_last(runs):
    rows, _, _ = lb.collect([str(runs)])
    by_ap = [(r['config'], r['dataset']) for r in lb.sort_rows(rows, 'AP')]
    assert by_ap == [('configs/pose/b.py', 'coco'), ('', 'coco'), ('configs/pose/a.py', 'coco'),
                     ('configs/pose/a.py', 'coco-night')]
    by_ap5 = [(r['config'], r['dataset'], r['metrics'].get('AP .5'))
              for r in lb.sort_rows(rows, 'AP .5', descending=False)]
    assert by_ap5[:2] == [('', 'coco', 0.0), ('configs/pose/a.py', 'coco', 0.8)]
    assert {r[2] for r in by_ap5[2:]} == {None}
    with pytest.raises(KeyError):
        lb.sort_rows(rows, 'top1')


def test_glob_and_file_patterns(runs):
    files, unmatched = lb.find_metric_files([str(runs / 'run[AB]' / 'metrics.json'),
                                             str(runs / 'nothing*')])
    assert files == [str(runs / 'runA' / 'metrics.json'), str(runs / 'runB' / 'metrics.json')]
    assert unmatched == [str(runs / 'nothing*')]


def test_nan_metric_is_corrupt(tmp_path):
    p = _write(tmp_path / 'm.json', '{"coco/AP": NaN}')
    got = lb.read_run(str(p))
    assert isinstance(got, lb.Skipped) and 'not a finite number' in got[1]


def test_cli_writes_md_csv_json_and_exits_3_naming_the_corrupt_file(runs, tmp_path, capsys):
    tool = load_tool('analysis/leaderboard.py')
    out = tmp_path / 'out'
    code = tool.main([str(runs / 'run*'), '--sort', 'AP', '--out', str(out / 't.md'),
                      '--out', str(out / 't.csv'), '--out', str(out / 't.json')])
    assert code == 3
    err = capsys.readouterr().err
    assert f'skipped {runs / "runD" / "metrics.json"}: not valid JSON' in err
    assert sorted(os.listdir(out)) == ['t.csv', 't.json', 't.md']

    table = list(csv.DictReader(io.StringIO((out / 't.csv').read_text())))
    assert list(table[0]) == ['config', 'checkpoint', 'sha8', 'dataset', 'AP', 'AP .5', 'date']
    assert [(r['config'], r['dataset'], r['AP'], r['AP .5']) for r in table] == [
        ('configs/pose/b.py', 'coco', '0.7', ''),  # missing: empty, not 0
        ('', 'coco', '0.6', '0.0'),  # a measured zero stays a zero
        ('configs/pose/a.py', 'coco', '0.5', '0.8'),
        ('configs/pose/a.py', 'coco-night', '0.3', '')]
    assert table[0]['sha8'] == '0123abcd' and table[0]['date'] == '2026-12-14T09:00:00+00:00'

    md = (out / 't.md').read_text().splitlines()
    assert md[0] == '| config | checkpoint | sha8 | dataset | AP | AP .5 | date |'
    assert md[2] == ('| configs/pose/b.py | b_20261214-0123abcd.pth | 0123abcd | coco | 0.7 |  '
                     '| 2026-12-14T09:00:00+00:00 |')
    js = json.loads((out / 't.json').read_text())
    assert js[0]['metrics'] == {'AP': 0.7} and js[-1]['metrics'] == {'AP': 0.3}


def test_cli_bad_input(runs, tmp_path, capsys):
    tool = load_tool('analysis/leaderboard.py')
    assert tool.main([str(runs / 'runB'), '--sort', 'top1']) == 2
    assert "--sort top1: no run has that metric (metrics: AP)" in capsys.readouterr().err
    assert tool.main([str(tmp_path / 'none')]) == 2
    assert tool.main([str(runs / 'runB'), '--out', str(tmp_path / 'x.txt')]) == 2
    assert tool.main([str(runs / 'runB')]) == 0
    assert '| configs/pose/b.py |' in capsys.readouterr().out
