"""Model-zoo metafiles (OpenMMLab's schema) written from measurements, and tables rendered from them.

A metafile (``configs/<pose|action>/metafile.yml``) holds ``Collections``
(Name, README, Paper) and ``Models``, each with Name, Config, In Collection,
Metadata (Architecture, Training Data, Epochs, Batch Size, Training
Resources, Parameters, FLOPs), Results (a list of ``{Task, Dataset,
Metrics}``) and Weights, as mmpose's and mmaction2's do; the root
``model-index.yml`` imports them and ships as ``lowlight_mm/.mim/model-index.yml``,
where ``mim search`` looks. Two fields of our own:

* ``Weights SHA256``: the full digest of the published file (its name carries
  the first 8 hex, checked on every load, see :mod:`lowlight_mm.checkpoint`).
* ``Paper Results``: figures *reported by the paper*, in the Results layout
  plus a ``Source``. They are never measured here, never in ``Results``, and
  the renderer shows them only in their own column.

:func:`update_model_entry` fills an entry from a ``tools/test.py --out``
metrics JSON, the config (parameters and FLOPs counted on the built model)
and the published checkpoint (its sha256 and training meta): no number is
typed by hand. :func:`render_readme_block` and :func:`render_model_zoo`
produce README's results table and ``docs/model_zoo.md`` from the metafiles.
"""
import copy
import json
import math
import os.path as osp
import re
import warnings

import yaml

from ..utils.cli import InputError
from ..utils.pipelines import find_pipeline, find_transform, iter_datasets

__all__ = ['TASKS', 'read_metrics', 'results_from_metrics', 'config_metadata',
           'update_model_entry', 'load_metafile', 'dump_metafile', 'load_index',
           'render_readme_block', 'render_model_zoo', 'replace_block', 'MARK_START',
           'MARK_END', 'repo_root_of']

#: OpenMMLab's task names, by the config's default_scope.
TASKS = {'mmpose': 'Body 2D Keypoint', 'mmaction': 'Skeleton-based Action Recognition'}
MARK_START = '<!-- model-zoo:start -->'
MARK_END = '<!-- model-zoo:end -->'
_GENERATED = ('<!-- generated from configs/*/metafile.yml by '
              '`tools/misc/update_metafile.py --render`; edit the metafiles, not this -->')
# Significant decimals kept from a metric (the evaluators' own floats carry noise digits).
_DECIMALS = 4
# V (joints) of mmaction2's skeleton graph layouts, for the FLOPs input.
_GRAPH_JOINTS = {'coco': 17, 'openpose': 18, 'nturgb+d': 25}


# ---------------------------------------------------------------------------
# YAML
# ---------------------------------------------------------------------------
def load_metafile(path):
    """Read a metafile; a missing file is an empty one.

    Returns:
        dict: with ``Collections`` and ``Models`` lists.
    """
    if not osp.exists(path):
        return {'Collections': [], 'Models': []}
    with open(path) as f:
        try:
            data = yaml.safe_load(f) or {}
        except yaml.YAMLError as e:
            raise InputError(f'{path}: not valid YAML ({str(e).splitlines()[0]})') from None
    if not isinstance(data, dict):
        raise InputError(f'{path}: expected a mapping with Collections and Models')
    data.setdefault('Collections', [])
    data.setdefault('Models', [])
    return data


class _Dumper(yaml.SafeDumper):
    """Block-style YAML without anchors (a metafile is read by people)."""

    def ignore_aliases(self, data):
        return True


def dump_metafile(data, path):
    """Write a metafile atomically, keys in the upstream order."""

    from ..fileio import atomic_write_text
    text = yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True,
                     default_flow_style=False, width=100)
    atomic_write_text(path, text)


def repo_root_of(metafile):
    """The repository (or ``.mim``) root above ``<root>/configs/<x>/metafile.yml``."""
    return osp.dirname(osp.dirname(osp.dirname(osp.abspath(metafile))))


