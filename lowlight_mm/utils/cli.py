"""The one error and exit-code convention of every ``tools/`` script.

Exit codes:

* ``0`` (:data:`EXIT_OK`): everything asked for was done.
* ``2`` (:data:`EXIT_BAD_INPUT`): bad input or usage, nothing (or nothing
  new) was written. The same code argparse uses for a bad command line, so a
  caller has one code to test for "fix your input".
* ``3`` (:data:`EXIT_PARTIAL`): a batch tool finished, but some items failed;
  the good ones were written and the failed ones are listed.

Bad input is reported as one line on stderr, ``<tool>: error: <cause>``,
where the cause names the file, the record and what was expected. Every
input-error class of the package derives from :class:`InputError`, so a tool
wraps its ``main`` once with :func:`cli_main` and never catches them itself.
Stdlib only: importing this pulls in neither torch nor any mm* package.
"""
import functools
import os.path as osp
import sys

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_PARTIAL = 3

__all__ = ['EXIT_OK', 'EXIT_BAD_INPUT', 'EXIT_PARTIAL', 'InputError', 'CLIError',
           'cli_main', 'report']


class InputError(ValueError):
    """Bad input: the message names the file, the record and what was expected."""


class CLIError(InputError):
    """Bad input found by a tool itself (an argument, a missing file)."""


def report(prog, message, stream=None):
    """Print ``<prog>: error: <message>`` as one line on stderr.

    Args:
        prog (str): the tool's name, e.g. ``'fit_threshold'``.
        message: the cause; newlines are folded so that it stays one line.
    """
    text = ' '.join(str(message).split('\n'))
    print(f'{prog}: error: {text}', file=stream or sys.stderr)


def cli_main(func=None, *, prog=None):
    """Decorate a tool's ``main(argv=None) -> int`` with the convention.

    An :class:`InputError` raised anywhere below ``main`` becomes one line on
    stderr and the return value :data:`EXIT_BAD_INPUT`; ``main``'s own return
    value passes through (``None`` counts as :data:`EXIT_OK`). The wrapped
    function stays importable and callable from tests.

    Args:
        func (callable): the tool's ``main``.
        prog (str, optional): the tool's name; default: the script's file
            name without ``.py``.
    """
    if func is None:
        return functools.partial(cli_main, prog=prog)

    name = prog or osp.splitext(osp.basename(func.__code__.co_filename))[0]

    @functools.wraps(func)
    def wrapper(argv=None):
        try:
            code = func(argv)
        except InputError as e:
            report(name, e)
            return EXIT_BAD_INPUT
        return EXIT_OK if code is None else int(code)

    return wrapper
