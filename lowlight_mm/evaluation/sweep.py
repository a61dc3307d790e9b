"""Table 1: per pose model, pick the threshold method on validation, test it once.

For each pose model (its validation and test skeleton annotations):

1. fit every method's threshold (Otsu, GMM, WMM; ``none``; fixed values) on
   the keypoint scores of the validation clips (:mod:`lowlight_mm.thresholds`);
2. evaluate the action model on the validation clips with each threshold;
3. choose the method with the best validation top-1 (a tie goes to the method
   listed first);
4. evaluate the test clips once, with the chosen threshold.

Each evaluation is :func:`lowlight_mm.evaluation.run_test.run_test`, the run of
``tools/test.py``, with the row's annotation file, split and threshold as
``--cfg-options``. Results are cached in ``<out_dir>/cache``, keyed by the
hashes of the config, the checkpoint and the annotation file, the split, the
method and the threshold, so a second run reuses every row already computed.
numpy and the stdlib at import; mmengine when a row is evaluated.
"""
import csv
import dataclasses
import hashlib
import io
import json
import math
import os.path as osp
import pickle
import shutil
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..fileio import atomic_dump_json, atomic_path, atomic_write_text, file_sha256
from ..thresholds import ThresholdError, fit_threshold, save_thresholds
from ..utils.cli import InputError
from ..utils.json_files import read_json_or_none
from ..utils.pipelines import find_transform, iter_datasets
from .classification import json_safe

__all__ = ['SWEEP_FORMAT', 'SweepInputError', 'AnnSpec', 'ModelSpec', 'parse_ann_spec',
           'load_split', 'split_scores', 'parse_methods', 'fit_methods', 'choose_best',
           'ResultCache', 'find_filter', 'evaluate_row', 'run_sweep',
           'format_markdown', 'format_csv', 'write_tables']

SWEEP_FORMAT = 'lowlight_mm.threshold_sweep/1'
FIT_METHODS = ('otsu', 'gmm', 'wmm')


class SweepInputError(InputError):
    """A bad annotation file, split, method or config for the sweep."""


@dataclasses.dataclass(frozen=True)
class AnnSpec:
    """An annotation pickle and, optionally, one of its splits (None: every clip)."""
    path: str
    split: Optional[str] = None

    def __str__(self):
        return self.path if self.split is None else f'{self.path}:{self.split}'


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A pose model's name and its validation and test annotations."""
    name: str
    val: AnnSpec
    test: AnnSpec


def parse_ann_spec(text: str) -> AnnSpec:
    """``'ann.pkl'`` or ``'ann.pkl:val1'`` (a split of the pickle)."""
    path, split = text, None
    if not osp.isfile(text) and ':' in text:
        path, split = text.rsplit(':', 1)
    if not osp.isfile(path):
        raise SweepInputError(f'{text}: no such annotation file')
    return AnnSpec(path, split or None)


def load_split(spec: AnnSpec) -> List[dict]:
    """The annotations of ``spec`` (its split, or every clip).

    Raises:
        SweepInputError: an unreadable pickle, no such split, an empty split.
    """
    try:
        with open(spec.path, 'rb') as f:
            data = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError) as e:
        raise SweepInputError(f'{spec.path}: cannot read the annotation pickle ({e})') \
            from None
    if not isinstance(data, dict) or 'annotations' not in data:
        raise SweepInputError(f'{spec.path}: expected an MMAction2 skeleton annotation '
                              "pickle, dict(split=..., annotations=[...])")
    anns = data['annotations']
    if spec.split is not None:
        splits = data.get('split') or {}
        if spec.split not in splits:
            raise SweepInputError(f'{spec.path}: no split {spec.split!r} (it has '
                                  f'{", ".join(map(str, splits)) or "none"})')
        keep = set(splits[spec.split])
        anns = [a for a in anns if a.get('frame_dir') in keep]
    if not anns:
        raise SweepInputError(f'{spec}: no clips')
    return anns


