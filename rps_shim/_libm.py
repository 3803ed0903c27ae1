"""cos, sin, atan2 and cubes of small float64 arrays through the C library, on every CPU.

numpy picks a kernel per ufunc and dtype from the CPU at import
(``numpy.lib.introspect.opt_func_info``). For float64 ``sin``, ``cos``, ``arctan2`` and
``power`` an AVX512 CPU (numpy's X86_V4 level) gets SIMD kernels (SVML) whose last bit can differ
from the C library's, while on X86_V3 and below numpy 2.4 returns the C library's values. The
shim's trajectories are meant to be bit-identical from machine to machine (the paper_fig3 digests
of ``tests/stl_cbf/maze/test_reference_digests.py``), so the per-step maps of the few robots
evaluate these functions here, one element at a time through Python's ``math`` (the C library):
the numbers numpy gives on an X86_V3 CPU, whatever the CPU. +, -, *, / and sqrt need nothing:
IEEE 754 rounds them correctly on every kernel.

Input with a value ``math`` refuses (cos/sin of an infinity, a cube that overflows) goes to the
numpy ufunc instead, which returns NaN or inf (with numpy's warning) as before.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _each(scalar: Callable[..., float], ufunc: np.ufunc, *arrays) -> np.ndarray:
    """``scalar`` on every element of the (broadcast) ``arrays`` as float64, as a new array."""
    operands = [np.asarray(a, dtype=float) for a in arrays]
    if any(a.shape != operands[0].shape for a in operands):
        operands = np.broadcast_arrays(*operands)
    try:
        values = [
            scalar(*args) for args in zip(*(a.ravel().tolist() for a in operands), strict=True)
        ]
    except (ValueError, OverflowError):  # math refuses where numpy returns NaN / inf
        return ufunc(*operands)
    return np.array(values, dtype=float).reshape(operands[0].shape)


def cos(theta: np.ndarray) -> np.ndarray:
    """``np.cos(theta)`` with the C library's rounding; any shape, float64."""
    return _each(math.cos, np.cos, theta)


def sin(theta: np.ndarray) -> np.ndarray:
    """``np.sin(theta)`` with the C library's rounding; any shape, float64."""
    return _each(math.sin, np.sin, theta)


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``np.arctan2(y, x)`` with the C library's rounding; broadcast shapes, float64."""
    return _each(math.atan2, np.arctan2, y, x)


def cube(a: np.ndarray) -> np.ndarray:
    """``np.power(a, 3)``, i.e. C ``pow(a, 3.0)`` (one rounding, not ``a * a * a``); float64."""
    return _each(math.pow, np.power, a, 3.0)
