"""The model zoo's tables, rendered from the metafiles: README's results block and ``docs/model_zoo.md``.

Both are generated (``tools/misc/update_metafile.py --render``), never edited:
:func:`render_readme_block` gives the block between :data:`MARK_START` and
:data:`MARK_END`, which :func:`replace_block` puts into README's text;
:func:`render_model_zoo` the whole page; :func:`render_zoo_files` writes (or
checks) both files. Measured Results and the paper's figures (``Paper
Results``) stand in separate columns.
"""
import os.path as osp

from ..fileio import atomic_write_text
from ..utils.cli import InputError
from .metafile import load_index

__all__ = ['render_readme_block', 'render_model_zoo', 'replace_block', 'render_zoo_files',
           'MARK_START', 'MARK_END']

MARK_START = '<!-- model-zoo:start -->'
MARK_END = '<!-- model-zoo:end -->'
_GENERATED = ('<!-- generated from configs/*/metafile.yml by '
              '`tools/misc/update_metafile.py --render`; edit the metafiles, not this -->')


def _fmt_count(n, unit):
    if n is None:
        return ''
    for scale, suffix in ((1e9, 'G'), (1e6, 'M'), (1e3, 'k')):
        if n >= scale:
            return f'{n / scale:.2f}{suffix}'
    return f'{n}{unit}'


def _fmt_metrics(metrics, first_only=False):
    items = list(metrics.items())[:1] if first_only else metrics.items()
    return ', '.join(f'{k} {v}' for k, v in items)


def _results_cell(results, first_only):
    return '<br>'.join(f'{r["Dataset"]}: {_fmt_metrics(r["Metrics"], first_only)}'
                       for r in results or [])


def _paper_cell(results):
    return '<br>'.join(f'{r["Dataset"]}: {_fmt_metrics(r["Metrics"])}'
                       + (f' ({r["Source"]})' if r.get('Source') else '')
                       for r in results or [])


def _weights_cell(m, link_prefix=''):
    w = m.get('Weights')
    if not w:
        return 'not published'
    sha = m.get('Weights SHA256') or ''
    label = osp.basename(w)
    target = w if '://' in w else link_prefix + w
    return f'[{label}]({target})' + (f' sha256 `{sha[:16]}…`' if sha else '')


def _models(index_path):
    for rel, data in load_index(index_path):
        for m in data['Models']:
            yield rel, data, m


def render_readme_block(index_path='model-index.yml'):
    """README's results table, between the model-zoo markers.

    One row a model: its measured headline (first) metric per dataset, and
    in a separate column what the paper reports.
    """
    rows = ['| Model | Trained on | Measured here | Reported by the paper '
            '(not measured here) | Weights |', '|---|---|---|---|---|']
    for _, _, m in _models(index_path):
        rows.append('| ' + ' | '.join([
            f'[{m["Name"]}]({m["Config"]})',
            m.get('Metadata', {}).get('Training Data', ''),
            _results_cell(m.get('Results'), True) or 'not trained here',
            _paper_cell(m.get('Paper Results')),
            _weights_cell(m)]) + ' |')
    return '\n'.join([MARK_START, _GENERATED, '', *rows, '',
                      'All metrics: [docs/model_zoo.md](docs/model_zoo.md).', MARK_END])


