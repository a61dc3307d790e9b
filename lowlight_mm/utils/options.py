"""Option groups given as a dataclass, a dict of its fields, or None."""
from dataclasses import fields

__all__ = ['options_of']


def options_of(cls, spec, what: str):
    """``cls()`` for None, ``spec`` itself for an instance, ``cls(**spec)`` for a dict.

    Args:
        cls (type): A dataclass.
        spec (None | dict | cls): The option group as given.
        what (str): Its name in the error (the keyword it came in as).

    Raises:
        ValueError: A dict key that is not a field, naming it and the fields.
    """
    if spec is None:
        return cls()
    if isinstance(spec, cls):
        return spec
    known = {f.name for f in fields(cls)}
    bad = sorted(set(spec) - known)
    if bad:
        raise ValueError(f'{what}: unknown key(s) {bad}; expected some of {sorted(known)}')
    return cls(**spec)
