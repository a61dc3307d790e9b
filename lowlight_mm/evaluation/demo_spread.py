"""The demo over several training runs: which claims and goals hold in how many.

One ``make demo`` report is one training trajectory of M_b, M_a and the
ST-GCN (docs/demo.md, "The spread over training runs"). This module reads the
``report.json`` of several runs (``run_demo.py --seed N --work-dir ...``) and
puts them side by side: one row per run, and for each of the paper's five
claims (judged per run by ``demo_report.claims``, beside this module)
and each of the demo's goals (``demo_report.goals``)
the number of runs in which it holds, with the range of the measured value.
It does not pool the runs into one test: they score the same clips with
different models, so they are not independent samples. Pure stdlib.
``tools/demo/demo_spread.py`` is its command line.
"""
import os.path as osp
import re

from ..utils.cli import InputError
from ..utils.json_files import read_json
from .demo_report import claims, fmt_num, fmt_p, goals

__all__ = ['load_run', 'spread', 'spread_markdown']

_KEYS = (('pose', 'M_b', 'day', 'AP'), ('pose', 'M_a', 'day', 'AP'),
         ('pose', 'M_b', 'night', 'AP'), ('pose', 'M_a', 'night', 'AP'),
         ('pose', 'night_gain', 'AP'), ('pose', 'night_gain', 'ci95'),
         ('thresholds', 'M_b'), ('thresholds', 'M_a'),
         ('action', 'well_lit_top1'), ('action', 'M_b', 'test_top1'),
         ('action', 'M_a', 'test_top1'), ('significance', 'mcnemar_p'),
         ('significance', 'diff'), ('significance', 'b'), ('significance', 'c'),
         ('significance', 'n'), ('significance', 'ci95'), ('wall_s', ))


def _get(doc, keys):
    for k in keys:
        doc = doc[k]
    return doc


def load_run(run_dir):
    """One run's report and training seed.

    Args:
        run_dir (str): a demo work directory (``report.json`` inside; the
            seed is read from the training commands in ``stages.json``).

    Returns:
        dict: ``name`` (the directory's name), ``seed`` (int, or None for the
        configs' own seeds) and ``doc`` (the report).

    Raises:
        InputError: no report, not JSON, or a key of the schema missing.
    """
    path = osp.join(run_dir, 'report.json')
    if not osp.isfile(path):
        raise InputError(f'{run_dir}: no report.json (run tools/demo/run_demo.py '
                         f'--work-dir {run_dir} first)')
    doc = read_json(path, InputError)
    for keys in _KEYS:
        try:
            _get(doc, keys)
        except (KeyError, TypeError):
            raise InputError(f"{path}: no {'.'.join(keys)}; expected the demo's "
                             'report.json schema') from None
    seed = None
    stages = osp.join(run_dir, 'stages.json')
    if osp.isfile(stages):
        cmds = (read_json(stages, InputError).get('commands') or {}).get('train_mb') or []
        m = re.search(r'randomness\.seed=(-?\d+)', ' '.join(cmds))
        seed = int(m[1]) if m else None
    return dict(name=osp.basename(osp.normpath(run_dir)), seed=seed, doc=doc)


def _range(values):
    v = [x for x in values if x is not None]
    return (min(v), max(v)) if v else (None, None)


def spread(runs):
    """Claims and goals over runs.

    Args:
        runs (list[dict]): from :func:`load_run`.

    Returns:
        dict: ``runs`` (name, seed and the row values of each run),
        ``claims`` and ``goals``: lists of dicts with ``name``, ``holds``
        (runs where it holds), ``tested`` (runs where it could be judged),
        ``n`` and, for the goals, the ``range`` of the measured value.
    """
    if not runs:
        raise InputError('no runs given')
    rows, per_claim, per_goal = [], {}, {}
    for r in runs:
        d = r['doc']
        p, a, s = d['pose'], d['action'], d['significance']
        rows.append(dict(
            name=r['name'], seed=r['seed'],
            day=(p['M_b']['day']['AP'], p['M_a']['day']['AP']),
            night=(p['M_b']['night']['AP'], p['M_a']['night']['AP']),
            gain=p['night_gain']['AP'], gain_ci=p['night_gain']['ci95'],
            well_lit=a['well_lit_top1'], test=(a['M_b']['test_top1'], a['M_a']['test_top1']),
            diff=s['diff'], p=s['mcnemar_p'], bc=(s['b'], s['c']), wall=d['wall_s']))
        for name, ok, _ in claims(d):
            per_claim.setdefault(name, []).append((r['name'], ok))
        for name, ok, value in goals(d):
            per_goal.setdefault(name, []).append((r['name'], ok, value))

    def count(items):  # items: (run name, verdict, ...)
        return dict(holds=[it[0] for it in items if it[1]],
                    tested=sum(it[1] is not None for it in items), n=len(items))

    return dict(
        runs=rows,
        claims=[dict(name=k, **count(v)) for k, v in per_claim.items()],
        goals=[dict(name=k, range=_range([it[2] for it in v]), **count(v))
               for k, v in per_goal.items()])


def _pct(v):
    return '-' if v is None else f'{100 * v:.2f} %'


def spread_markdown(sp):
    """The spread as Markdown: one row per run, then claims and goals with counts."""
    out = ['| run | seed | M_b / M_a day AP | M_b / M_a night AP | night gain [95 % CI] '
           '| well-lit top-1 | dark-test top-1 M_b / M_a | M_a - M_b, McNemar p (b, c) '
           '| wall s |',
           '|---|---|---|---|---|---|---|---|---|']
    for r in sp['runs']:
        ci = r['gain_ci'] or [None, None]
        diff = '-' if r['diff'] is None else f"{100 * r['diff']:+.2f}"
        gain = '-' if r['gain'] is None else f"{r['gain']:+.3f}"
        seed = "configs' own" if r['seed'] is None else str(r['seed'])
        out.append(
            f"| {r['name']} | {seed} | {fmt_num(r['day'][0])} / {fmt_num(r['day'][1])} "
            f"| {fmt_num(r['night'][0])} / {fmt_num(r['night'][1])} "
            f"| {gain} "
            f"[{fmt_num(ci[0])}, {fmt_num(ci[1])}] | {_pct(r['well_lit'])} "
            f"| {_pct(r['test'][0])} / {_pct(r['test'][1])} "
            f"| {diff}, {fmt_p(r['p'])} ({r['bc'][0]}, {r['bc'][1]}) | {r['wall']:.0f} |")
    n = len(sp['runs'])

    def held(c):
        untested = c['n'] - c['tested']
        tail = f' ({untested} not testable)' if untested else ''
        return f"{len(c['holds'])} of {n}{tail}"

    out += ['', '| claim | reproduced in | runs |', '|---|---|---|']
    for c in sp['claims']:
        out.append(f"| {c['name']} | {held(c)} | {', '.join(c['holds']) or '-'} |")
    out += ['', '| goal (issue #13) | met in | range over the runs |', '|---|---|---|']
    for g in sp['goals']:
        lo, hi = g['range']
        rng = '-' if lo is None else (f'{lo:.4g}' if lo == hi else f'{lo:.4g} to {hi:.4g}')
        out.append(f"| {g['name']} | {held(g)} | {rng} |")
    return '\n'.join(out) + '\n'