def render_model_zoo(index_path='model-index.yml'):
    """The whole of ``docs/model_zoo.md``, generated from the metafiles."""
    out = ['# Model zoo', '', _GENERATED, '',
           'Every number here was measured by `tools/test.py` and written into the '
           'metafiles by `tools/misc/update_metafile.py`, except those in the column '
           '"Reported by the paper", which the paper reports and which were not '
           'reproduced here. Published checkpoints are named `<config>_<date>-<sha8>.pth`; '
           'every load of a file so named checks its sha256 against the name, other '
           'names load unchecked (`lowlight_mm/checkpoint.py`). Epochs, batch size and '
           "training data come from the checkpoint's `meta.cfg`, the config training ran "
           'with; a checkpoint without one is refused unless `--config-fallback` says to '
           'read them from the config file. '
           'Toy-world entries are trained and tested on the procedural toy world and say '
           'nothing about real data. Params are counted on the built model; FLOPs are '
           "mmengine.analysis's count (one per multiply-accumulate, as fvcore and upstream "
           'metafiles count) for the one-sample input shown.', '',
           'Adding a model (each number comes from a tool):', '', '```bash',
           'python tools/test.py CONFIG CKPT --out metrics.json',
           'python tools/model_converters/publish_model.py CKPT checkpoints/NAME',
           'python tools/misc/update_metafile.py configs/pose/metafile.yml --config CONFIG \\',
           "    --metrics metrics.json --dataset coco='COCO val2017' \\",
           '    --checkpoint checkpoints/NAME_<YYYYMMDD>-<sha8>.pth --render',
           '```', '']
    for rel, data in load_index(index_path):
        out += [f'## `{rel}`', '']
        for c in data['Collections']:
            paper = c.get('Paper') or {}
            title = paper.get('Title', '') if isinstance(paper, dict) else paper
            url = paper.get('URL') if isinstance(paper, dict) else None
            out.append(f'- **{c["Name"]}**: ' + (f'[{title}]({url})' if url else title))
        out += ['', '| Model | Collection | Trained on | Epochs / iterations | Batch | Params | '
                'FLOPs (input) | Measured here | Reported by the paper (not measured here) | '
                'Weights |', '|---|---|---|---|---|---|---|---|---|---|']
        for m in data['Models']:
            md = m.get('Metadata', {})
            flops = _fmt_count(md.get('FLOPs'), '')
            if flops and md.get('FLOPs Input'):
                flops += f' ({md["FLOPs Input"]})'
            out.append('| ' + ' | '.join([
                f'[{m["Name"]}](../{m["Config"]})', m.get('In Collection', ''),
                md.get('Training Data', ''), _schedule(md),
                str(md.get('Batch Size', '')), _fmt_count(md.get('Parameters'), ''), flops,
                _results_cell(m.get('Results'), False) or 'not trained here',
                _paper_cell(m.get('Paper Results')), _weights_cell(m, '../')]) + ' |')
        trained = [(m['Name'], m['Metadata']['Training Resources']) for m in data['Models']
                   if (m.get('Metadata') or {}).get('Training Resources')]
        if trained:
            out += ['', 'How they were trained:', '']
            out += [f'- **{name}**: {how}' for name, how in trained]
        out.append('')
    return '\n'.join(out)


def _schedule(md):
    """The Epochs / iterations cell: ``12`` (epochs) or ``1950 it``."""
    if md.get('Epochs') is not None:
        return str(md['Epochs'])
    return f"{md['Iterations']} it" if md.get('Iterations') is not None else ''


def replace_block(text, block):
    """``text`` with its model-zoo block (markers included) replaced by ``block``.

    Raises:
        ValueError: ``text`` lacks the markers, or has them out of order.
    """
    i, j = text.find(MARK_START), text.find(MARK_END)
    if i < 0 or j < i:
        raise ValueError(f'no {MARK_START} ... {MARK_END} block')
    return text[:i] + block + text[j + len(MARK_END):]


def render_zoo_files(index_path, readme, zoo_doc, write=True):
    """Render ``docs/model_zoo.md`` and README's block from ``index_path``, and write
    the files whose text differs (``write=False``: only say which).

    A README without the markers is left alone (a note says so).

    Returns:
        tuple: ``(stale, block, notes)``: the paths whose text differed from the
        rendering (written unless ``write`` is False), README's block, and notes.

    Raises:
        InputError: ``index_path`` does not exist.
    """
    if not osp.isfile(index_path):
        raise InputError(f'{index_path}: no such model index')
    block = render_readme_block(index_path)
    wanted, notes = {zoo_doc: render_model_zoo(index_path) + '\n'}, []
    if osp.isfile(readme):
        with open(readme) as f:
            text = f.read()
        try:
            wanted[readme] = replace_block(text, block)
        except ValueError:
            notes.append(f'{readme}: no model-zoo markers; block not written there')
    stale = []
    for path, text in wanted.items():
        if osp.isfile(path):
            with open(path) as f:
                if f.read() == text:
                    continue
        stale.append(path)
    if write:
        for path in stale:
            atomic_write_text(path, wanted[path])
    return stale, block, notes
