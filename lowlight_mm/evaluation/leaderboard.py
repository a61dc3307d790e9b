"""One table from the metrics JSONs of many ``tools/test.py --out`` runs.

A row is one (run, dataset): ``tools/test.py`` names each metric
``<prefix>/<metric>`` (``coco/AP``, ``coco-night/AP``, ``acc/top1``), and the
prefix is the dataset (evaluator) it was measured on. Columns: config,
checkpoint (file name and the first 8 hex of its sha256), dataset, every
metric seen in any run, date. A run lacking a metric gets an empty cell,
never a zero. Pure standard library (and the package's stdlib-only
:mod:`lowlight_mm.utils.json_files`).
"""
import csv
import glob
import io
import json
import math
import os
import os.path as osp
import re
from datetime import datetime, timezone

from ..utils.json_files import JSONFileError, read_json

__all__ = ['Row', 'Skipped', 'find_metric_files', 'read_run', 'collect', 'metric_columns',
           'sort_rows', 'to_markdown', 'to_csv', 'to_json', 'FORMATS']

_HASH = re.compile(r'-([0-9a-f]{8,64})\.pth$')
# mmengine's own logs in a work dir: vis_data/ (JSON-lines scalars) and the
# per-run <YYYYMMDD_HHMMSS>/ log dir, whose <timestamp>.json repeats a test's
# metrics without saying what was tested. Walking a directory skips both.
_IGNORED_DIRS = re.compile(r'^(vis_data|\d{8}_\d{6})$')


class Skipped(tuple):
    """``(path, reason)`` of a file that could not be read as a metrics JSON."""

    def __new__(cls, path, reason):
        return super().__new__(cls, (path, reason))


class Row(dict):
    """One (run, dataset): keys config, checkpoint, sha8, dataset, metrics, date, file."""


def find_metric_files(patterns):
    """Expand run directories, files and globs into JSON file paths.

    Args:
        patterns (Sequence[str]): directories (searched recursively for
            ``*.json``; mmengine's ``vis_data/`` and ``<YYYYMMDD_HHMMSS>/`` log
            dirs skipped), files, or globs.

    Returns:
        tuple[list[str], list[str]]: the files (sorted, unique) and the
        patterns that matched nothing.
    """
    files, unmatched = [], []
    for pat in patterns:
        hits = glob.glob(pat, recursive=True) if glob.has_magic(pat) else (
            [pat] if osp.exists(pat) else [])
        found = []
        for h in hits:
            if osp.isdir(h):
                for d, dirs, names in os.walk(h):
                    dirs[:] = sorted(x for x in dirs if not _IGNORED_DIRS.match(x))
                    found += [osp.join(d, n) for n in sorted(names) if n.endswith('.json')]
            elif osp.isfile(h):
                found.append(h)
        if not found:
            unmatched.append(pat)
        files += found
    return sorted(dict.fromkeys(osp.normpath(f) for f in files)), unmatched


def _is_metric(key, value):
    return '/' in key and not isinstance(value, bool) and isinstance(value, (int, float))


def read_run(path):
    """Rows of one metrics JSON.

    Args:
        path (str): a ``tools/test.py --out`` file.

    Returns:
        list[Row] | Skipped | None: the rows; a :class:`Skipped` when the file
        is corrupt (not JSON, or a metric that is not a finite number); None
        for valid JSON that holds no metrics (some other JSON in a run dir).
    """
    try:
        data = read_json(path)
    except JSONFileError as e:
        return Skipped(path, e.cause)
    if not isinstance(data, dict):
        return None
    meta = data.get('meta') if isinstance(data.get('meta'), dict) else {}
    by_dataset = {}
    for k, v in data.items():
        if k == 'meta' or '/' not in k:
            continue
        if not _is_metric(k, v) or not math.isfinite(v):
            return Skipped(path, f'metric {k!r} is {v!r}, not a finite number')
        prefix, name = k.rsplit('/', 1)
        by_dataset.setdefault(prefix, {})[name] = v
    if not by_dataset:
        return None
    ckpt = meta.get('checkpoint') or ''
    sha = meta.get('sha256') or ''
    m = _HASH.search(osp.basename(ckpt))
    sha8 = sha[:8] if sha else (m.group(1)[:8] if m else '')
    date = meta.get('date') or datetime.fromtimestamp(
        osp.getmtime(path), timezone.utc).isoformat(timespec='seconds')
    return [Row(config=meta.get('config') or '', checkpoint=osp.basename(ckpt), sha8=sha8,
                dataset=ds, metrics=metrics, date=date, file=path)
            for ds, metrics in by_dataset.items()]


def collect(patterns):
    """Rows of every metrics JSON under ``patterns``.

    Returns:
        tuple[list[Row], list[Skipped], list[str]]: rows, skipped files,
        patterns that matched no file.
    """
    files, unmatched = find_metric_files(patterns)
    rows, skipped = [], []
    for f in files:
        got = read_run(f)
        if isinstance(got, Skipped):
            skipped.append(got)
        elif got:
            rows += got
    return rows, skipped, unmatched


def metric_columns(rows):
    """Every metric name, in the order first seen."""
    return list(dict.fromkeys(k for r in rows for k in r['metrics']))


def sort_rows(rows, metric=None, descending=True):
    """Sort by ``metric`` (default: the first column); rows without it go last.

    Raises:
        KeyError: ``metric`` is in no row.
    """
    cols = metric_columns(rows)
    if metric is None:
        metric = cols[0] if cols else None
    if metric is None:
        return list(rows)
    if metric not in cols:
        raise KeyError(metric)
    have = [r for r in rows if metric in r['metrics']]
    lack = [r for r in rows if metric not in r['metrics']]
    have.sort(key=lambda r: r['metrics'][metric], reverse=descending)
    return have + lack


_FIXED = ('config', 'checkpoint', 'sha8', 'dataset')


def _table(rows):
    cols = metric_columns(rows)
    header = [*_FIXED, *cols, 'date']
    body = [[r[k] for k in _FIXED] + [r['metrics'].get(c) for c in cols] + [r['date']]
            for r in rows]
    return header, body


def _cell(v):
    if v is None:
        return ''
    if isinstance(v, float):
        return f'{v:.4f}'.rstrip('0').rstrip('.') if v == v else ''
    return str(v).replace('|', '\\|')


def to_markdown(rows):
    """A GitHub markdown table; missing metrics are empty cells."""
    header, body = _table(rows)
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(_cell(v) for v in r) + ' |' for r in body]
    return '\n'.join(lines) + '\n'


def to_csv(rows):
    """CSV with full-precision numbers; missing metrics are empty fields."""
    header, body = _table(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(header)
    for r in body:
        w.writerow(['' if v is None else v for v in r])
    return buf.getvalue()


def to_json(rows):
    """A JSON list of rows; a missing metric is absent from the row's ``metrics``."""
    return json.dumps([dict(r) for r in rows], indent=2) + '\n'


FORMATS = {'md': to_markdown, 'csv': to_csv, 'json': to_json}
