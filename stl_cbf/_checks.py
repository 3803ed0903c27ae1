"""Input checks shared by the filter modules: real numbers and real vectors, with clear errors.

numpy converts strings ("1.5"), bools and (with a warning) complex numbers to float silently; a
state, gain or command of those kinds is a caller bug, so these checks name the value and refuse it.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = ["check_flag", "is_real", "real_vector"]


def is_real(value: Any) -> bool:
    """True for a Python or numpy real number (int, float, np.integer, np.floating), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real_vector(value: Any, name: str, error: type[Exception], size: int | None = None) -> list:
    """``value`` as a list of finite floats, or raise ``error`` naming ``name`` and the value.

    Args:
        value: a sequence or 1-D array of real numbers.
        name: the argument's name, for the message.
        error: the exception class to raise (a :class:`~stl_cbf.errors.STLCBFError` subclass).
        size: the required length, or None (any length >= 1).

    Raises:
        error: for a string, a scalar, an empty vector, a wrong length, a bool, complex or
            non-numeric entry, or a non-finite entry.
    """
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        if kind not in "fiu" or value.ndim != 1:
            raise error(
                f"{name} = {value!r}: expected a 1-D array of real numbers "
                f"(got dtype {value.dtype}, shape {value.shape})"
            )
        items = value.tolist()
        if kind == "f" and value.dtype.itemsize == 8:  # already Python floats (the filters' path)
            if not items:
                raise error(f"{name} is empty; expected at least one entry")
            if size is not None and len(items) != size:
                raise error(f"{name} has {len(items)} entries; expected {size}")
            if not all(map(math.isfinite, items)):
                raise error(f"{name} = {items} is not finite; pass finite numbers")
            return items
    elif isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise error(f"{name} = {value!r}: expected a sequence of real numbers")
    else:
        items = list(value)
        for v in items:
            if type(v) is not float and not is_real(v):
                raise error(
                    f"{name} = {value!r}: entry {v!r} ({type(v).__name__}) is not a real number"
                )
    if not items:
        raise error(f"{name} is empty; expected at least one entry")
    if size is not None and len(items) != size:
        raise error(f"{name} has {len(items)} entries; expected {size}")
    items = [float(v) for v in items]
    if not all(map(math.isfinite, items)):
        raise error(f"{name} = {items} is not finite; pass finite numbers")
    return items


def check_flag(value: Any, name: str, error: type[Exception]) -> bool:
    """``value`` as a bool if it is one (a Python or numpy bool), else raise ``error`` naming it.

    ``bool("no")`` is True: a string, number or None given for a switch is a caller bug.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise error(f"{name} = {value!r}: pass True or False")
