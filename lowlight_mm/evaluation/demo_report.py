"""The demo's report: ``report.json`` (the demo's schema, :func:`collect`) and ``REPORT.md``.

Behind ``tools/demo/run_demo.py``'s report stage. The stdlib, and the toy
world's action names (:data:`~lowlight_mm.datasets.toy_actions.ACTIONS`): it
reads what the demo's tools wrote (metrics JSON of tools/test.py, the sweep's
``table1.json``, ``compare.json``, the pose bootstrap) and says plainly which
of the paper's five claims the miniature reproduces.
"""
import os.path as osp
import re

from ..datasets.toy_actions import ACTIONS
from ..fileio import atomic_dump_json, atomic_write_text
from ..utils.json_files import read_json

__all__ = ['collect', 'claims', 'goals', 'write_report', 'summary_lines', 'fmt_num', 'fmt_p']

CLASSES = list(ACTIONS)  # the demo's action classes, in label order
METHODS = ('none', 'otsu', 'gmm', 'wmm')
MODELS = ('M_b', 'M_a')
# The paper's own figures (Table 1 and Section 4.4).
PAPER = dict(M_b_top1=0.4263, M_a_top1=0.4405, otsu_threshold=0.507)


def _load(path):
    if not osp.isfile(path):
        return None
    return read_json(path)


def _f(v):
    return None if v is None else float(v)


#: decimals of a fitted threshold in report.json. The keypoint scores'
#: float32 last bits move with the CPU's instruction set (docs/demo.md, "Why
#: another machine's numbers differ"), and the GMM and WMM fits carry that
#: into a threshold's 6th digit; 1e-4 is well below any score difference
#: that changes which joints a threshold keeps.
THRESHOLD_DECIMALS = 4


def _thr(v):
    return None if v is None else round(float(v), THRESHOLD_DECIMALS)


def collect(wd, timings=None, models=None):
    """Gather the report.json document from the demo's outputs under ``wd``.

    Args:
        wd (str): the demo's work directory (absolute or relative to the cwd).
        timings (dict, optional): stage -> seconds.
        models (dict, optional): role (``M_b``, ``M_a``, ``stgcn``) -> what the
            run used: the zoo entry (``name``, ``config``, ``weights``,
            ``sha256``) or ``config`` and ``source: 'trained in this run'``.

    Returns:
        dict: exactly the keys of the demo's schema (values None where a
        stage did not run).
    """
    j = lambda *p: osp.join(wd, *p)  # noqa: E731
    pose = {}
    for m in MODELS:
        met = _load(j('pose', m, 'test', 'metrics.json')) or {}
        pose[m] = dict(day=dict(AP=_f(met.get('coco/AP'))),
                       night=dict(AP=_f(met.get('coco-night/AP'))))
    gain = _load(j('pose', 'night_gain.json')) or {}
    pose['night_gain'] = dict(AP=_f(gain.get('diff')), ci95=gain.get('ci95'))

    table = _load(j('table1', 'table1.json')) or {}
    rows = table.get('table', [])
    thresholds = {}
    for m in MODELS:
        thresholds[m] = {}
        for meth in METHODS:
            r = next((r for r in rows if r['model'] == m and r['method'] == meth), None)
            thresholds[m][meth] = dict(
                threshold=_thr(r['threshold']) if r and r['threshold'] is not None else
                (0.0 if meth == 'none' and r else None),
                val_top1=_f(r['val_top1']) if r else None)

    lit = _load(j('action', 'test_lit', 'metrics.json')) or {}
    comp = _load(j('compare', 'compare.json')) or {}
    action = dict(well_lit_top1=_f(lit.get('acc/top1')), classes=list(CLASSES))
    for m in MODELS:
        r = next((r for r in rows if r['model'] == m and r.get('chosen')), None)
        conf = (comp.get('confusion') or {}).get(m)
        action[m] = dict(method=r['method'] if r else None,
                         threshold=(_thr(r['threshold']) if r and r['threshold'] is not None
                                    else (0.0 if r else None)),
                         test_top1=_f(r['test_top1']) if r else None,
                         confusion=conf,
                         # relative to the report's folder: the same text on every machine
                         predictions=osp.join('table1', f'{m}_test_preds.pkl'))
    mc, diff = comp.get('mcnemar') or {}, comp.get('difference') or {}
    acc = comp.get('accuracy') or {}
    significance = dict(
        n=comp.get('n_clips'), b=mc.get('b'), c=mc.get('c'), mcnemar_p=_f(mc.get('p_value')),
        diff=(_f(acc['M_a'] - acc['M_b']) if 'M_a' in acc and 'M_b' in acc else None),
        ci95=[_f(diff['low']), _f(diff['high'])] if 'low' in diff else None)
    timings = timings or {}
    # A whole run records its wall time (stages overlap); otherwise the sum.
    wall = timings.get('_wall', sum(v for k, v in timings.items() if not k.startswith('_')))
    return dict(models=models or {}, pose=pose, thresholds=thresholds, action=action,
                significance=significance, wall_s=round(float(wall), 1))


