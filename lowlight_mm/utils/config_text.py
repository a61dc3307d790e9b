"""A config's text, read as data: the ``meta['cfg']`` that mmengine writes into checkpoints.

mmengine's ``Config.fromstring`` (and ``Config.fromfile``) runs a ``.py``
config as Python, and imports whatever its ``custom_imports`` names. A
checkpoint is someone else's file: it is loaded weights-only here
(:mod:`lowlight_mm.compat`, work-around 2) so that opening one runs no code,
and reading the training config stored inside it must not run any either.

``Runner`` stores ``cfg.pretty_text``: one ``name = value`` assignment per
top-level key, the values literals, lists, tuples, ``{...}`` and
``dict(key=value, ...)``. :func:`literal_config` evaluates exactly that and
refuses anything else (an import, a call other than ``dict``, a name, an
attribute, ``**`` unpacking), naming the line.
"""
import ast
from typing import Any, Dict

__all__ = ['literal_config']


def _value(node: ast.AST) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_value(e) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):  # {**x}
            raise ValueError('** unpacking')
        return {_value(k): _value(v) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
            and node.func.id == 'dict' and not node.args:
        if any(kw.arg is None for kw in node.keywords):  # dict(**x)
            raise ValueError('** unpacking')
        return {kw.arg: _value(kw.value) for kw in node.keywords}
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
            and isinstance(node.operand, ast.Constant) \
            and type(node.operand.value) in (int, float, complex):
        v = node.operand.value
        return -v if isinstance(node.op, ast.USub) else v
    raise ValueError(f'{type(node).__name__} is not plain data')


def literal_config(text: str) -> Dict[str, Any]:
    """The top-level assignments of a config's text, evaluated as data only.

    Args:
        text (str): a ``.py`` config's text, such as a checkpoint's
            ``meta['cfg']`` (mmengine's ``Config.pretty_text``).

    Returns:
        dict: ``{name: value}``, values of plain Python types (``dict(...)``
        read as a dict, tuples kept); nothing is run or imported.

    Raises:
        ValueError: ``text`` is not Python, or holds anything but
        ``name = <plain data>`` statements; the message names the line.
    """
    if not isinstance(text, str):
        raise ValueError(f'a {type(text).__name__}, not text')
    try:
        tree = ast.parse(text)
    except SyntaxError as e:
        raise ValueError(f'line {e.lineno}: not Python ({e.msg})') from None
    out = {}
    for stmt in tree.body:
        if not (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1
                and isinstance(stmt.targets[0], ast.Name)):
            raise ValueError(f'line {stmt.lineno}: {type(stmt).__name__} statement, not '
                             '"name = value"')
        try:
            out[stmt.targets[0].id] = _value(stmt.value)
        except ValueError as e:
            raise ValueError(f'line {stmt.lineno}: {stmt.targets[0].id} = ...: {e}') from None
    return out