# ---------------------------------------------------------------------------
# Measurements
# ---------------------------------------------------------------------------
def read_metrics(path):
    """Read a ``tools/test.py --out`` JSON.

    Args:
        path (str): the file.

    Returns:
        tuple[dict, dict]: ``{'<prefix>/<metric>': float}`` (finite numbers
        only) and the run's ``meta`` (empty if the file has none).

    Raises:
        InputError: not JSON, not an object, or no numeric ``prefix/name`` entry.
    """
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise InputError(f'{path}: no such metrics file') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f'{path}: not valid JSON ({e})') from None
    if not isinstance(data, dict):
        raise InputError(f'{path}: expected a JSON object of metrics, got {type(data).__name__}')
    meta = data.get('meta') if isinstance(data.get('meta'), dict) else {}
    metrics = {}
    for k, v in data.items():
        if k == 'meta' or '/' not in k:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f'{path}: metric {k!r} is {v!r}, expected a finite number')
        metrics[k] = v
    if not metrics:
        raise InputError(f"{path}: holds no '<prefix>/<metric>' numbers (a tools/test.py "
                         '--out file was expected)')
    return metrics, meta


def _round(v):
    return int(v) if isinstance(v, int) else round(float(v), _DECIMALS)


def results_from_metrics(metrics, task, datasets=None):
    """Group ``prefix/metric`` numbers into metafile Results, one per prefix.

    Args:
        metrics (dict): ``{'coco/AP': 0.7, 'coco-night/AP': 0.6, ...}``.
        task (str): the Results' Task.
        datasets (dict, optional): prefix -> Dataset name; a prefix not in
            it names its dataset itself.

    Returns:
        list[dict]: ``[{'Task', 'Dataset', 'Metrics': {name: value}}]`` in the
        metrics' order.
    """
    datasets = datasets or {}
    by_prefix = {}
    for key, value in metrics.items():
        prefix, name = key.rsplit('/', 1)
        by_prefix.setdefault(prefix, {})[name] = _round(value)
    return [{'Task': task, 'Dataset': datasets.get(p, p), 'Metrics': m}
            for p, m in by_prefix.items()]


def _build_model(cfg):
    import importlib

    from mmengine.registry import DefaultScope
    scope = cfg.get('default_scope', 'mmpose')
    registry = importlib.import_module(f'{scope}.registry')
    with DefaultScope.overwrite_default_scope(scope):
        return registry.MODELS.build(cfg.model).eval()


def _find_transform(pipeline, name):
    i = find_transform(pipeline, name)
    return None if i is None else pipeline[i]


def _test_pipeline(cfg):
    """The test dataset's pipeline (through dataset wrappers), else ``val/test_pipeline``."""
    test_ds = cfg.get('test_dataloader', {}).get('dataset', {})
    try:
        pipeline = find_pipeline(test_ds)[1]
    except KeyError:
        pipeline = None
    return pipeline or cfg.get('val_pipeline') or cfg.get('test_pipeline')


def _flops_input(cfg):
    """The one-sample input that FLOPs are counted on, or (None, reason)."""
    import torch
    scope = cfg.get('default_scope')
    pipeline = _test_pipeline(cfg)
    if scope == 'mmpose':
        affine = _find_transform(pipeline, 'TopdownAffine')
        if affine is None:
            return None, 'no TopdownAffine in the test pipeline to take the input size from'
        w, h = affine['input_size']
        return (torch.zeros(1, 3, h, w), None), None
    if scope == 'mmaction':
        frames = _find_transform(pipeline, 'UniformSampleFrames')
        fmt = _find_transform(pipeline, 'FormatGCNInput')
        layout = cfg.model.get('backbone', {}).get('graph_cfg', {}).get('layout')
        if frames is None or fmt is None or layout not in _GRAPH_JOINTS:
            return None, ('the test pipeline lacks UniformSampleFrames/FormatGCNInput or the '
                          'graph layout is unknown')
        c = cfg.model.backbone.get('in_channels', 3)
        x = torch.zeros(1, frames.get('num_clips', 1), fmt.get('num_person', 2),
                        frames['clip_len'], _GRAPH_JOINTS[layout], c)
        return (x, None), None
    return None, f'no FLOPs input rule for default_scope {scope!r}'