def _gt(a, b):
    return a is not None and b is not None and a > b


def claims(doc):
    """The paper's five claims, each with what the miniature measured.

    Args:
        doc (dict): from :func:`collect`.

    Returns:
        list[tuple[str, bool | None, str]]: (claim, reproduced, evidence);
        None where it could not be tested.
    """
    p, t, a, s = doc['pose'], doc['thresholds'], doc['action'], doc['significance']
    out = []
    g = p['night_gain']
    ok1 = None if g['AP'] is None else bool(g['AP'] > 0 and g['ci95'] and g['ci95'][0] > 0)
    out.append(('1. Training on day u synthetic night makes the pose model better in the dark',
                ok1, f"night AP M_b {p['M_b']['night']['AP']}, M_a {p['M_a']['night']['AP']}; "
                     f"gain {g['AP']} (95% CI {g['ci95']})"))
    tb, ta = a['M_b']['test_top1'], a['M_a']['test_top1']
    # Only a claim about *better keypoints*: without claim 1 a higher top-1
    # is not evidence for it.
    ok2 = None if tb is None or ta is None else bool(ta > tb and ok1)
    note = '' if ok1 or tb is None or ta is None or not ta > tb else (
        "; M_a's top-1 is higher, but its keypoints are not measurably better (claim 1), "
        'so this does not support the claim')
    out.append(('2. Better keypoints give better action recognition in dark video', ok2,
                f'dark test top-1 M_b {tb}, M_a {ta}{note}'))
    ok3 = []
    for m in MODELS:
        none = t[m]['none']['val_top1']
        best = max((t[m][k]['val_top1'] for k in ('otsu', 'gmm', 'wmm')
                    if t[m][k]['val_top1'] is not None), default=None)
        if none is not None and best is not None:
            ok3.append(best > none)
    def top1(m, k):  # a method whose fit gave no threshold has no row
        v = t[m][k]['val_top1']
        return 'no threshold' if v is None and k != 'none' else v

    out.append(('3. A keypoint-score threshold fitted on the score distribution helps',
                None if not ok3 else all(ok3),
                '; '.join(f"{m}: none {top1(m, 'none')}, otsu {top1(m, 'otsu')},"
                          f" gmm {top1(m, 'gmm')}, wmm {top1(m, 'wmm')}"
                          for m in MODELS) + ' (dark val top-1)'))
    ok4 = []
    for m in MODELS:
        o, gm, w = (t[m][k]['val_top1'] for k in ('otsu', 'gmm', 'wmm'))
        if o is not None and gm is not None and w is not None:
            ok4.append(o >= gm and o >= w and (o > gm or o > w))
    out.append(('4. Otsu beats GMM and WMM', None if not ok4 else all(ok4),
                'chosen methods: ' + ', '.join(f"{m} {a[m]['method']}" for m in MODELS)))
    ok5 = None if s['mcnemar_p'] is None else bool(
        s['mcnemar_p'] < 0.05 and s['diff'] is not None and s['diff'] > 0)
    out.append(('5. The gain is significant', ok5,
                f"diff {s['diff']}, 95% CI {s['ci95']}, McNemar exact p {s['mcnemar_p']} "
                f"(b={s['b']}, c={s['c']}, n={s['n']})"))
    return out


# The demo's goals for one run.
GOAL_WALL_S, GOAL_DAY_AP, GOAL_NIGHT_GAIN, GOAL_WELL_LIT = 600, 0.5, 0.05, 0.9


def _night_gain_met(g):
    """The night-gain goal: the gain reaches the goal and its 95 % CI excludes 0."""
    return bool(g['AP'] >= GOAL_NIGHT_GAIN and g['ci95'] and g['ci95'][0] > 0)