def split_scores(annotations: Sequence[dict], where: str = '') -> np.ndarray:
    """Every keypoint confidence of the clips, padding left out.

    A person-frame whose every joint scores exactly 0 is padding (a person
    absent from that frame), as in :func:`lowlight_mm.thresholds.load_keypoint_scores`.

    Args:
        annotations (Sequence[dict]): each with ``keypoint_score`` (M, T, V).
        where (str): the file, for error messages.

    Returns:
        np.ndarray: (N,) float32.
    """
    parts = []
    for i, a in enumerate(annotations):
        s = np.asarray(a.get('keypoint_score'))
        if s.ndim != 3:
            raise SweepInputError(f"{where}: clip {i} ({a.get('frame_dir', '?')}): expected "
                                  f"'keypoint_score' of shape (M, T, V), got {s.shape}")
        if s.size:
            s = s[np.any(s != 0, axis=-1)]
        parts.append(s.reshape(-1).astype(np.float32))
    return np.concatenate(parts) if parts else np.zeros(0, np.float32)


def parse_methods(methods: Sequence[str]) -> List[str]:
    """Check method names: otsu, gmm, wmm, none, or a number in [0, 1].

    Returns:
        list[str]: the labels, in order; a number keeps its spelling.
    """
    out = []
    for m in methods:
        if m in FIT_METHODS or m == 'none':
            out.append(m)
            continue
        try:
            t = float(m)
        except ValueError:
            raise SweepInputError(f'--methods {m}: expected otsu, gmm, wmm, none or a '
                                  'threshold in [0, 1]') from None
        if not 0 <= t <= 1:
            raise SweepInputError(f'--methods {m}: a fixed threshold must be in [0, 1]')
        out.append(m)
    if len(set(out)) != len(out):
        raise SweepInputError(f'--methods: a method is listed twice: {" ".join(out)}')
    return out


def fit_methods(scores, methods: Sequence[str], **fit_options) -> Dict[str, dict]:
    """Each method's threshold on ``scores``.

    Args:
        scores (np.ndarray): (N,) validation keypoint confidences.
        methods (Sequence[str]): labels from :func:`parse_methods`.
        **fit_options: for :func:`lowlight_mm.thresholds.fit_threshold`.

    Returns:
        dict: label -> ``dict(method, threshold (float | None), fit
        (ThresholdResult | None), message)``. ``none`` has threshold None
        (no filter); a fit that found no threshold has None and a message.
    """
    out = {}
    for m in methods:
        if m == 'none':
            out[m] = dict(method='none', threshold=None, fit=None, message='')
        elif m in FIT_METHODS:
            try:
                r = fit_threshold(scores, m, **fit_options)
            except ThresholdError as e:
                out[m] = dict(method=m, threshold=None, fit=None, message=str(e))
                continue
            out[m] = dict(method=m, threshold=float(r.threshold) if r.found else None,
                          fit=r, message=r.message)
        else:
            out[m] = dict(method='fixed', threshold=float(m), fit=None, message='')
    return out


def choose_best(rows: Sequence[dict], key: str = 'val_top1') -> Optional[int]:
    """Index of the row with the highest ``key``; ties go to the first; None if none."""
    best = None
    for i, r in enumerate(rows):
        v = r.get(key)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        if best is None or v > rows[best][key]:
            best = i
    return best




class ResultCache:
    """One JSON file per evaluated row under ``root``, named by its key's hash."""

    def __init__(self, root: str):
        self.root = root

    @staticmethod
    def key(**parts) -> str:
        return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]

    def path(self, key: str) -> str:
        return osp.join(self.root, f'{key}.json')

    def get(self, key: str) -> Optional[dict]:
        return read_json_or_none(self.path(key))

    def put(self, key: str, value: dict) -> None:
        atomic_dump_json(value, self.path(key), indent=2)


