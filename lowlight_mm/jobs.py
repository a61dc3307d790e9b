"""The resumable batch job, once: shards, the work dir, run signatures, journals, progress.

The package's two batch jobs run on these pieces:
:func:`lowlight_mm.apis.extract.run_extraction` (``extract_poses.py``: one
result file and one done marker per video) and
:func:`lowlight_mm.lowlight.convert.convert_coco_to_night`
(``coco_to_night.py``: one journal line per image).

* ``--shard I/N``: :func:`parse_shard` / :func:`check_shard` read and check
  it, :func:`select_shard` takes every N-th item from the I-th, so each item
  lands in exactly one shard.
* The work dir: :func:`open_work_dir` creates it and removes the temporary
  files a killed run left there, only those of dead writers
  (:func:`lowlight_mm.fileio.clean_stale_temps`), so concurrent shards may
  share one work dir.
* Resume: a run records what its results depend on (its *signature*: model
  files, settings, seed); a resumed run compares its own with
  :func:`first_difference` and refuses to mix results of other settings.
  :func:`load_record` reads a done marker or a run's signature file.
* :class:`Journal`: an append-only JSON-lines record of finished items, each
  line on disk as soon as its item is; a torn last line (``kill -9``) is
  ignored when read.
* :func:`progress_bar` and :func:`note`: a tqdm bar when asked for, and
  lines written above it.

Stdlib only (tqdm is imported when a bar is shown).
"""
import contextlib
import json
import os
import sys
from typing import Callable, Iterator, List, Optional, Sequence, Tuple

from .fileio import clean_stale_temps
from .utils.cli import InputError
from .utils.json_files import read_json_or_none

__all__ = ['parse_shard', 'check_shard', 'select_shard', 'open_work_dir',
           'first_difference', 'load_record', 'Journal', 'read_journal',
           'progress_bar', 'note']


def check_shard(shard: Tuple[int, int], error=InputError, option: str = '--shard'
                ) -> Tuple[int, int]:
    """``shard`` as ``(I, N)`` if ``N >= 1`` and ``0 <= I < N``.

    Args:
        shard (tuple[int, int]): ``(I, N)``.
        error (type): the exception class raised: an :class:`~.cli.InputError`
            subclass, or ``argparse.ArgumentTypeError`` for an argparse ``type=``.
        option (str): the option's name in the message.

    Raises:
        error: out of range.
    """
    i, n = shard
    if n < 1 or not 0 <= i < n:
        raise error(f'{option} {i}/{n}: expected I/N with N >= 1 and 0 <= I < N')
    return int(i), int(n)


def parse_shard(text: str, error=InputError, option: str = '--shard') -> Tuple[int, int]:
    """``'I/N'`` (``0 <= I < N``) to ``(I, N)``.

    Raises:
        error: not two integers, or out of range (:func:`check_shard`).
    """
    try:
        i, n = (int(x) for x in text.split('/'))
    except (ValueError, AttributeError):
        raise error(f'{option} {text!r}: expected I/N with integers, e.g. 0/4') from None
    return check_shard((i, n), error, option)


def select_shard(items: Sequence, index: int, count: int,
                 key: Optional[Callable] = None) -> List:
    """Every ``count``-th item from the ``index``-th, in order (sorted by ``key`` if given).

    Every item lands in exactly one of the ``count`` shards; with a ``key``
    the partition does not depend on the order the items came in.
    """
    ordered = list(items) if key is None else sorted(items, key=key)
    return ordered[index::count]


def open_work_dir(path: str, temp_prefix: str = '.tmp-') -> int:
    """Create a job's work dir, and remove what a killed run left in it.

    Only the temporary files (``temp_prefix``) of writers that are gone are
    removed: another shard may be writing into this work dir now.

    Returns:
        int: the temporary files removed.
    """
    os.makedirs(path, exist_ok=True)
    return clean_stale_temps(path, temp_prefix)


def first_difference(recorded: dict, current: dict) -> Optional[str]:
    """The first key, sorted, whose value differs between two signatures; None if equal."""
    for k in sorted(set(recorded) | set(current), key=str):
        if recorded.get(k) != current.get(k):
            return k
    return None


def load_record(path: str) -> Optional[dict]:
    """A JSON object from ``path`` (a done marker, a run's signature); None when
    missing, unreadable or not an object."""
    return read_json_or_none(path, dict)


def read_journal(path: str, key: str = 'image_id') -> dict:
    """The records of a journal, by ``json.dumps(record[key])``; the last
    record of a key wins, and a torn line (kill -9) is ignored."""
    recs = {}
    if not os.path.isfile(path):
        return recs
    with open(path, 'rb') as f:
        for line in f:
            try:
                r = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            if isinstance(r, dict) and key in r:
                recs[json.dumps(r[key])] = r
    return recs


class Journal:
    """An append-only JSON-lines record of a job's finished items.

    Args:
        path (str): the journal file.
        key (str): the field that names an item.
    """

    def __init__(self, path: str, key: str = 'image_id'):
        self.path, self.key = path, key

    def read(self) -> dict:
        """:func:`read_journal` of this journal."""
        return read_journal(self.path, self.key)

    def reset(self) -> None:
        """Forget every record (a fresh, not resumed, run)."""
        if os.path.isfile(self.path):
            os.remove(self.path)

    @contextlib.contextmanager
    def appending(self) -> Iterator[Callable[[dict], None]]:
        """Yield ``write(record)``, which puts one line on disk at once."""
        with open(self.path, 'a') as f:
            def write(record: dict) -> None:
                # The line goes to the OS at once: a kill -9 cannot lose it.
                f.write(json.dumps(record, sort_keys=True) + '\n')
                f.flush()
            yield write


def progress_bar(total: int, unit: str, desc: str, enabled: bool = True, **tqdm_kwargs):
    """A tqdm progress bar, or None when not ``enabled`` or tqdm is missing."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is a runtime requirement; stay usable without it
        return None
    return tqdm(total=total, unit=unit, desc=desc, **tqdm_kwargs)


def note(bar, line: str, file=None) -> None:
    """Print ``line`` (default on stdout), through the bar when there is one,
    so that the bar does not overdraw it."""
    if bar is not None:
        bar.write(line, file=file)
    else:
        print(line, file=file or sys.stdout)