def goals(doc):
    """The demo's measurable goals for one run.

    Args:
        doc (dict): from :func:`collect`.

    Returns:
        list[tuple[str, bool | None, float | None]]: (goal, met, measured
        value); None where the run did not measure it.
    """
    p, a = doc['pose'], doc['action']
    ap, w, wall = p['M_b']['day']['AP'], a['well_lit_top1'], doc['wall_s']
    g = p['night_gain']
    gain_ok = None if g['AP'] is None else _night_gain_met(g)
    return [
        (f'whole demo <= {GOAL_WALL_S} s', None if wall is None else wall <= GOAL_WALL_S, wall),
        (f'M_b toy-day AP >= {GOAL_DAY_AP}', None if ap is None else ap >= GOAL_DAY_AP, ap),
        (f'M_a - M_b toy-night AP >= {GOAL_NIGHT_GAIN}, 95 % CI excluding 0', gain_ok, g['AP']),
        (f'well-lit ST-GCN top-1 >= {GOAL_WELL_LIT:.0%}', None if w is None else w >= GOAL_WELL_LIT,
         w),
    ]


def caveats(doc):
    """Plain statements of the goals this run missed (the demo's targets)."""
    p, a, s = doc['pose'], doc['action'], doc['significance']
    out = []
    ap = p['M_b']['day']['AP']
    if ap is not None and ap < 0.1:
        out.append(f'The pose goal is not met: M_b reaches toy-day AP {ap:.3f} '
                   f'(goal >= {GOAL_DAY_AP}). The pose models have barely learned, so the '
                   'action-side numbers below exercise the pipeline; they are not evidence '
                   'for or against the method.')
    elif ap is not None and ap < GOAL_DAY_AP:
        out.append(f'The pose goal is not met: M_b reaches toy-day AP {ap:.3f} '
                   f'(goal >= {GOAL_DAY_AP}).')
    g = p['night_gain']
    if g['AP'] is not None and not _night_gain_met(g):
        ci = '-' if not g['ci95'] else f"[{g['ci95'][0]:.4f}, {g['ci95'][1]:.4f}]"
        out.append(f"The night-gain goal is not met: M_a - M_b night AP = {g['AP']:.4f} "
                   f"(goal >= {GOAL_NIGHT_GAIN} with a 95% CI excluding 0; CI {ci}).")
    w = a['well_lit_top1']
    if w is not None and w < GOAL_WELL_LIT:
        out.append(f'The action goal is not met: well-lit ST-GCN top-1 {100 * w:.1f}% '
                   f'(goal >= {GOAL_WELL_LIT:.0%}), trained on the weak M_b\'s poses.')
    if s['mcnemar_p'] is not None and s['mcnemar_p'] >= 0.05:
        out.append(f"M_a vs M_b on dark test is not significant (McNemar exact p "
                   f"{s['mcnemar_p']:.3f}, n = {s['n']}).")
    if doc['wall_s'] > GOAL_WALL_S:
        out.append(f"The run took {doc['wall_s']:.0f} s, over the 10-minute goal (see Run for "
                   'the machine load).')
    if not out:
        out.append('Every goal of issue #13 is met.')
    return out


def one_run_line(seed, zoo=False):
    """The reminder that a report is one training run's (``seed``: ``--seed``, or None)."""
    if zoo:
        return ("These numbers come from the model zoo's published checkpoints (their names "
                'and sha256 are under "Models"); no model was trained in this run, so any '
                'machine gets the same numbers. `run_demo.py --train` trains the models '
                'instead, and its numbers change with the training run (docs/demo.md, "The '
                'spread over training runs").')
    which = "the configs' own seeds" if seed is None else f'seed {seed}'
    return (f'These numbers come from one training run of M_b, M_a and the ST-GCN ({which}). '
            'The action-level ones (claims 2 and 5, Table 1, Fig. 4) change with the run: '
            'rerun with `--seed N` for others, and see docs/demo.md, "The spread over '
            'training runs", for several runs side by side.')


def _pct(v):
    return '-' if v is None else f'{100 * v:.2f}'


def fmt_num(v, nd=3):
    """``v`` with ``nd`` decimals, or ``-`` for None."""
    return '-' if v is None else f'{v:.{nd}f}'


def fmt_p(v):
    """A p-value in two significant digits: 6.9e-08 is not "0.000"."""
    return '-' if v is None else f'{v:.2g}'