def find_filter(cfg) -> Tuple[str, int]:
    """Where the sweep sets a row's annotation file, split and threshold.

    The test dataset may be wrapped (``RepeatDataset``, ``ConcatDataset`` of
    one dataset, ...): the dataset that holds the pipeline is found through
    the wrappers (:func:`lowlight_mm.utils.pipelines.find_pipeline`).

    Returns:
        tuple: the dotted key of that dataset (``'test_dataloader.dataset'``
        when unwrapped, e.g. ``'test_dataloader.dataset.dataset'``) and the
        index of ``KeypointScoreFilter`` in its pipeline.

    Raises:
        SweepInputError: no pipeline, more than one dataset (a row evaluates
            one annotation file), or no ``KeypointScoreFilter``.
    """
    leaves = list(iter_datasets(cfg.test_dataloader.dataset, ('test_dataloader', 'dataset')))
    if len(leaves) != 1:
        raise SweepInputError(f'{cfg.filename}: test_dataloader.dataset wraps {len(leaves)} '
                              'datasets; the sweep evaluates one annotation file a row')
    path, ds = leaves[0]
    where = '.'.join(map(str, path))
    i = find_transform(ds.get('pipeline'), 'KeypointScoreFilter')
    if i is None:
        raise SweepInputError(f'{cfg.filename}: {where}.pipeline has no '
                              'KeypointScoreFilter; the sweep sets its threshold')
    return where, i


def _safe(text: str) -> str:
    return ''.join(c if c.isalnum() or c in '.-_' else '_' for c in str(text))


def evaluate_row(config: str, checkpoint: str, spec: AnnSpec, threshold: Optional[float],
                 work_dir: str, cfg_options: Optional[dict] = None,
                 dump: Optional[str] = None) -> dict:
    """One ``tools/test.py`` run on ``spec`` with the filter at ``threshold``.

    Args:
        config (str): the action config (with a ``KeypointScoreFilter``).
        checkpoint (str): the action model's weights.
        spec (AnnSpec): the clips.
        threshold (float | None): None keeps every keypoint (threshold 0:
            no confidence is below 0).
        work_dir (str): the run's work dir.
        cfg_options (dict, optional): the user's extra ``--cfg-options``.
        dump (str, optional): write the predictions there.

    Returns:
        dict: the metrics of the run.
    """
    from mmengine.config import Config

    from .run_test import apply_test_args, run_test
    cfg = Config.fromfile(config)
    if cfg_options:
        cfg.merge_from_dict(dict(cfg_options))
    ds, i = find_filter(cfg)
    row = {f'{ds}.ann_file': spec.path,
           f'{ds}.split': spec.split,
           f'{ds}.pipeline.{i}.threshold': 0.0 if threshold is None else float(threshold)}
    apply_test_args(cfg, checkpoint, config_path=config, work_dir=work_dir,
                    cfg_options=row, dump=dump)
    return run_test(cfg)  # which names each row's run apart (compat.own_run_names)


def _metric(metrics: dict, key: str, where: str) -> float:
    if key not in metrics:
        raise SweepInputError(f'{where}: the test run reported no {key!r} (it reported '
                              f'{", ".join(sorted(metrics))}); see --metric')
    return float(metrics[key])


def _mean_class_key(metric: str) -> str:
    return metric.rsplit('/', 1)[0] + '/mean1' if '/' in metric else 'mean1'


