"""tools/demo/demo_spread.py: claims and goals over several demo runs."""
import json

from helpers import load_tool

ds = load_tool('demo/demo_spread.py')


def _report(*, ap, gain, ci, lit, test, p, diff, wall, none, otsu, gmm, wmm, bc=(1, 3)):
    """A report.json with the values the verdicts read; the same thresholds for both models
    unless ``none`` etc. are (M_b, M_a) pairs."""
    pair = lambda v: v if isinstance(v, tuple) else (v, v)  # noqa: E731
    thr = {m: {k: dict(threshold=0.0 if k == 'none' else (None if v[i] is None else 0.2),
                       val_top1=v[i])
               for k, v in dict(none=pair(none), otsu=pair(otsu), gmm=pair(gmm),
                                wmm=pair(wmm)).items()}
           for i, m in enumerate(('M_b', 'M_a'))}
    act = lambda t: dict(method='none', threshold=0.0, test_top1=t, confusion=None,  # noqa: E731
                         predictions='x.pkl')
    return dict(pose=dict(M_b=dict(day=dict(AP=ap), night=dict(AP=0.1)),
                          M_a=dict(day=dict(AP=ap - 0.05), night=dict(AP=0.1 + gain)),
                          night_gain=dict(AP=gain, ci95=list(ci))),
                thresholds=thr,
                action=dict(well_lit_top1=lit, classes=[], M_b=act(test[0]), M_a=act(test[1])),
                significance=dict(n=80, b=bc[0], c=bc[1], mcnemar_p=p, diff=diff,
                                  ci95=[diff - 0.1, diff + 0.1]),
                wall_s=wall)


# By hand, from the values below (claims: demo_report.claims' rules; goals: demo_report.goals' rules):
# A holds every claim and goal. B: gain 0.03 with a CI through 0 (claim 1 and the gain
# goal fail; claim 2 needs claim 1), no threshold beats none, WMM gave no threshold for
# either model (claim 4 untestable), p 0.5; 700 s, AP 0.3, 85 %. C: gain 0.06 [0.01, 0.11]
# holds, M_b ahead on test (claim 2 no), a threshold helps M_b only (claim 3 no), Otsu
# below GMM (claim 4 no), p 0.02 but M_a behind (claim 5 no); 600 s, AP 0.5 and 90 % sit
# exactly on the goals, which are met at equality.
RUNS = dict(
    demo=_report(ap=0.55, gain=0.1, ci=(0.05, 0.15), lit=0.95, test=(0.5, 0.7), p=0.01,
                 diff=0.2, wall=500.0, none=0.6, otsu=0.7, gmm=0.65, wmm=0.6, bc=(1, 11)),
    demo_seed1=_report(ap=0.3, gain=0.03, ci=(-0.01, 0.07), lit=0.85, test=(0.5, 0.55),
                       p=0.5, diff=0.05, wall=700.0, none=0.8, otsu=0.5, gmm=0.6, wmm=None),
    demo_seed2=_report(ap=0.5, gain=0.06, ci=(0.01, 0.11), lit=0.9, test=(0.7, 0.6), p=0.02,
                       diff=-0.1, wall=600.0, none=(0.5, 0.8), otsu=(0.6, 0.5),
                       gmm=(0.7, 0.6), wmm=(0.4, 0.3)),
)


def _write(tmp_path):
    dirs = []
    for name, doc in RUNS.items():
        d = tmp_path / name
        d.mkdir()
        json.dump(doc, open(d / 'report.json', 'w'))
        seed = [] if name == 'demo' else [f' --cfg-options randomness.seed={name[-1]}']
        json.dump(dict(commands=dict(train_mb=['python tools/train.py c.py' + ''.join(seed)])),
                  open(d / 'stages.json', 'w'))
        dirs.append(str(d))
    return dirs


def test_counts_each_claim_and_goal_over_the_runs(tmp_path, capsys):
    dirs = _write(tmp_path)
    out, js = tmp_path / 'spread.md', tmp_path / 'spread.json'
    assert ds.main(dirs + ['--out', str(out), '--json', str(js)]) == 0
    sp = json.load(open(js))
    assert [(r['name'], r['seed']) for r in sp['runs']] == [
        ('demo', None), ('demo_seed1', 1), ('demo_seed2', 2)]
    claims = {c['name'].split('.')[0]: (c['holds'], c['tested']) for c in sp['claims']}
    assert claims == {'1': (['demo', 'demo_seed2'], 3), '2': (['demo'], 3),
                      '3': (['demo'], 3), '4': (['demo'], 2), '5': (['demo'], 3)}
    goals = {g['name']: (g['holds'], g['range']) for g in sp['goals']}
    assert goals == {
        'whole demo <= 600 s': (['demo', 'demo_seed2'], [500.0, 700.0]),
        'M_b toy-day AP >= 0.5': (['demo', 'demo_seed2'], [0.3, 0.55]),
        'M_a - M_b toy-night AP >= 0.05, 95 % CI excluding 0': (['demo', 'demo_seed2'],
                                                               [0.03, 0.1]),
        'well-lit ST-GCN top-1 >= 90%': (['demo', 'demo_seed2'], [0.85, 0.95])}
    md = out.read_text()
    assert md == capsys.readouterr().out
    assert ("| demo | configs' own | 0.550 / 0.500 | 0.100 / 0.200 | +0.100 [0.050, 0.150] "
            "| 95.00 % | 50.00 % / 70.00 % | +20.00, 0.01 (1, 11) | 500 |") in md
    assert '| 4. Otsu beats GMM and WMM | 1 of 3 (1 not testable) | demo |' in md
    assert '| whole demo <= 600 s | 2 of 3 | 500 to 700 |' in md


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    dirs = _write(tmp_path)
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert ds.main([dirs[0], str(empty)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and f'{empty}: no report.json' in err
    broken = RUNS['demo'].copy()
    del broken['significance']
    json.dump(broken, open(tmp_path / 'demo' / 'report.json', 'w'))
    assert ds.main([dirs[0]]) == 2
    assert 'no significance.mcnemar_p' in capsys.readouterr().err
    assert ds.main([dirs[1], dirs[1]]) == 2
    assert 'given twice' in capsys.readouterr().err
