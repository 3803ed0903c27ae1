"""Sampled signals: one layout everywhere, ``(T, n)`` samples with a sampling period ``dt``.

Sample ``k`` of a :class:`Signal` is the state at time ``k * dt`` seconds (``k = 0, ..., T - 1``).
Exogenous signals (inputs the formula reads but the state does not contain, e.g. the maze's basing
signal ``B``) travel with the state as ``name -> (T, ...)`` arrays aligned sample by sample.

This module also holds the signal (semi)norm of Definition 3 (def:signal_norm), with the paper's
``min`` corrected to ``max`` (its own example uses ``max``):
``||s||_[a,b] = max_{t in [a,b]} ||s(t)||_Q``, ``||v||_Q = sqrt(v^T Q v)``.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Mapping
from typing import Any

import numpy as np

from stl_cbf.errors import SignalError, SpecificationError

__all__ = ["Signal", "as_weighting", "signal_norm"]

_REAL_KINDS = "iuf"  # numpy dtype kinds read as real numbers (not bool, complex, str, object)


def real_number(value: Any, what: str, error: type[Exception] = SpecificationError) -> float:
    """``value`` as a float if it is a real number (``int``, ``float``, numpy integer/floating).

    Bools, strings, complex numbers and other objects are refused rather than coerced, so that
    ``dt="0.1"`` or ``a=True`` fail where they are written. NaN and infinities are returned as
    they are: the caller checks the range it needs.

    Args:
        value: the value received.
        what: its name in the message, e.g. ``"dt"``.
        error: exception class to raise.

    Raises:
        error: naming the value and its type.
    """
    if type(value) is float:  # the common case first: construction is on hot paths
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise error(
            f"{what} = {value!r} ({type(value).__name__}): expected a real number (int or float)"
        )
    return float(value)


def real_array(values: Any, what: str, error: type[Exception] = SignalError) -> np.ndarray:
    """``values`` as a float array if its entries are real numbers (ints or floats).

    Raises:
        error: for bool, complex, string or object entries, naming the dtype found.
    """
    if isinstance(values, np.ndarray):
        arr = values
    else:
        try:
            arr = np.asarray(values)
        except ValueError:  # numpy: "inhomogeneous shape", rows of different lengths
            raise error(
                f"{what} = {values!r}: expected a rectangular array of real numbers (rows of "
                "equal length)"
            ) from None
    if arr.dtype.kind not in _REAL_KINDS:
        raise error(
            f"{what} of dtype {arr.dtype}: expected real numbers (ints or floats); bools, "
            "complex numbers and strings are not accepted"
        )
    return arr.astype(float, copy=False)


def _set_state(obj: object, state: Any) -> None:
    """``__setstate__`` of the immutable slotted classes (pickle, copy), past the frozen setattr."""
    if isinstance(state, tuple):  # (instance dict, slot dict) as produced for __slots__ classes
        merged: dict[str, Any] = {}
        for part in state:
            merged.update(part or {})
        state = merged
    for name, value in (state or {}).items():
        # numpy does not pickle the read-only flag: freeze the arrays again
        for arr in value.values() if isinstance(value, dict) else (value,):
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
        object.__setattr__(obj, name, value)


def check_dt(dt: Any) -> float:
    """``dt`` as a float if it is a usable sampling period [s], else :class:`SignalError`.

    Finite, ``> 0`` and a normal float (``>= 2.2e-308``): below that, the sample index of one
    second, ``1 / dt``, overflows a float.
    """
    dt_f = real_number(dt, "dt", SignalError)
    if not (math.isfinite(dt_f) and dt_f > 0.0):
        raise SignalError(f"dt = {dt!r}: expected a finite sampling period > 0 [s]")
    if dt_f < sys.float_info.min:
        raise SignalError(
            f"dt = {dt!r}: below the smallest normal float ({sys.float_info.min:g}), the sample "
            "index of t = 1 s (1 / dt) overflows a float; sample less finely"
        )
    return dt_f


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


class Signal:
    """A uniformly sampled signal ``s(k * dt) = values[k]``; immutable.

    Args:
        values: ``(T, n)`` array of finite samples (a ``(T,)`` array is read as ``(T, 1)``).
        dt: sampling period [s], finite and > 0, at least the smallest normal float (2.2e-308).
        exogenous: optional mapping ``name -> (T, ...)`` array aligned with the samples; predicates
            receive it as their ``exo`` argument (see :class:`stl_cbf.predicates.Predicate`).

    Attributes:
        values: ``(T, n)`` read-only float array.
        dt: sampling period [s].
        exogenous: ``name -> (T, ...)`` read-only arrays (a fresh dict; the arrays are copies).
        n: state dimension.
        duration: ``(T - 1) * dt`` [s], the time of the last sample.

    Raises:
        SignalError: on a wrong shape (also rows of different lengths), a non-finite sample, a
            bad ``dt``, or a misaligned exogenous array.
    """

    __slots__ = ("_ctx", "_dt", "_exogenous", "_values")

    def __init__(
        self,
        values: Any,
        dt: float,
        exogenous: Mapping[str, Any] | None = None,
    ) -> None:
        arr = real_array(values, "signal values")
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise SignalError(
                f"signal values of shape {np.shape(values)}: expected a non-empty (T, n) array "
                "(one row per sample, n >= 1 state components)"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise SignalError(f"signal sample {bad} is not finite ({arr[bad]}); remove or fix it")
        dt_f = check_dt(dt)
        exo: dict[str, np.ndarray] = {}
        for name, val in (exogenous or {}).items():
            a = np.asarray(val)
            if a.ndim == 0 or a.shape[0] != arr.shape[0]:
                raise SignalError(
                    f"exogenous signal {name!r} of shape {a.shape}: expected first axis of length "
                    f"T = {arr.shape[0]} (one entry per sample)"
                )
            exo[str(name)] = _frozen(a)
        object.__setattr__(self, "_values", _frozen(arr))
        object.__setattr__(self, "_dt", dt_f)
        object.__setattr__(self, "_exogenous", exo)
        # the whole-signal evaluation context of robustness_trace, made on first use and kept
        # (with the contiguous columns it makes); it holds the arrays, not the Signal
        object.__setattr__(self, "_ctx", None)

    def __getstate__(self) -> dict[str, Any]:
        return {"_values": self._values, "_dt": self._dt, "_exogenous": self._exogenous}

    def __setstate__(self, state: Any) -> None:
        _set_state(self, state)
        object.__setattr__(self, "_ctx", None)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Signal is immutable: cannot set {name!r}; build a new Signal")

    @property
    def values(self) -> np.ndarray:
        """``(T, n)`` read-only samples."""
        return self._values

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return self._dt

    @property
    def exogenous(self) -> dict[str, np.ndarray]:
        """``name -> (T, ...)`` read-only exogenous arrays (a fresh dict each call)."""
        return dict(self._exogenous)

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self._values.shape[1])

    @property
    def duration(self) -> float:
        """Time of the last sample, ``(T - 1) * dt`` [s]."""
        return (len(self) - 1) * self._dt

    @property
    def times(self) -> np.ndarray:
        """``(T,)`` sample times ``k * dt`` [s]."""
        return np.arange(len(self)) * self._dt

    def __len__(self) -> int:
        return int(self._values.shape[0])

    def __repr__(self) -> str:
        exo = f", exogenous={sorted(self._exogenous)}" if self._exogenous else ""
        return f"Signal(T={len(self)}, n={self.n}, dt={self._dt:g}{exo})"


_WEIGHTINGS: dict[tuple[tuple[int, ...], bytes], np.ndarray] = {}  # validated, read-only
_WEIGHTINGS_MAX = 64


def as_weighting(Q: Any, n: int | None = None) -> np.ndarray | None:
    """Validate a state weighting ``Q`` of the norm ``||v||_Q = sqrt(v^T Q v)``.

    A formula's predicates usually share one weighting, so validated matrices are kept (by
    value, at most 64): the eigenvalue check runs once per distinct ``Q``, not per predicate.

    Args:
        Q: ``None`` (identity), an ``(n,)`` diagonal, or an ``(n, n)`` symmetric positive
            semidefinite matrix.
        n: expected dimension, if known.

    Returns:
        ``None`` for the identity, else the ``(n, n)`` read-only float matrix (never ``Q``
        itself, so the caller's array stays writable and unshared).

    Raises:
        SpecificationError: if ``Q`` is not symmetric PSD, not finite, or of the wrong size.
    """
    if Q is None:
        return None
    M = real_array(Q, "weighting Q", SpecificationError)
    key = (M.shape, M.tobytes())
    hit = _WEIGHTINGS.get(key)
    if hit is None:
        hit = _validated_weighting(M, Q)
        if len(_WEIGHTINGS) >= _WEIGHTINGS_MAX:
            _WEIGHTINGS.clear()
        _WEIGHTINGS[key] = hit
    if n is not None and hit.shape[0] != n:
        raise SpecificationError(
            f"weighting Q is {hit.shape[0]}x{hit.shape[0]} but the state has n = {n} components"
        )
    return hit


def _validated_weighting(M: np.ndarray, Q: Any) -> np.ndarray:
    if M.ndim == 1:
        M = np.diag(M)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise SpecificationError(
            f"weighting Q of shape {np.shape(Q)}: expected an (n,) diagonal or an (n, n) matrix"
        )
    if not np.all(np.isfinite(M)):
        raise SpecificationError(f"weighting Q has non-finite entries: {M.tolist()}")
    scale = max(1.0, float(np.max(np.abs(M))))
    if float(np.max(np.abs(M - M.T))) > 1e-12 * scale:
        raise SpecificationError(f"weighting Q = {M.tolist()} is not symmetric")
    if np.min(np.linalg.eigvalsh(M)) < -1e-12 * scale:
        raise SpecificationError(
            f"weighting Q = {M.tolist()} is not positive semidefinite; ||v||_Q = sqrt(v^T Q v) "
            "needs Q >= 0"
        )
    out = np.array(M, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def signal_norm(values: Any, dt: float | None, window: Any, Q: Any = None) -> float:
    """Signal (semi)norm ``||s||_[a,b] = max_{t in [a,b]} ||s(t)||_Q`` (def:signal_norm, max).

    Which samples the window covers:

    - a :class:`~stl_cbf.lipschitz.LipschitzBound` from ``phi.lipschitz_bound(Q)``: exactly the
      samples ``rho_phi(s, 0)`` reads at this ``dt`` (:meth:`LipschitzBound.samples`), so
      ``|rho(s, 0) - rho(z, 0)| <= L * signal_norm(s - z, dt, bound)`` holds for every ``dt``
      (Theorem 2);
    - ``(a, b)`` in seconds or an :class:`~stl_cbf.formulas.Interval`: mapped to samples by
      :meth:`~stl_cbf.formulas.Interval.to_samples`, the rule of every STL interval.

    The window is truncated to the signal.

    Args:
        values: ``(T, n)`` finite samples (e.g. the difference ``s - z`` of two signals), or a
            :class:`Signal`.
        dt: sampling period [s]; ``None`` takes the :class:`Signal`'s. With a Signal, a ``dt``
            that differs from its own is an error.
        window: a ``LipschitzBound``, an ``Interval`` or ``(a, b)`` in seconds (``b`` may be
            ``inf``).
        Q: weighting, ``None`` (identity), ``(n,)`` diagonal or ``(n, n)`` PSD.

    Returns:
        The norm (0.0 if the window holds no sample of the signal).

    Raises:
        SignalError: non-finite or non-real samples, no sample (``T = 0`` or ``n = 0``), a bad
            ``dt``, or a ``dt`` that contradicts the Signal's.
    """
    from stl_cbf.formulas import Interval  # local: formulas imports this module
    from stl_cbf.lipschitz import LipschitzBound

    if isinstance(values, Signal):
        arr = values.values
        if dt is None:
            dt = values.dt
        elif real_number(dt, "dt", SignalError) != values.dt:
            raise SignalError(
                f"signal_norm got dt = {dt!r} for a Signal sampled at dt = {values.dt!r}: pass "
                "dt=None (or the Signal's dt)"
            )
    else:
        if dt is None:
            raise SignalError("signal_norm of a plain array needs its sampling period dt [s]")
        arr = real_array(values, "signal_norm values")
        if arr.ndim == 1:
            arr = arr[:, None]
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise SignalError(
                f"signal_norm values: sample {bad} is not finite ({arr[bad]}); the norm of a "
                "signal with NaN or inf samples is undefined"
            )
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise SignalError(
            f"signal_norm values of shape {arr.shape}: expected a non-empty (T, n) array (the "
            "norm of no samples is undefined)"
        )
    dtf = check_dt(dt)
    if isinstance(window, LipschitzBound):
        lo, hi = window.samples(dtf)
    else:
        interval = window if isinstance(window, Interval) else Interval(*window)
        lo, hi = interval.to_samples(dtf)
    T = arr.shape[0]
    hi_idx = T - 1 if hi is None or not math.isfinite(hi) else min(int(hi), T - 1)
    if lo > hi_idx:
        return 0.0
    seg = arr[int(lo) : hi_idx + 1]
    M = as_weighting(Q, arr.shape[1])
    sq = np.einsum("ij,ij->i", seg, seg) if M is None else np.einsum("ij,jk,ik->i", seg, M, seg)
    return float(np.sqrt(max(float(np.max(sq)), 0.0)))
