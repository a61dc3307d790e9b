"""The package's import graph: no circles, no upward arrows (docs/architecture.md, "Import layers").

The graph is read from the source with ``ast``: every ``import`` of a
``lowlight_mm`` module, at module level and inside functions alike, so that
an import moved into a function to hide a circle still counts. An edge goes
to the module named (``from .x import y`` is an edge to ``x.y`` when ``y`` is
a module, else to ``x``).
"""
import ast
import os
import os.path as osp
import re

ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
PKG = osp.join(ROOT, 'lowlight_mm')
DOC = osp.join(ROOT, 'docs', 'architecture.md')

# docs/architecture.md's layers, lowest floor first; each module imports only
# its own layer and those before it. A name stands for the module and all
# below it; the longest name that matches a module places it.
LAYERS = (
    ('stdlib only', ('lowlight_mm', 'lowlight_mm.version', 'lowlight_mm.utils',
                     'lowlight_mm.fileio', 'lowlight_mm.jobs', 'lowlight_mm.compat', 'lowlight_mm.checkpoint')),
    ('torch-free cores', ('lowlight_mm.bridge', 'lowlight_mm.thresholds', 'lowlight_mm.social',
                          'lowlight_mm.lowlight')),
    ('pure numpy/scipy/cv2', (
        'lowlight_mm.testing', 'lowlight_mm.datasets',
        'lowlight_mm.datasets.toy', 'lowlight_mm.datasets.toy_actions',
        'lowlight_mm.datasets.toy_videos', 'lowlight_mm.datasets.toy_video_sets',
        'lowlight_mm.datasets.arid', 'lowlight_mm.evaluation')),
    ('mmengine', ('lowlight_mm.engine', 'lowlight_mm.evaluation.run_test',
                  'lowlight_mm.evaluation.sweep')),
    ('mmpose', ('lowlight_mm.models', 'lowlight_mm.datasets.coco_night',
                'lowlight_mm.datasets.toy_online', 'lowlight_mm.datasets.transforms',
                'lowlight_mm.evaluation.pose_metrics')),
    ('mmaction2', ('lowlight_mm.action',)),
    ('composition', ('lowlight_mm.apis',)),
)


def package_modules():
    """module name -> (path, is a package's ``__init__``)."""
    mods = {}
    for d, _, files in os.walk(PKG):
        for f in files:
            if f.endswith('.py'):
                path = osp.join(d, f)
                name = osp.relpath(path, ROOT)[:-3].replace(os.sep, '.')
                init = name.endswith('.__init__')
                mods[name[:-len('.__init__')] if init else name] = (path, init)
    return mods


def _targets(module, is_init, node, mods):
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split('.')[0] == 'lowlight_mm']
    base = node.module or ''
    if node.level:  # relative: from the module's package, up level - 1
        parts = module.split('.') if is_init else module.split('.')[:-1]
        parts = parts[:len(parts) - (node.level - 1)]
        base = '.'.join(parts + ([base] if base else []))
    if base.split('.')[0] != 'lowlight_mm':
        return []
    return [f'{base}.{a.name}' if f'{base}.{a.name}' in mods else base for a in node.names]


def import_edges():
    """{(importer, imported)}: every import of a package module by another."""
    mods = package_modules()
    edges = {}
    for module, (path, is_init) in mods.items():
        with open(path) as f:
            tree = ast.parse(f.read(), path)
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for t in _targets(module, is_init, node, mods):
                while t not in mods and '.' in t:
                    t = t.rsplit('.', 1)[0]
                if t != module:
                    edges.setdefault((module, t), f'{osp.relpath(path, ROOT)}:{node.lineno}')
    return mods, edges


def layer_of(module):
    best = None
    for rank, (_, names) in enumerate(LAYERS):
        for n in names:
            if module == n or module.startswith(n + '.'):
                if best is None or len(n) > len(best[1]):
                    best = (rank, n)
    return None if best is None else best[0]


def circles(nodes, edges):
    """The strongly connected components of more than one module (Tarjan)."""
    succ = {n: sorted(b for a, b in edges if a == n) for n in nodes}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def test_every_module_has_a_layer():
    mods = package_modules()
    assert [m for m in sorted(mods) if layer_of(m) is None] == []


def test_no_upward_arrow():
    mods, edges = import_edges()
    up = [f'{a} ({LAYERS[layer_of(a)][0]}) -> {b} ({LAYERS[layer_of(b)][0]}) at {where}'
          for (a, b), where in sorted(edges.items()) if layer_of(b) > layer_of(a)]
    assert not up, f'{len(up)} upward import(s):\n' + '\n'.join(up)


def test_no_circle():
    mods, edges = import_edges()
    found = circles(mods, edges)
    text = []
    for comp in found:
        inside = sorted((a, b) for a, b in edges if a in comp and b in comp)
        text.append(' <-> '.join(comp) + ':\n' + '\n'.join(
            f'    {a} -> {b} at {edges[a, b]}' for a, b in inside))
    assert not found, f'{len(found)} circle(s):\n' + '\n'.join(text)


def test_the_graph_reader_sees_function_level_and_relative_imports(tmp_path):
    """On known code: a relative import inside a function is an edge, and a
    circle through it is found."""
    src = ast.parse('def f():\n    from ..b import g\n    from . import c\n')
    mods = {'lowlight_mm.p.a': None, 'lowlight_mm.b': None, 'lowlight_mm.p.c': None}
    got = [t for n in ast.walk(src) if isinstance(n, ast.ImportFrom)
           for t in _targets('lowlight_mm.p.a', False, n, mods)]
    assert got == ['lowlight_mm.b', 'lowlight_mm.p.c']
    assert circles({'x', 'y', 'z'}, {('x', 'y'), ('y', 'x'), ('y', 'z')}) == [['x', 'y']]


def test_the_layers_are_the_docs():
    """The layer names, in order, are the rows of docs/architecture.md's table."""
    with open(DOC) as f:
        text = f.read()
    section = text.split('## Import layers', 1)[1].split('\n## ', 1)[0]
    rows = [r.split('|')[1].strip() for r in section.splitlines()
            if r.startswith('| ') and not r.startswith('| layer')]
    assert rows[:len(LAYERS)] == [name for name, _ in LAYERS]
    # and every package the docs' table names in a layer row is placed in that layer
    for rank, (name, _) in enumerate(LAYERS):
        row = next(r for r in section.splitlines() if r.startswith(f'| {name} |'))
        cell = row.split('|')[2]
        for pkg in re.findall(r'`(\w+)/`', re.sub(r'\([^()]*\)', '', cell)):
            assert layer_of(f'lowlight_mm.{pkg}') == rank, (pkg, name)