def _measure_flops(model, cfg):
    """FLOPs (multiply-accumulates, mmengine's/fvcore's convention) of one sample."""
    inputs, reason = _flops_input(cfg)
    if inputs is None:
        return None, None, reason
    try:
        import torch
        from mmengine.analysis import FlopAnalyzer
        analyzer = FlopAnalyzer(model, inputs)
        analyzer.unsupported_ops_warnings(False)
        analyzer.uncalled_modules_warnings(False)
        with torch.no_grad():
            flops = int(analyzer.total())
    except Exception as e:  # tracing fails on some ops; the entry goes without FLOPs
        return None, None, f'mmengine.analysis failed: {type(e).__name__}: {e}'
    return flops, 'x'.join(str(d) for d in inputs[0].shape), None


def _training_cfg(config, checkpoint_meta, checkpoint=None, config_fallback=False):
    """The config training actually ran with: the checkpoint's ``meta.cfg``.

    Returns:
        tuple[Config, str | None]: the config, and a note when the config
        file stands in for a named checkpoint's (a URL, or ``config_fallback``).

    Raises:
        InputError: the checkpoint's meta has no usable ``cfg`` and
            ``config_fallback`` is off; the config file may differ from what
            training ran (command-line overrides, a later edit).
    """
    from mmengine.config import Config

    from ..utils.config_text import literal_config
    if checkpoint_meta is None:  # no checkpoint, or a URL that is not read here
        return config, None if checkpoint is None else (
            f'training facts read from the config file ({checkpoint} is not read here)')
    text = checkpoint_meta.get('cfg')
    if not text:
        why = "its meta has no 'cfg'"
    else:
        try:
            # read as data, never run: a checkpoint is someone else's file
            return Config(literal_config(text)), None
        except ValueError as e:
            why = f"its meta.cfg cannot be parsed as plain config data ({e})"
    if not config_fallback:
        raise InputError(f'checkpoint {checkpoint or "(meta given)"}: {why}, so the config '
                         'training ran with is unknown; pass config_fallback=True '
                         '(--config-fallback) to describe it by the config file')
    return config, f'training facts read from the config file: the checkpoint {why}'


def _dataset_name(ds):
    """'<type> <data_root><ann_file>' of one dataset config, or None."""
    where = (ds.get('data_root') or '') + (ds.get('ann_file') or '')
    mode = f"(mode={ds['mode']!r})" if isinstance(ds.get('mode'), str) else None
    return ' '.join(filter(None, (ds.get('type'), where, mode))) or None


def _dataset_names(ds):
    """The names of a (possibly wrapped) training dataset's datasets, joined by ' + '."""
    if ds is None:
        return None
    return ' + '.join(filter(None, (_dataset_name(d) for _, d in iter_datasets(ds)))) or None


def config_metadata(config, checkpoint_meta=None, flops=True, checkpoint=None,
                    config_fallback=False):
    """Metadata measured from a config: architecture, schedule, parameters, FLOPs.

    Args:
        config (str | mmengine.Config): the model's config.
        checkpoint_meta (dict, optional): the published checkpoint's ``meta``;
            its ``epoch`` and ``cfg`` (the config training ran with, command
            line overrides included) take precedence over the config file.
        flops (bool): count FLOPs with mmengine.analysis.
        checkpoint (str, optional): the checkpoint's name, for messages.
        config_fallback (bool): when ``checkpoint_meta`` has no usable
            ``cfg``, read the training facts from ``config`` (with a note)
            instead of raising.

    Returns:
        tuple[dict, list[str]]: the Metadata fields and notes on what was
        omitted and why.

    Raises:
        InputError: ``checkpoint_meta`` has no usable ``cfg`` and
            ``config_fallback`` is off.
    """
    from mmengine.config import Config
    cfg = Config.fromfile(config) if isinstance(config, str) else config
    train_cfg, note = _training_cfg(cfg, checkpoint_meta, checkpoint, config_fallback)
    notes = [note] if note else []
    model_cfg = cfg.model
    arch = [model_cfg.get(part, {}).get('type') for part in ('backbone', 'neck', 'head',
                                                              'cls_head')]
    md = {'Architecture': [a for a in arch if a]}
    loader = train_cfg.get('train_dataloader') or {}
    data = _dataset_names(loader.get('dataset'))
    if data:
        md['Training Data'] = data
    loop = train_cfg.get('train_cfg') or {}
    meta = checkpoint_meta or {}
    if loop.get('type') == 'IterBasedTrainLoop' or 'max_iters' in loop:
        # An iteration-based run has no epochs (mmengine still saves epoch=0).
        iters = meta.get('iter', loop.get('max_iters'))
        if iters is not None:
            md['Iterations'] = int(iters)
    else:
        epochs = meta.get('epoch', loop.get('max_epochs'))
        if epochs is not None:
            md['Epochs'] = int(epochs)
    if loader.get('batch_size') is not None:
        md['Batch Size'] = int(loader['batch_size'])

    model = _build_model(cfg)
    md['Parameters'] = int(sum(p.numel() for p in model.parameters()))
    if flops:
        n, shape, reason = _measure_flops(model, cfg)
        if n is None:
            notes.append(f'FLOPs omitted: {reason}')
        else:
            md['FLOPs'] = n
            md['FLOPs Input'] = shape
    return md, notes


