"""Float sums added left to right: one result to the bit on every supported Python.

``sum()`` of floats is compensated (Neumaier) from Python 3.12 on and plain left to right on 3.10
and 3.11 (the Robotarium server runs 3.10), so the same filter call would differ in its last bits
between the server and a 3.12+ machine. The library's float sums go through these helpers, which
add left to right from 0.0, exactly what ``sum()`` does on 3.10 and 3.11 (its float loop starts
from 0.0 too, so -0.0 terms give 0.0 as there).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import reduce
from operator import add

__all__ = ["left_dot", "left_sum", "pair_dot"]


def left_sum(values: Iterable[float]) -> float:
    """((0.0 + v_0) + v_1) + ... : ``sum(values)`` as Python 3.10 and 3.11 compute it."""
    return reduce(add, values, 0.0)


def left_dot(a: Sequence[float], b: Sequence[float]) -> float:
    """a . b as :func:`left_sum` of the products a_i b_i (a and b of equal length)."""
    if len(a) == 3 and len(b) == 3:  # the unicycle's state: unrolled, the same additions
        return 0.0 + a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return reduce(add, [x * y for x, y in zip(a, b, strict=True)], 0.0)


def pair_dot(a: Sequence[float], b: Sequence[float]) -> float:
    """a . b, as a_0 b_0 + a_1 b_1 for two entries (the filters' planar inputs), else
    :func:`left_dot`."""
    if len(a) == 2:
        return a[0] * b[0] + a[1] * b[1]
    return left_dot(a, b)
