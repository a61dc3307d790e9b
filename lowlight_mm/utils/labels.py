"""The one ``--labels`` file format of the tools, and its parser.

``extract_poses.py``, ``alphapose_to_mmaction.py`` (and Python callers) read
video labels with :func:`read_label_table` (or :func:`read_labels` for the
labels alone). A labels file is either

* ``.json``: an object ``{"<video id>": <int label>, ...}``; or
* text (any other extension), one video a line::

      <video id> <label> [<total_frames> [<height> <width>]]

  the fields separated by a comma (CSV, quoting allowed) or by white space.
  The optional columns are integers: the video's frame count, and its frame
  size. Blank lines and lines starting with ``#`` are skipped. The first
  other line is a header, and skipped, when its second field is not an
  integer (``frame_dir,label`` or ``video label``).

The video id is the result file's path under ``--results`` without its
extension (``alphapose_to_mmaction.py``), or the input's path without its
extension (``extract_poses.py``), ``/``-separated; ``\\`` is read as ``/``.
:func:`label_of` also finds a video by its base name when that is unique.
Stdlib only.
"""
import csv
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

from .cli import InputError
from .json_files import read_json

__all__ = ['LabelsInputError', 'LabelEntry', 'read_label_table', 'read_labels', 'label_of']

_ROW = 'frame_dir,label[,total_frames[,height,width]] with integers'


class LabelsInputError(InputError):
    """A malformed ``--labels`` file; the message names the file and the line."""


@dataclass(frozen=True)
class LabelEntry:
    """One video of a labels file.

    Attributes:
        label (int): Its action label.
        total_frames (int | None): Its frame count, when the file gives it.
        img_shape (tuple[int, int] | None): ``(height, width)`` of its frames,
            when the file gives them.
    """
    label: int
    total_frames: Optional[int] = None
    img_shape: Optional[Tuple[int, int]] = None


def _int(s: str) -> Optional[int]:
    try:
        return int(s)
    except ValueError:
        return None


def _entry(fields: List[str]) -> Optional[LabelEntry]:
    """The entry of a line's fields, or None when they are not a valid row."""
    if len(fields) not in (2, 3, 5):
        return None
    ints = [_int(f) for f in fields[1:]]
    if any(v is None for v in ints):
        return None
    return LabelEntry(ints[0], ints[1] if len(ints) >= 2 else None,
                      (ints[2], ints[3]) if len(ints) == 4 else None)


def _splits(line: str) -> List[List[str]]:
    """A line's fields, read as CSV and as white space (commas too) separated."""
    cells = [c.strip() for c in next(csv.reader([line]), [])]
    loose = line.replace(',', ' ').split()
    return [[c for c in cells if c], loose]


def _read_json(path: str) -> Dict[str, LabelEntry]:
    data = read_json(path, lambda m: LabelsInputError(f'--labels {m}'),
                     missing='cannot read (no such file)', invalid='malformed JSON')
    if not isinstance(data, dict):
        raise LabelsInputError(f'--labels {path}: expected an object {{video id: label}}, '
                               f'got {type(data).__name__}')
    for k, v in data.items():
        if not isinstance(v, int) or isinstance(v, bool):
            raise LabelsInputError(f'--labels {path}: video {k!r}: expected an int label, '
                                   f'got {v!r}')
    return {k.replace('\\', '/'): LabelEntry(v) for k, v in data.items()}


def _read_text(path: str) -> Dict[str, LabelEntry]:
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise LabelsInputError(f'--labels {path}: cannot read: {e}') from None
    out, first = {}, True
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith('#'):
            continue
        splits = _splits(s)
        row = next(((f, e) for f, e in ((f, _entry(f)) for f in splits) if e is not None),
                   None)
        if row is None and first and any(len(f) >= 2 for f in splits):
            first = False
            continue  # a header line
        first = False
        if row is None:
            raise LabelsInputError(f'--labels {path}: line {n}: expected {_ROW} (or '
                                   f'"<video id> <int label>"), got {line!r}')
        out[row[0][0].replace('\\', '/')] = row[1]
    return out


def read_label_table(path: str) -> Dict[str, LabelEntry]:
    """Every video of a labels file (the format: see the module doc).

    Args:
        path (str): The ``.json`` or text file.

    Returns:
        dict[str, LabelEntry]: ``video id -> entry``; a video named twice
        keeps its last line.

    Raises:
        LabelsInputError: unreadable, malformed, or no labels in it.
    """
    out = (_read_json if path.lower().endswith('.json') else _read_text)(path)
    if not out:
        raise LabelsInputError(f'--labels {path}: no labels in it')
    return out


def read_labels(path: str) -> Dict[str, int]:
    """``video id -> label`` of a labels file (:func:`read_label_table`)."""
    return {k: e.label for k, e in read_label_table(path).items()}


def label_of(labels: Dict[str, int], video_id: str) -> Optional[int]:
    """A video's label by id, or by its base name when that is unique."""
    if video_id in labels:
        return labels[video_id]
    base = video_id.rsplit('/', 1)[-1]
    if base in labels:
        return labels[base]
    hits = [v for k, v in labels.items() if k.rsplit('/', 1)[-1] == base]
    return hits[0] if len(hits) == 1 else None