def _checkpoint_facts(checkpoint, sha256):
    """(Weights, sha256, meta) of a published checkpoint path or URL."""
    from ..checkpoint import expected_hash_prefix, file_sha256, load_checkpoint_file
    if '://' in checkpoint:
        if not sha256:
            raise InputError(f'{checkpoint}: a URL needs --sha256 (the full digest '
                             'publish_model.py printed)')
        meta = None
    else:
        if not osp.isfile(checkpoint):
            raise InputError(f'{checkpoint}: no such checkpoint file')
        ckpt = load_checkpoint_file(checkpoint)  # verifies the name's hash first
        actual = file_sha256(checkpoint)
        if sha256 and sha256 != actual:
            raise InputError(f'{checkpoint}: sha256 is {actual}, not the given {sha256}')
        sha256 = actual
        meta = ckpt.get('meta') if isinstance(ckpt, dict) else None
    if not re.fullmatch(r'[0-9a-f]{64}', sha256 or ''):
        raise InputError(f'{checkpoint}: {sha256!r} is not a full sha256 hex digest')
    promised = expected_hash_prefix(checkpoint)
    if promised is None:
        raise InputError(f'{checkpoint}: not a published name (..._<date>-<sha8>.pth); '
                         'publish it with tools/model_converters/publish_model.py')
    if not sha256.startswith(promised):
        raise InputError(f'{checkpoint}: name promises sha256 {promised}..., given {sha256}')
    return checkpoint, sha256, meta


def _relative(path, root):
    a = osp.abspath(path)
    return osp.relpath(a, root) if a.startswith(root + osp.sep) else path


def _entry_config(config, metafile, root):
    """The entry's config: ``(cfg, path relative to the repository, default_scope)``."""
    from mmengine.config import Config
    if not osp.isfile(config):
        raise InputError(f'{config}: no such config file')
    rel_config = _relative(config, root)
    if osp.isabs(rel_config):
        raise InputError(f'{config}: not inside the repository of {metafile} ({root})')
    cfg = Config.fromfile(config)
    scope = cfg.get('default_scope')
    if scope not in TASKS:
        raise InputError(f'{config}: default_scope {scope!r} is none of {sorted(TASKS)}')
    return cfg, rel_config, scope


def _entry_collection(data, entry, collection, metafile):
    """The entry's In Collection: the given one, the entry's, or the metafile's only one."""
    coll_names = [c.get('Name') for c in data['Collections']]
    collection = collection or entry.get('In Collection') or (
        coll_names[0] if len(coll_names) == 1 else None)
    if collection not in coll_names:
        raise InputError(f'{metafile}: no Collection {collection!r} (has {coll_names}); '
                         'add it to Collections first')
    return collection


def _merged_results(results, measured, task, datasets):
    """The entry's Results, each measured Dataset's replacing the old one of that Dataset."""
    results = list(results or [])
    for metrics in measured:
        for res in results_from_metrics(metrics, task, datasets):
            results = [r for r in results if r.get('Dataset') != res['Dataset']] + [res]
    return results


def _override_metadata(md, old, training_data, training_resources, extra_metadata):
    """The given Metadata over the measured; the old entry's Training Resources kept."""
    if training_data:
        md['Training Data'] = training_data
    if training_resources:
        md['Training Resources'] = training_resources
    elif (old or {}).get('Metadata', {}).get('Training Resources'):
        md['Training Resources'] = old['Metadata']['Training Resources']
    md.update(extra_metadata or {})