def summary_lines(doc):
    """A few lines for the console."""
    p, a, s = doc['pose'], doc['action'], doc['significance']
    g = p['night_gain']
    ci = g['ci95'] or [None, None]
    lines = [
        f"pose AP day   M_b {fmt_num(p['M_b']['day']['AP'])}  M_a {fmt_num(p['M_a']['day']['AP'])}",
        f"pose AP night M_b {fmt_num(p['M_b']['night']['AP'])}  M_a {fmt_num(p['M_a']['night']['AP'])}"
        f"  gain {fmt_num(g['AP'])} [{fmt_num(ci[0])}, {fmt_num(ci[1])}]",
        f"ST-GCN well-lit top-1 {_pct(a['well_lit_top1'])}%",
        f"dark test top-1 M_b {_pct(a['M_b']['test_top1'])}% ({a['M_b']['method']}), "
        f"M_a {_pct(a['M_a']['test_top1'])}% ({a['M_a']['method']}); paper 42.63% / 44.05%",
        f"M_a - M_b {_pct(s['diff'])} points, McNemar p {fmt_p(s['mcnemar_p'])}",
    ]
    for c, ok, _ in claims(doc):
        lines.append(f"{'yes' if ok else ('n/a' if ok is None else 'NO ')}  {c}")
    lines.append(f"wall time {doc['wall_s']:.0f}s")
    return lines


def _claims_section(doc):
    L = ['# lowlight_mm: the paper in miniature', '',
         'Everything below was measured by `make demo` (tools/demo/run_demo.py) on the toy '
         'world; the paper\'s own figures are labelled **paper**. Where the miniature does '
         'not reproduce a claim, it says so.', '', '## The five claims', '',
         '| claim | reproduced here? | evidence |', '|---|---|---|']
    for c, ok, ev in claims(doc):
        ev = re.sub(r'-?\d+\.\d{5,}', lambda m: f'{float(m.group()):.4f}', ev)
        L.append(f"| {c} | {'yes' if ok else ('not tested' if ok is None else '**no**')} | {ev} |")
    return L


def _shows_section(doc, meta):
    L = ['', '## What this run shows', '']
    for line in caveats(doc):
        L.append(f'- {line}')
    zoo = any(m.get('source') == 'model zoo' for m in doc.get('models', {}).values())
    L.append(f'- {one_run_line(meta.get("seed"), zoo)}')
    return L


def _models_section(doc):
    L = ['', '## Models', '', '| role | model | config | weights (sha256) |', '|---|---|---|---|']
    for role, m in doc.get('models', {}).items():
        if m.get('source') == 'model zoo':
            L.append(f"| {role} | {m['name']} (model zoo) | `{m['config']}` | "
                     f"`{m['weights']}` (`{m['sha256']}`) |")
        else:
            L.append(f"| {role} | trained in this run | `{m.get('config')}` | - |")
    return L


def _pose_section(doc, meta):
    p = doc['pose']
    g = p['night_gain']
    L = ['', '## Pose: M_b (day) vs M_a (day u synthetic night)', '',
         'Toy val split (held out; training images are rendered on the fly from other '
         'indices) and its night twin (coco_to_night.py, the ISP), scored in one '
         '`tools/test.py` run per model (DomainCocoMetric: `coco/` and `coco-night/`).', '',
         '| model | day AP | night AP |', '|---|---|---|']
    for m in MODELS:
        L.append(f"| {m} | {fmt_num(p[m]['day']['AP'])} | {fmt_num(p[m]['night']['AP'])} |")
    L += ['', f"Night gain M_a - M_b: {fmt_num(g['AP'])} AP, 95% CI "
          f"{[round(v, 4) for v in g['ci95']] if g['ci95'] else '-'} (paired bootstrap over "
          'val images: AP recomputed on each resample, the same draw for both models, 1000 '
          'resamples, seed 0).', '']
    if meta.get('figures', {}).get('night_pairs'):
        L += ['Day / synthetic-night pairs of the toy val split:', '',
              f"![pairs]({meta['figures']['night_pairs']})", '']
    return L


def _no_threshold_notes(wd):
    """(model, method) -> why its fit gave no threshold, from the sweep's own rows."""
    notes = {}
    for m, mt in ((_load(osp.join(wd, 'table1', 'table1.json')) or {}).get('models') or {}).items():
        for r in mt.get('rows', []):
            if r.get('threshold') is None and r.get('method') != 'none' and r.get('note'):
                notes[m, r['method']] = r['note']
    return notes


