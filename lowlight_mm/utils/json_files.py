"""Reading a JSON file the package was given, with one checked error per cause.

:func:`read_json` is the checked read of a JSON input (a metrics file, a
thresholds file, a run's report): a missing, unreadable, empty or malformed
file is one error naming the file and the cause, never a bare
``JSONDecodeError`` or ``FileNotFoundError``. :func:`read_json_or_none` is
the lenient read of a file the package wrote itself and may find absent or
cut short (a cache entry, a job's signature), where the caller starts over
instead. The pose readers keep their own (``bridge/parsing``), which names the
record and field a syntax error is in. Stdlib only.
"""
import json
from typing import Any, Callable, Optional

from .cli import InputError

__all__ = ['JSONFileError', 'read_json', 'read_json_or_none']


class JSONFileError(InputError):
    """A JSON input that cannot be read: ``path`` and ``cause`` are its two halves."""

    def __init__(self, path, cause):
        super().__init__(f'{path}: {cause}')
        self.path, self.cause = path, cause


def read_json(path, error: Optional[Callable[[str], Exception]] = None,
              missing: str = 'no such file', invalid: str = 'not valid JSON') -> Any:
    """The parsed JSON file at ``path``.

    Args:
        path (str): the file.
        error (callable, optional): the exception class (or factory) raised
            with the message ``'<path>: <cause>'``; default :class:`JSONFileError`.
        missing (str): the cause when the file does not exist.
        invalid (str): the cause, before ``(<where>)``, when it is not JSON.

    Raises:
        InputError: (or ``error``) the file is missing (``missing``), cannot
            be read (``cannot read (<reason>)``) or is not JSON (``invalid``,
            default ``not valid JSON``, then ``(<where>)``; an empty file is
            a torn write).
    """
    def fail(cause):
        return JSONFileError(path, cause) if error is None else error(f'{path}: {cause}')

    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except FileNotFoundError:
        raise fail(missing) from None
    except UnicodeDecodeError as e:
        raise fail(f'{invalid} ({e})') from None
    except OSError as e:
        raise fail(f'cannot read ({e.strerror or e})') from None
    if not text.strip():
        raise fail(f'{invalid} (the file is empty: a torn write, or not written yet)')
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise fail(f'{invalid} ({e})') from None


def read_json_or_none(path, expect: Optional[type] = None) -> Any:
    """The parsed JSON file at ``path``, or None where it is missing, unreadable,
    not JSON, or (with ``expect``) not of that type."""
    try:
        data = read_json(path)
    except InputError:
        return None
    return data if expect is None or isinstance(data, expect) else None