def update_model_entry(metafile, name, config, metrics_json=None, checkpoint=None, *,
                       sha256=None, collection=None, datasets=None, training_data=None,
                       training_resources=None, paper_results=None, flops=True,
                       extra_metadata=None, config_fallback=False):
    """Write or update one model's entry of a metafile from measurements.

    Args:
        metafile (str): ``configs/<x>/metafile.yml`` (created if missing).
        name (str): the model's Name (by convention the config's stem).
        config (str): its config file, inside the metafile's repository.
        metrics_json (str | Sequence[str], optional): ``tools/test.py --out``
            files; their Results replace the entry's Results of the same
            Dataset, others are kept.
        checkpoint (str, optional): the published checkpoint, a local path
            (hashed here) or a URL (``sha256`` required).
        sha256 (str, optional): its full digest; checked against a local file.
        collection (str, optional): In Collection; must be a Collection of the
            metafile; default: the entry's, or the metafile's only one.
        datasets (dict, optional): metric prefix -> Dataset name, e.g.
            ``{'coco': 'COCO val2017', 'coco-night': 'COCO-night val2017'}``.
        training_data (str, optional): replaces the Training Data read from
            the training config.
        training_resources (str, optional): e.g. ``'1x H100'``.
        paper_results (list[dict], optional): replaces ``Paper Results``
            (figures reported by the paper, each ``{Task, Dataset, Metrics,
            Source}``); kept as they are when None.
        flops (bool): count FLOPs.
        extra_metadata (dict, optional): further Metadata fields.
        config_fallback (bool): see :func:`config_metadata`.

    Returns:
        tuple[dict, list[str]]: the entry as written and notes (omissions).

    Raises:
        InputError: bad metrics file, checkpoint, config or collection.
    """
    root = repo_root_of(metafile)
    # The cheap checks first: a bad metrics file fails before a model is built.
    measured = [read_metrics(p)[0] for p in (
        [metrics_json] if isinstance(metrics_json, str) else metrics_json or [])]
    cfg, rel_config, scope = _entry_config(config, metafile, root)

    data = load_metafile(metafile)
    models = data['Models']
    old = next((m for m in models if m.get('Name') == name), None)
    entry = copy.deepcopy(old) if old else {'Name': name}
    collection = _entry_collection(data, entry, collection, metafile)

    weights, ckpt_meta = entry.get('Weights'), None
    if checkpoint:
        weights, sha256, ckpt_meta = _checkpoint_facts(checkpoint, sha256)
        weights = _relative(weights, root) if '://' not in weights else weights

    md, notes = config_metadata(cfg, ckpt_meta, flops=flops, checkpoint=checkpoint,
                                config_fallback=config_fallback)
    _override_metadata(md, old, training_data, training_resources, extra_metadata)
    results = _merged_results(entry.get('Results'), measured, TASKS[scope], datasets)
    new = {'Name': name, 'Config': rel_config, 'In Collection': collection, 'Metadata': md}
    if results:
        new['Results'] = results
    if weights:
        new['Weights'] = weights
        new['Weights SHA256'] = sha256 if checkpoint else entry.get('Weights SHA256')
    pr = paper_results if paper_results is not None else entry.get('Paper Results')
    if pr:
        new['Paper Results'] = pr
    for k, v in entry.items():  # fields of our own or upstream's we do not compute
        new.setdefault(k, v)

    data['Models'] = [new if m is old else m for m in models] if old else models + [new]
    dump_metafile(data, metafile)
    for n in notes:
        warnings.warn(f'{name}: {n}')
    return new, notes


# ---------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------
def load_index(index_path):
    """The metafiles a ``model-index.yml`` imports.

    Returns:
        list[tuple[str, dict]]: (path relative to the index, metafile data).
    """
    with open(index_path) as f:
        index = yaml.safe_load(f) or {}
    base = osp.dirname(osp.abspath(index_path))
    return [(rel, load_metafile(osp.join(base, rel))) for rel in index.get('Import', [])]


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