def _table1_section(doc, wd):
    t, a = doc['thresholds'], doc['action']
    L = ['## Action: ST-GCN trained on M_b\'s well-lit poses', '',
         f"Well-lit held-out top-1: {_pct(a['well_lit_top1'])}% (it never saw a dark frame).",
         '', '### Table 1 (dark val, best method applied to dark test)', '',
         '| model | method | threshold | dark val top-1 (%) | dark test top-1 (%) |',
         '|---|---|---|---|---|']
    notes = _no_threshold_notes(wd)
    for m in MODELS:
        for meth in METHODS:
            r = t[m][meth]
            chosen = a[m]['method'] == meth
            thr = fmt_num(r['threshold'])
            if (m, meth) in notes:
                thr = f'none: {notes[m, meth]}'
            L.append(f"| {m} | {meth}{' (chosen)' if chosen else ''} | {thr} | "
                     f"{_pct(r['val_top1'])} | {_pct(a[m]['test_top1']) if chosen else ''} |")
    L += ['', f"**paper** (ARID-5 test, Otsu {PAPER['otsu_threshold']}): M_b "
          f"{100 * PAPER['M_b_top1']:.2f}%, M_a {100 * PAPER['M_a_top1']:.2f}%.", '']
    return L


def _fig3_section(figs):
    if not (figs.get('fig3_M_b') or figs.get('fig3_M_a')):
        return []
    L = ['### Fig. 3 analogue: keypoint scores on dark val, with the three thresholds', '',
         'Counts on a log axis: most dark scores lie near 0.', '']
    for m in MODELS:
        if figs.get(f'fig3_{m}'):
            L += [f'{m}:', '', f"![fig3 {m}]({figs[f'fig3_{m}']})", '']
    L += ['(**paper**, Fig. 3: the Otsu threshold on ARID is 0.507.)', '']
    return L


def _significance_section(doc, figs):
    a, s = doc['action'], doc['significance']
    L = ['### Section 4.4 / Fig. 4 analogue: M_a vs M_b on dark test', '',
         f"n = {s['n']} clips; M_a - M_b = {_pct(s['diff'])} points, 95% paired bootstrap CI "
         f"{[round(100 * v, 2) for v in s['ci95']] if s['ci95'] else '-'}; McNemar exact p = "
         f"{fmt_num(s['mcnemar_p'], 4)} (b = {s['b']} clips right under M_b only, c = {s['c']} "
         'under M_a only).', '']
    if figs.get('fig4'):
        L += [f"![fig4]({figs['fig4']})", '']
    for m in MODELS:
        if a[m]['confusion']:
            L += [f"{m} confusion (rows true, columns predicted; {', '.join(CLASSES)}):", '',
                  '| | ' + ' | '.join(CLASSES) + ' |', '|---' * (len(CLASSES) + 1) + '|']
            for c, row in zip(CLASSES, a[m]['confusion']):
                L.append(f'| {c} | ' + ' | '.join(str(v) for v in row) + ' |')
            L.append('')
    return L


def _run_section(doc, meta):
    L = ['## Run', '']
    load = meta.get('load')
    if load:
        L.append(f"Load average (1 min) when the full run started {load[0][0]:.1f}, at the report {load[1][0]:.1f} "
                 f"(2 cores shared with other jobs); {meta.get('threads')} thread(s) per step.")
    if meta.get('jobs', 1) > 1:
        L.append(f"Up to {meta['jobs']} stages ran at once, so the stage times overlap; the "
                 'total is the wall time of the whole run.')
    L += ['', '| stage | seconds |', '|---|---|']
    for k, v in (meta.get('timings') or {}).items():
        if not k.startswith('_'):
            L.append(f'| {k} | {v:.0f} |')
    L += [f"| **total** | {doc['wall_s']:.0f} |", '', '### Commands', '']
    for stage, cmds in (meta.get('commands') or {}).items():
        L.append(f'- {stage}:')
        L += [f'  - `{c}`' for c in cmds]
    return L


def markdown(doc, wd, meta):
    """REPORT.md text.

    Args:
        doc (dict): from :func:`collect`.
        wd (str): the work directory (figure paths are relative to it).
        meta (dict): ``timings``, ``commands``, ``load``, ``threads``, ``sizes``,
            ``figures`` (name -> path relative to ``wd``), ``well_lit_pose``,
            ``seed`` (run_demo's ``--seed``; None for the configs' own).
    """
    figs = meta.get('figures', {})
    L = (_claims_section(doc) + _shows_section(doc, meta) + _models_section(doc)
         + _pose_section(doc, meta)
         + _table1_section(doc, wd) + _fig3_section(figs) + _significance_section(doc, figs)
         + _run_section(doc, meta))
    return '\n'.join(L) + '\n'


def write_report(wd, meta):
    """Write ``report.json`` and ``REPORT.md`` into ``wd``; return the document."""
    doc = collect(wd, meta.get('timings'), meta.get('models'))
    atomic_dump_json(doc, osp.join(wd, 'report.json'), indent=2)
    atomic_write_text(osp.join(wd, 'REPORT.md'), markdown(doc, wd, meta))
    return doc