class _RowRunner:
    """One evaluation of a row through the cache, counted on the progress bar.

    A row from the cache always brings its own predictions: they are kept per
    key, beside the cached metrics, and copied to ``dump`` when asked.
    """

    def __init__(self, config: str, checkpoint: str, base_cfg, cfg_options: Optional[dict],
                 metric: str, out_dir: str, evaluate: Callable, bar=None):
        self.config, self.checkpoint, self.cfg_options = config, checkpoint, cfg_options
        self.metric, self.mean_key = metric, _mean_class_key(metric)
        self.out_dir, self.evaluate, self.bar = out_dir, evaluate, bar
        self.cache = ResultCache(osp.join(out_dir, 'cache'))
        self.cfg_hash = hashlib.sha256(base_cfg.pretty_text.encode()).hexdigest()
        self.ckpt_hash = file_sha256(checkpoint)

    def tick(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def __call__(self, model: str, spec: AnnSpec, label: str, threshold: Optional[float],
                 split_tag: str, dump: Optional[str] = None):
        """``(value, cached)``: the row's ``top1``, ``mean_class``, ``metrics``, ``work_dir``."""
        cache = self.cache
        key = cache.key(config=self.cfg_hash, checkpoint=self.ckpt_hash,
                        ann=file_sha256(spec.path), split=spec.split, method=label,
                        threshold=threshold, metric=self.metric)
        hit = cache.get(key)
        kept = None if dump is None else cache.path(key)[:-len('.json')] + '_preds.pkl'
        if hit is not None and (kept is None or osp.isfile(kept)):
            value, cached = hit, True
        else:
            work = osp.join(self.out_dir, 'work', _safe(model), f'{split_tag}_{_safe(label)}')
            metrics = self.evaluate(self.config, self.checkpoint, spec, threshold, work,
                                    self.cfg_options, kept)
            value = dict(top1=_metric(metrics, self.metric, str(spec)),
                         mean_class=(float(metrics[self.mean_key]) if self.mean_key in metrics
                                     else None),
                         metrics=json_safe(metrics),
                         work_dir=work)
            cache.put(key, value)
            cached = False
        if dump is not None:
            with atomic_path(dump) as tmp:
                shutil.copyfile(kept, tmp)
        self.tick()
        return value, cached


def _validation_rows(model: ModelSpec, methods: Sequence[str], fits: dict, run: _RowRunner,
                     log: Callable) -> List[dict]:
    """One row a method: its fitted threshold, evaluated on the validation clips."""
    rows = []
    for label in methods:
        f = fits[label]
        row = dict(model=model.name, method=label, threshold=f['threshold'],
                   fit=f['fit'].to_dict() if f['fit'] is not None else None,
                   val_top1=None, val_mean_class=None, test_top1=None,
                   test_mean_class=None, chosen=False, cached=False,
                   note=f['message'])
        if label != 'none' and f['threshold'] is None:
            log(f'{model.name}: {label}: no threshold on the validation scores '
                f'({f["message"]}); row skipped')
            run.tick()
        else:
            v, row['cached'] = run(model.name, model.val, label, f['threshold'], 'val')
            row['val_top1'], row['val_mean_class'] = v['top1'], v['mean_class']
        rows.append(row)
    return rows


def _test_chosen(model: ModelSpec, rows: List[dict], entry: dict, run: _RowRunner,
                 out_dir: str) -> None:
    """Evaluate the test clips once, with the best validation row's threshold."""
    best = choose_best(rows)
    if best is None:
        return
    r = rows[best]
    dump = osp.join(out_dir, f'{_safe(model.name)}_test_preds.pkl')
    v, test_cached = run(model.name, model.test, r['method'], r['threshold'], 'test',
                         dump=dump)
    r.update(chosen=True, test_top1=v['top1'], test_mean_class=v['mean_class'])
    entry.update(chosen=r['method'], threshold=r['threshold'],
                 val_top1=r['val_top1'], test_top1=v['top1'],
                 test_mean_class=v['mean_class'], test_dump=dump,
                 test_work_dir=v['work_dir'], test_cached=test_cached,
                 test_metrics=v['metrics'])


def _sweep_model(model: ModelSpec, methods: Sequence[str], out_dir: str,
                 fit_options: Optional[dict], run: _RowRunner, log: Callable):
    """One pose model: fit, validate every method, test the chosen; ``(entry, rows)``."""
    val_anns = load_split(model.val)
    load_split(model.test)  # a bad test split fails before the validation runs
    scores = split_scores(val_anns, str(model.val))
    fits = fit_methods(scores, methods, **(fit_options or {}))
    fitted = {m: f['fit'] for m, f in fits.items() if f['fit'] is not None}
    thr_file = osp.join(out_dir, f'{_safe(model.name)}_thresholds.json')
    if fitted:
        save_thresholds(thr_file, fitted, inputs=[str(model.val)], n_videos=len(val_anns))
    rows = _validation_rows(model, methods, fits, run, log)
    entry = dict(val=str(model.val), test=str(model.test), n_val_clips=len(val_anns),
                 n_val_scores=int(scores.size), thresholds_file=thr_file if fitted
                 else None, rows=rows, chosen=None)
    _test_chosen(model, rows, entry, run, out_dir)
    return entry, rows


def run_sweep(models: Sequence[ModelSpec], config: str, checkpoint: str,
              methods: Sequence[str], out_dir: str, cfg_options: Optional[dict] = None,
              metric: str = 'acc/top1', fit_options: Optional[dict] = None,
              evaluate: Callable = evaluate_row, progress: bool = True,
              log: Callable = print) -> dict:
    """Run the sweep; returns the JSON document that :func:`write_tables` writes.

    Args:
        models (Sequence[ModelSpec]): the pose models.
        config (str): the action config.
        checkpoint (str): the action checkpoint.
        methods (Sequence[str]): labels from :func:`parse_methods`.
        out_dir (str): where the tables, caches, dumps and work dirs go.
        cfg_options (dict, optional): extra ``--cfg-options`` for every run.
        metric (str): the metrics key that ranks methods (default ``acc/top1``).
        fit_options (dict, optional): for the threshold fitters (``bins``).
        evaluate (callable): :func:`evaluate_row` (tests may count calls).
        progress (bool): a progress bar over the runs.
        log (callable): where one-line notes go.

    Returns:
        dict: see docs/evaluation.md (``format``, ``config``, ``checkpoint``,
        ``metric``, ``methods``, ``models`` and ``table``).
    """
    methods = parse_methods(methods)
    if len({m.name for m in models}) != len(models):
        raise SweepInputError('--model: a model name is given twice')
    from mmengine.config import Config
    base = Config.fromfile(config)
    if cfg_options:
        base.merge_from_dict(dict(cfg_options))
    find_filter(base)
    run = _RowRunner(config, checkpoint, base, cfg_options, metric, out_dir, evaluate)
    if progress:
        from tqdm import tqdm
        run.bar = tqdm(total=len(models) * (len(methods) + 1), desc='sweep', unit='run')
    doc = dict(format=SWEEP_FORMAT, config=config, checkpoint=checkpoint, metric=metric,
               methods=list(methods), models={}, table=[])
    try:
        for model in models:
            entry, rows = _sweep_model(model, methods, out_dir, fit_options, run, log)
            doc['models'][model.name] = entry
            doc['table'].extend(dict(model=r['model'], method=r['method'],
                                     threshold=r['threshold'], val_top1=r['val_top1'],
                                     test_top1=r['test_top1'], chosen=r['chosen'])
                                for r in rows)
    finally:
        if run.bar is not None:
            run.bar.close()
    return json_safe(doc)


def _pct(v) -> str:
    return '-' if v is None else f'{100 * v:.2f}'


def format_markdown(doc: dict) -> str:
    """Table 1 as a markdown table (accuracies in percent; the chosen row in bold)."""
    lines = ['| model | method | threshold | val top-1 (%) | test top-1 (%) |',
             '|---|---|---:|---:|---:|']
    for r in doc['table']:
        t = '-' if r['threshold'] is None else f'{r["threshold"]:.3f}'
        cells = [r['model'], r['method'], t, _pct(r['val_top1']), _pct(r['test_top1'])]
        if r['chosen']:
            cells = [f'**{c}**' for c in cells]
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append('')
    lines.append(f'Methods chosen on validation {doc["metric"]}; bold: the chosen method, '
                 'the only one evaluated on the test split.')
    return '\n'.join(lines) + '\n'


def format_csv(doc: dict) -> str:
    """Table 1 as CSV (accuracies as fractions, empty where not evaluated)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(['model', 'method', 'threshold', 'val_top1', 'test_top1', 'chosen'])
    for r in doc['table']:
        w.writerow([r['model'], r['method'], '' if r['threshold'] is None else r['threshold'],
                    '' if r['val_top1'] is None else r['val_top1'],
                    '' if r['test_top1'] is None else r['test_top1'], int(r['chosen'])])
    return buf.getvalue()


def write_tables(doc: dict, out_dir: str, stem: str = 'table1') -> Dict[str, str]:
    """Write ``<stem>.json``, ``<stem>.csv`` and ``<stem>.md`` into ``out_dir``."""
    paths = {ext: osp.join(out_dir, f'{stem}.{ext}') for ext in ('json', 'csv', 'md')}
    atomic_dump_json(doc, paths['json'], indent=2, allow_nan=False)
    atomic_write_text(paths['csv'], format_csv(doc))
    atomic_write_text(paths['md'], format_markdown(doc))
    return paths
