"""Model-zoo metafiles (OpenMMLab's schema): reading and writing them, and one entry written from measurements.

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
metrics JSON (:func:`read_metrics`), the config and the published checkpoint
(:mod:`.model_facts`: parameters and FLOPs counted on the built model, the
checkpoint's sha256 and training meta): no number is typed by hand.
:mod:`.model_zoo` renders README's results table and ``docs/model_zoo.md``
from the metafiles.
"""
import copy
import json
import math
import os.path as osp
import warnings

import yaml

from ..utils.cli import InputError
from ..utils.json_files import read_json
from .model_facts import checkpoint_facts, config_metadata

__all__ = ['TASKS', 'read_metrics', 'results_from_metrics', 'update_model_entry',
           'parse_paper_results', 'load_metafile', 'dump_metafile', 'load_index', 'repo_root_of']

#: OpenMMLab's task names, by the config's default_scope.
TASKS = {'mmpose': 'Body 2D Keypoint', 'mmaction': 'Skeleton-based Action Recognition'}
_DECIMALS = 4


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


def load_index(index_path):
    """The metafiles a ``model-index.yml`` imports.

    Returns:
        list[tuple[str, dict]]: (path relative to the index, metafile data).
    """
    with open(index_path) as f:
        index = yaml.safe_load(f) or {}
    base = osp.dirname(osp.abspath(index_path))
    return [(rel, load_metafile(osp.join(base, rel))) for rel in index.get('Import', [])]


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
    data = read_json(path, InputError, missing='no such metrics file')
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


# ---------------------------------------------------------------------------
# One entry
# ---------------------------------------------------------------------------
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


def parse_paper_results(text, option='--paper-results'):
    """``Paper Results`` given as JSON text: a list of ``{Task, Dataset, Metrics,
    Source}`` objects (``Source`` optional).

    Raises:
        InputError: ``<option>: not JSON (...)``, or not such a list.
    """
    try:
        paper = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f'{option}: not JSON ({e})') from None
    if not isinstance(paper, list) or not all(
            isinstance(r, dict) and {'Task', 'Dataset', 'Metrics'} <= set(r) for r in paper):
        raise InputError(f'{option}: expected a JSON list of '
                         '{"Task", "Dataset", "Metrics", "Source"} objects')
    return paper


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
        weights, sha256, ckpt_meta = checkpoint_facts(checkpoint, sha256)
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
