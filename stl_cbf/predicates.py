"""Atomic propositions ``mu`` and their robustness ``h_mu`` (Eq. (eq:propos_def): mu iff h_mu >= 0).

Lemma 1 (lem:predicate) takes ``h_mu`` to be a distance to the satisfying set; the paper writes
``h_mu = -l_mu``, which is never positive, so here every distance predicate is the SIGNED
distance: positive inside the set, negative outside, zero on its boundary; Lipschitz constant 1
in the Euclidean norm of the components it reads.

Every predicate declares its Lipschitz constant ``L`` for a weighting ``M``
(``|h(x) - h(y)| <= L ||x - y||_M``); ``lipschitz_bound(Q)`` rescales it to the requested
weighting (:func:`stl_cbf.lipschitz.norm_ratio`).

Predicates are evaluated on all samples at once and must be POINTWISE: row ``i`` of the result
depends only on ``x[i]``, ``k[i]`` and row ``i`` of each exogenous array (``robustness(s, t)``
evaluates only the slice ``t .. t + horizon``, with absolute indices ``k``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from stl_cbf.errors import SignalError, SpecificationError
from stl_cbf.formulas import Formula, _Context
from stl_cbf.lipschitz import norm_ratio
from stl_cbf.signal import as_weighting

__all__ = [
    "BallDistance",
    "BoxDistance",
    "HalfspaceDistance",
    "LinearPredicate",
    "Predicate",
]

PredicateFn = Callable[[np.ndarray, np.ndarray, Mapping[str, np.ndarray]], Any]


def _vector(v: Any, what: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float).reshape(-1)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise SpecificationError(f"{what} = {v!r}: expected a non-empty vector of finite numbers")
    arr.setflags(write=False)
    return arr


def _dims(dims: Sequence[int] | None, d: int | None, what: str) -> tuple[int, ...] | None:
    if dims is None:
        return None
    out = tuple(int(i) for i in dims)
    if not out or any(i < 0 for i in out) or len(set(out)) != len(out):
        raise SpecificationError(
            f"{what} dims = {dims!r}: expected distinct non-negative state indices"
        )
    if d is not None and len(out) != d:
        raise SpecificationError(f"{what} dims = {dims!r} has {len(out)} entries, expected {d}")
    return out


def _list(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


class Predicate(Formula):
    """Any vectorized function with a declared Lipschitz constant.

    Args:
        fn: ``fn(x, k, exo) -> (T,)`` robustness at every sample; ``x`` is ``(T, n)``, ``k`` the
            ``(T,)`` int sample indices, ``exo`` the signal's exogenous ``name -> (T, ...)``
            arrays. Must be pointwise (module docstring) and never NaN.
        lipschitz: ``L >= 0`` with ``|fn(x) - fn(y)| <= L ||x - y||_Q`` at every fixed ``k`` and
            ``exo`` (0 for a predicate that does not read the state, e.g. a basing signal).
        name: text used by ``str()``; default ``"<fn name> >= 0"``.
        Q: the weighting ``lipschitz`` refers to: ``None`` (identity), ``(n,)`` or ``(n, n)`` PSD.

    Raises:
        SpecificationError: if ``fn`` is not callable or ``lipschitz`` is negative or NaN.
    """

    __slots__ = ("_fn", "_lipschitz", "_name", "_q")

    def __init__(
        self,
        fn: PredicateFn,
        lipschitz: float = 1.0,
        name: str | None = None,
        Q: Any = None,
    ) -> None:
        if not callable(fn):
            raise SpecificationError(f"Predicate fn = {fn!r} is not callable")
        L = float(lipschitz)
        if math.isnan(L) or L < 0.0:
            raise SpecificationError(f"Predicate lipschitz = {lipschitz!r}: expected L >= 0")
        if name is None:
            name = f"{getattr(fn, '__name__', 'predicate')} >= 0"
        q = as_weighting(Q)
        if q is not None:
            q.setflags(write=False)
        object.__setattr__(self, "_fn", fn)
        object.__setattr__(self, "_lipschitz", L)
        object.__setattr__(self, "_name", str(name))
        object.__setattr__(self, "_q", q)

    @property
    def name(self) -> str:
        """Text used by ``str()``."""
        return self._name

    @property
    def lipschitz(self) -> float:
        """Declared constant w.r.t. :attr:`Q`."""
        return self._lipschitz

    @property
    def Q(self) -> np.ndarray | None:
        """The weighting the declared constant refers to (``None``: identity)."""
        return self._q

    def _key(self) -> tuple[Any, ...]:
        q = None if self._q is None else (self._q.shape, self._q.tobytes())
        return (self._fn, self._lipschitz, self._name, q)

    def _values(self, ctx: _Context) -> np.ndarray:
        return self._fn(ctx.x, ctx.k, ctx.exo)

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        raw = self._values(ctx)
        res = np.asarray(raw, dtype=float)
        T = ctx.x.shape[0]
        if res.shape != (T,):
            raise SpecificationError(
                f"predicate {self._name!r} returned shape {np.shape(raw)}; expected ({T},), one "
                "value per sample (vectorize fn over the rows of x)"
            )
        if np.isnan(res).any():
            bad = int(np.flatnonzero(np.isnan(res))[0])
            raise SignalError(
                f"predicate {self._name!r} is NaN at sample {int(ctx.k[bad])}; it must return a "
                "number at every sample"
            )
        if boolean:
            return np.where(res >= 0.0, 1.0, -1.0)
        if res is raw or not res.flags.owndata or not res.flags.writeable:
            res = res.copy()
        return res

    def _native(self, n: int) -> np.ndarray | None:
        """The ``(n, n)`` weighting the constant refers to (``None``: identity)."""
        if self._q is not None and self._q.shape[0] != n:
            raise SpecificationError(
                f"predicate {self._name!r} declares its constant for a {self._q.shape[0]}-state "
                f"weighting, but lipschitz_bound got a {n}x{n} Q"
            )
        return self._q

    def _constant(self, Q: np.ndarray | None) -> float:
        if self._lipschitz == 0.0:
            return 0.0
        if Q is None and self._q is None:
            return self._lipschitz
        n = Q.shape[0] if Q is not None else self._q.shape[0]  # type: ignore[union-attr]
        return self._lipschitz * norm_ratio(self._native(n), Q)

    def _window(self, dt: float | None) -> tuple[float, float]:
        return (0.0, 0.0)

    def __str__(self) -> str:
        return self._name


class _SelectPredicate(Predicate):
    """A predicate reading the state components ``dims`` (all if ``None``), Lipschitz 1 there."""

    __slots__ = ("_sel",)

    def _setup(self, dims: tuple[int, ...] | None, name: str) -> None:
        Predicate.__init__(self, self._h, lipschitz=1.0, name=name)
        object.__setattr__(self, "_sel", dims)

    @property
    def dims(self) -> tuple[int, ...] | None:
        """State components read (``None``: all)."""
        return self._sel

    def _h(self, x: np.ndarray, k: np.ndarray, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def _pick(self, x: np.ndarray, d: int) -> np.ndarray:
        if self._sel is None:
            if x.shape[1] != d:
                raise SignalError(
                    f"predicate {self._name!r} expects {d} state components, the signal has "
                    f"{x.shape[1]}; pass dims=... to choose which"
                )
            return x
        if max(self._sel) >= x.shape[1]:
            raise SignalError(
                f"predicate {self._name!r} reads state components {self._sel}, the signal has "
                f"only {x.shape[1]}"
            )
        return x[:, self._sel]

    def _native(self, n: int) -> np.ndarray | None:
        if self._sel is None:
            return None
        if max(self._sel) >= n:
            raise SpecificationError(
                f"predicate {self._name!r} reads state components {self._sel}, but Q is {n}x{n}"
            )
        M = np.zeros((n, n))
        M[self._sel, self._sel] = 1.0
        return M

    def _constant(self, Q: np.ndarray | None) -> float:
        if Q is None:
            return 1.0
        return norm_ratio(self._native(Q.shape[0]), Q)


class LinearPredicate(_SelectPredicate):
    """``a . x - b >= 0``; robustness ``a . x - b`` (not normalized), Lipschitz ``||a||``.

    For a weighting ``Q`` the constant is ``sup_v |a . v| / ||v||_Q = sqrt(a^T Q^+ a)`` when
    ``a`` lies in the range of ``Q``, and ``inf`` when ``a`` has a component ``Q`` ignores.

    Args:
        a: ``(d,)`` coefficients.
        b: offset.
        dims: state components ``a`` multiplies (default: all, ``d = n``).
        name: text used by ``str()`` (default e.g. ``"x0 >= 0.1"`` or ``"[1, 2]·x >= 3"``).
    """

    __slots__ = ("_a", "_b")

    def __init__(
        self, a: Any, b: float = 0.0, dims: Sequence[int] | None = None, name: str | None = None
    ) -> None:
        av = np.asarray(a, dtype=float).reshape(-1)
        if av.size == 0 or not np.all(np.isfinite(av)):
            raise SpecificationError(f"LinearPredicate a = {a!r}: expected finite coefficients")
        av.setflags(write=False)
        bf = float(b)
        if not math.isfinite(bf):
            raise SpecificationError(f"LinearPredicate b = {b!r}: expected a finite offset")
        sel = _dims(dims, av.size, "LinearPredicate")
        object.__setattr__(self, "_a", av)
        object.__setattr__(self, "_b", bf)
        if name is None:
            idx = [sel[i] if sel else i for i in range(av.size)]
            nz = np.flatnonzero(av)
            if nz.size == 1 and abs(av[nz[0]]) == 1.0:
                i = idx[int(nz[0])]
                name = f"x{i} >= {bf:g}" if av[nz[0]] > 0 else f"x{i} <= {-bf:g}"
            else:
                name = f"{_list(av)}·x >= {bf:g}"
        self._setup(sel, name)

    @property
    def a(self) -> np.ndarray:
        """``(d,)`` coefficients."""
        return self._a

    @property
    def b(self) -> float:
        """Offset."""
        return self._b

    def _key(self) -> tuple[Any, ...]:
        return (self._a.tobytes(), self._b, self._sel, self._name)

    def _h(self, x: np.ndarray, k: np.ndarray, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        out = self._pick(x, self._a.size) @ self._a
        out -= self._b
        return out

    def _native(self, n: int) -> np.ndarray | None:
        a = np.zeros(n)
        sel = self._sel if self._sel is not None else tuple(range(self._a.size))
        if max(sel) >= n:
            raise SpecificationError(
                f"predicate {self._name!r} reads state components {sel}, but Q is {n}x{n}"
            )
        a[list(sel)] = self._a
        return np.outer(a, a)

    def _constant(self, Q: np.ndarray | None) -> float:
        norm = float(np.linalg.norm(self._a))
        if Q is None or norm == 0.0:
            return norm
        return norm_ratio(self._native(Q.shape[0]), Q)


class BoxDistance(_SelectPredicate):
    """Signed Euclidean distance to the box ``lower <= x <= upper``: positive inside.

    Inside: distance to the nearest face, ``min_i min(x_i - lower_i, upper_i - x_i)``; outside:
    ``-||max(lower - x, x - upper, 0)||``. Lipschitz 1 (Lemma 1, sign fixed).

    Args:
        lower: ``(d,)`` lower corner.
        upper: ``(d,)`` upper corner, ``>= lower``.
        dims: state components the box constrains (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_lower", "_upper")

    def __init__(
        self,
        lower: Any,
        upper: Any,
        dims: Sequence[int] | None = None,
        name: str | None = None,
    ) -> None:
        lo = _vector(lower, "BoxDistance lower")
        hi = _vector(upper, "BoxDistance upper")
        if lo.shape != hi.shape or np.any(lo > hi):
            raise SpecificationError(
                f"BoxDistance lower = {lo.tolist()}, upper = {hi.tolist()}: expected equal "
                "lengths and lower <= upper"
            )
        sel = _dims(dims, lo.size, "BoxDistance")
        object.__setattr__(self, "_lower", lo)
        object.__setattr__(self, "_upper", hi)
        self._setup(sel, name or f"in_box({_list(lo)}, {_list(hi)})")

    def _key(self) -> tuple[Any, ...]:
        return (self._lower.tobytes(), self._upper.tobytes(), self._sel, self._name)

    def _h(self, x: np.ndarray, k: np.ndarray, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        p = self._pick(x, self._lower.size)
        d = np.maximum(self._lower - p, p - self._upper)  # > 0 outside along i
        outside = np.sqrt(np.sum(np.maximum(d, 0.0) ** 2, axis=1))
        inside = -np.max(d, axis=1)
        return np.where(outside > 0.0, -outside, inside)


class BallDistance(_SelectPredicate):
    """Signed distance to the ball ``||x - center|| <= radius``: ``radius - ||x - center||``.

    Args:
        center: ``(d,)`` center.
        radius: ``>= 0``.
        dims: state components (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_center", "_radius")

    def __init__(
        self,
        center: Any,
        radius: float,
        dims: Sequence[int] | None = None,
        name: str | None = None,
    ) -> None:
        c = _vector(center, "BallDistance center")
        r = float(radius)
        if not (math.isfinite(r) and r >= 0.0):
            raise SpecificationError(f"BallDistance radius = {radius!r}: expected a finite r >= 0")
        sel = _dims(dims, c.size, "BallDistance")
        object.__setattr__(self, "_center", c)
        object.__setattr__(self, "_radius", r)
        self._setup(sel, name or f"in_ball({_list(c)}, {r:g})")

    def _key(self) -> tuple[Any, ...]:
        return (self._center.tobytes(), self._radius, self._sel, self._name)

    def _h(self, x: np.ndarray, k: np.ndarray, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        p = self._pick(x, self._center.size)
        return self._radius - np.linalg.norm(p - self._center, axis=1)


class HalfspaceDistance(_SelectPredicate):
    """Signed distance to the halfspace ``normal . x <= offset``: ``(offset - normal . x) / norm``.

    Args:
        normal: ``(d,)`` outward normal, non-zero.
        offset: the set is ``normal . x <= offset``.
        dims: state components (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_normal", "_offset")

    def __init__(
        self,
        normal: Any,
        offset: float,
        dims: Sequence[int] | None = None,
        name: str | None = None,
    ) -> None:
        nv = _vector(normal, "HalfspaceDistance normal")
        if not np.any(nv):
            raise SpecificationError("HalfspaceDistance normal is zero: give a non-zero normal")
        off = float(offset)
        if not math.isfinite(off):
            raise SpecificationError(f"HalfspaceDistance offset = {offset!r}: expected finite")
        sel = _dims(dims, nv.size, "HalfspaceDistance")
        object.__setattr__(self, "_normal", nv)
        object.__setattr__(self, "_offset", off)
        self._setup(sel, name or f"{_list(nv)}·x <= {off:g}")

    def _key(self) -> tuple[Any, ...]:
        return (self._normal.tobytes(), self._offset, self._sel, self._name)

    def _h(self, x: np.ndarray, k: np.ndarray, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        p = self._pick(x, self._normal.size)
        out = self._offset - p @ self._normal
        out /= float(np.linalg.norm(self._normal))
        return out
