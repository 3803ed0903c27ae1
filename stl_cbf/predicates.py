"""Atomic propositions ``mu`` and their robustness ``h_mu`` (Eq. (7): mu iff h_mu >= 0).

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
from stl_cbf.signal import as_weighting, real_array, real_number

__all__ = [
    "BallDistance",
    "BoxDistance",
    "HalfspaceDistance",
    "LinearPredicate",
    "Predicate",
]

_SLOT_SETTERS: dict[type, list] = {}  # class -> its slots' (name, setter), for renamed()
_MISSING = object()

PredicateFn = Callable[[np.ndarray, np.ndarray, Mapping[str, np.ndarray]], Any]

_set = object.__setattr__  # the nodes are immutable: fields are set past their __setattr__


def _vector(v: Any, what: str) -> np.ndarray:
    # the common case (a short list of floats) without numpy's conversion machinery
    if type(v) is list and v and all(type(e) is float and math.isfinite(e) for e in v):
        arr = np.array(v)
        arr.setflags(write=False)
        return arr
    arr = real_array(v, what, SpecificationError)
    if arr.ndim > 1:  # a (1, d) or (d, 1) nesting is a mistake, not a vector to flatten
        raise SpecificationError(
            f"{what} = {v!r} has shape {arr.shape}: expected a vector, shape (d,)"
        )
    arr = arr.reshape(-1)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise SpecificationError(f"{what} = {v!r}: expected a non-empty vector of finite numbers")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _dims(dims: Sequence[int] | None, d: int | None, what: str) -> tuple[int, ...] | None:
    if dims is None:
        return None
    if isinstance(dims, (str, bytes)) or not hasattr(dims, "__iter__"):
        raise SpecificationError(
            f"{what} dims = {dims!r}: expected a sequence of state indices, e.g. dims=[0]"
        )
    if any(isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) for i in dims):
        raise SpecificationError(f"{what} dims = {dims!r}: expected integer state indices")
    out = tuple(int(i) for i in dims)
    if not out or any(i < 0 for i in out) or len(set(out)) != len(out):
        raise SpecificationError(
            f"{what} dims = {dims!r}: expected distinct non-negative state indices"
        )
    if d is not None and len(out) != d:
        raise SpecificationError(f"{what} dims = {dims!r} has {len(out)} entries, expected {d}")
    return out


def _affine(p: np.ndarray, a: np.ndarray, c: float) -> np.ndarray:
    """``p @ a + c`` as a fresh ``(T,)`` array, one column at a time (no BLAS).

    BLAS matrix-vector products start threads, which on a loaded machine cost milliseconds; a
    few column passes (zero coefficients skipped) cost microseconds. The products are summed
    left to right, then ``c`` is added.
    """
    if a.size > 8:
        out = p @ a
        out += c
        return out
    coefs = a.tolist()
    nonzero = [i for i, ai in enumerate(coefs) if ai != 0.0]
    if len(nonzero) == 1 and coefs[nonzero[0]] == 1.0:
        return p[:, nonzero[0]] + c  # x_i * 1 + c in one pass
    out = None
    tmp = None
    for i, ai in enumerate(coefs):
        if ai == 0.0:
            continue
        if out is None:
            out = np.multiply(p[:, i], ai)
            continue
        if tmp is None:
            tmp = np.empty(p.shape[0])
        np.multiply(p[:, i], ai, out=tmp)
        out += tmp
    if out is None:
        return np.full(p.shape[0], c)
    out += c
    return out


def _name_arg(name: Any, what: str) -> str | None:
    """``name`` if it is ``None`` or a string (numpy's ``str_`` as a ``str``), else an error."""
    if name is None or type(name) is str:
        return name
    if isinstance(name, str):
        return str(name)
    raise SpecificationError(
        f"{what} name = {name!r} ({type(name).__name__}): expected a str, the text str() prints"
    )


def _list(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


class Predicate(Formula):
    """Any vectorized function with a declared Lipschitz constant.

    Args:
        fn: ``fn(x, k, exo) -> (T,)`` robustness at every sample; ``x`` is ``(T, n)``, ``k`` the
            ``(T,)`` int sample indices, ``exo`` the signal's exogenous ``name -> (T, ...)``
            arrays. Must be pointwise (module docstring) and never NaN (a SignalError names
            the sample). ``+-inf`` is accepted, e.g. ``+inf`` for "no obstacle at all": min and
            max read it like the ``+-inf`` of a window cut off by the end of the signal, and
            the gradient where ``rho`` is infinite is zero; Theorem 2's bound says nothing
            there (``inf - inf``).
        lipschitz: ``L >= 0`` with ``|fn(x) - fn(y)| <= L ||x - y||_Q`` at every fixed ``k`` and
            ``exo`` (0 for a predicate that does not read the state, e.g. a basing signal).
        name: text used by ``str()`` (a str); default ``"<fn name> >= 0"``.
        Q: the weighting ``lipschitz`` refers to: ``None`` (identity), ``(n,)`` or ``(n, n)`` PSD.
        gradient: optional ``gradient(x, k, exo) -> (T, n)``, the gradient (or a subgradient) of
            ``fn`` with respect to each row of ``x``; needed by
            :meth:`~stl_cbf.formulas.Formula.robustness_gradient` when ``lipschitz > 0``; real
            and finite (a Lipschitz function's gradient is bounded by ``L``).

    Raises:
        SpecificationError: if ``fn`` or ``gradient`` is not callable, ``lipschitz`` is not a
            number ``>= 0`` or ``name`` is not a str.
    """

    __slots__ = ("_fn", "_grad_fn", "_lipschitz", "_name", "_q")

    def __init__(
        self,
        fn: PredicateFn,
        lipschitz: float = 1.0,
        name: str | None = None,
        Q: Any = None,
        gradient: PredicateFn | None = None,
    ) -> None:
        if not callable(fn):
            raise SpecificationError(f"Predicate fn = {fn!r} is not callable")
        if gradient is not None and not callable(gradient):
            raise SpecificationError(f"Predicate gradient = {gradient!r} is not callable")
        L = real_number(lipschitz, "Predicate lipschitz")
        if not L >= 0.0:
            raise SpecificationError(f"Predicate lipschitz = {lipschitz!r}: expected L >= 0")
        if name is None:
            name = f"{getattr(fn, '__name__', 'predicate')} >= 0"
        q = as_weighting(Q)
        if q is not None:
            q.setflags(write=False)
        object.__setattr__(self, "_fn", fn)
        object.__setattr__(self, "_grad_fn", gradient)
        object.__setattr__(self, "_lipschitz", L)
        object.__setattr__(
            self, "_name", name if type(name) is str else _name_arg(name, "Predicate")
        )
        object.__setattr__(self, "_q", q)

    @property
    def name(self) -> str:
        """Text used by ``str()``."""
        return self._name

    def renamed(self, name: str) -> Predicate:
        """The same predicate under another ``name`` (what ``str()`` prints); ``self`` unchanged.

        Used by :func:`stl_cbf.parse` so that a predicate prints as the name of the text.
        """
        cls = type(self)
        out = object.__new__(cls)
        setters = _SLOT_SETTERS.get(cls)
        if setters is None:  # every slot of the class and its bases but the kept windows
            setters = _SLOT_SETTERS[cls] = [
                (slot, c.__dict__[slot].__set__)
                for c in cls.__mro__
                for slot in c.__dict__.get("__slots__", ())
                if slot != "_windows" and slot in c.__dict__
            ]
        missing = _MISSING
        for slot, set_slot in setters:
            value = getattr(self, slot, missing)
            if value is not missing:
                set_slot(out, value)
        _NAME(out, name if type(name) is str else _name_arg(name, "renamed"))
        return out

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
        res = np.asarray(raw)
        if res.dtype.kind != "f":
            if res.dtype.kind not in "iu":
                raise SpecificationError(
                    f"predicate {self.name!r} returned values of dtype {res.dtype}; expected real "
                    "robustness values (positive where the predicate holds), not "
                    + ("booleans" if res.dtype.kind == "b" else "complex numbers or strings")
                )
            res = res.astype(float)
        T = ctx.x.shape[0]
        if res.shape != (T,):
            raise SpecificationError(
                f"predicate {self.name!r} returned shape {np.shape(raw)}; expected ({T},), one "
                "value per sample (vectorize fn over the rows of x)"
            )
        self._check_nan(res, ctx)
        if boolean:
            return np.where(res >= 0.0, 1.0, -1.0)
        if res is raw or not res.flags.owndata or not res.flags.writeable:
            res = res.copy()
        return res

    def _check_nan(self, res: np.ndarray, ctx: _Context) -> None:
        # min propagates NaN: one pass, no temporary (np.dot would be one pass too, but BLAS
        # threads on a loaded machine cost milliseconds)
        if math.isnan(np.minimum.reduce(res)):
            bad = int(np.flatnonzero(np.isnan(res))[0])
            raise SignalError(
                f"predicate {self.name!r} is NaN at sample {int(ctx.k[bad])}; it must return a "
                "number at every sample"
            )

    def _gradient(self, ctx: _Context) -> np.ndarray:
        """``(T', n)`` gradient of the predicate's value w.r.t. each row of ``ctx.x``."""
        n = ctx.x.shape[1]
        if self._lipschitz == 0.0:
            return np.zeros((ctx.x.shape[0], n))  # declared independent of the state
        if self._grad_fn is None:
            raise SpecificationError(
                f"predicate {self.name!r} has no gradient: pass gradient=fn(x, k, exo) -> (T, n) "
                "to Predicate to differentiate formulas that use it"
            )
        raw = self._grad_fn(ctx.x, ctx.k, ctx.exo)
        g = real_array(raw, f"gradient of predicate {self.name!r}", SpecificationError)
        if g.shape != ctx.x.shape:
            raise SpecificationError(
                f"gradient of predicate {self.name!r} has shape {g.shape}; expected "
                f"{ctx.x.shape}, one row per sample"
            )
        if not np.all(np.isfinite(g)):
            bad = int(np.argwhere(~np.isfinite(g))[0, 0])
            raise SignalError(
                f"gradient of predicate {self.name!r} is not finite at sample "
                f"{int(ctx.k[bad])} ({g[bad].tolist()}); a Lipschitz predicate's gradient is "
                "a finite vector (norm <= its constant)"
            )
        return g

    def _native(self, n: int) -> np.ndarray | None:
        """The ``(n, n)`` weighting the constant refers to (``None``: identity)."""
        if self._q is not None and self._q.shape[0] != n:
            raise SpecificationError(
                f"predicate {self.name!r} declares its constant for a {self._q.shape[0]}-state "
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
    """A predicate reading the state components ``dims`` (all if ``None``), Lipschitz 1 there.

    Subclasses hold the components as ``_sel`` (a slot, or a property of their own fields).
    """

    __slots__ = ()

    def _setup(self, dims: tuple[int, ...] | None, name: str | None) -> None:
        # Only the name and the components: a built-in has no fn, no gradient fn, its constant
        # is 1 and its weighting the identity (the properties below say so without a field);
        # every method of Predicate that reads those fields is overridden here.
        _set(self, "_name", name)
        _set(self, "_sel", dims)

    @property
    def lipschitz(self) -> float:
        """Declared constant: 1 in the Euclidean norm of the components read."""
        return 1.0

    @property
    def Q(self) -> None:
        """The weighting the constant refers to: the identity (``None``)."""
        return None

    @property
    def name(self) -> str:
        """Text used by ``str()``."""
        if self._name is None:  # the default name is formatted on first use
            object.__setattr__(self, "_name", self._default_name())
        return self._name

    def _default_name(self) -> str:
        raise NotImplementedError

    def __str__(self) -> str:
        return self.name

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        res = self._h(ctx.x, None, ctx.exo)  # fresh float array; built-ins never read k
        self._check_nan(res, ctx)  # finite inputs can still overflow to inf - inf
        if boolean:
            return np.where(res >= 0.0, 1.0, -1.0)
        return res

    def _gradient(self, ctx: _Context) -> np.ndarray:
        n = ctx.x.shape[1]
        g = np.zeros((ctx.x.shape[0], n))
        sub = self._grad(self._pick(ctx.x, self._dim()))
        if self._sel is None:
            g[:] = sub
        else:
            g[:, list(self._sel)] = sub
        return g

    def _dim(self) -> int:
        raise NotImplementedError

    def _grad(self, p: np.ndarray) -> np.ndarray:
        """``(T, d)`` gradient of ``_h`` w.r.t. the selected components ``p``."""
        raise NotImplementedError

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
                    f"predicate {self.name!r} expects {d} state components, the signal has "
                    f"{x.shape[1]}; pass dims=... to choose which"
                )
            return x
        if max(self._sel) >= x.shape[1]:
            raise SignalError(
                f"predicate {self.name!r} reads state components {self._sel}, the signal has "
                f"only {x.shape[1]}"
            )
        return x[:, self._sel]

    def _native(self, n: int) -> np.ndarray | None:
        if self._sel is None:
            d = self._dim()
            if n != d:  # it reads the whole state: Q must be d x d
                raise SpecificationError(
                    f"predicate {self.name!r} reads all {d} state components, but Q is {n}x{n}; "
                    f"pass a {d}x{d} Q, or dims=... to choose the components"
                )
            return None
        if max(self._sel) >= n:
            raise SpecificationError(
                f"predicate {self.name!r} reads state components {self._sel}, but Q is {n}x{n}"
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
    Gradient ``a`` (on the components ``dims``).

    Args:
        a: ``(d,)`` coefficients.
        b: offset.
        dims: state components ``a`` multiplies (default: all, ``d = n``).
        name: text used by ``str()`` (default e.g. ``"x0 >= 0.1"`` or ``"[1, 2]·x >= 3"``).
    """

    # _lp = (coefs, b, unit, sel, name): the coefficients as a tuple, the offset, the one-column
    # form (see _unit_column; None: not computed yet), the components read (None: all) and the
    # name given (None: the default, formatted on first use); one tuple set once, because every
    # field set past the frozen __setattr__ is a call. The array of a is made on first use.
    __slots__ = ("_a", "_lp")

    def __init__(
        self, a: Any, b: float = 0.0, dims: Sequence[int] | None = None, name: str | None = None
    ) -> None:
        if type(a) is list and len(a) == 2 and dims is None and type(b) is float:
            # the commonest case, a planar state: two finite floats (x - x is 0 for a finite x
            # and NaN for inf and NaN, so the sum is 0 only if all three are finite), checked
            # and kept without a loop
            e0, e1 = a
            if (
                type(e0) is float
                and type(e1) is float
                and (e0 - e0) + (e1 - e1) + (b - b) == 0.0
                and (name is None or type(name) is str)
            ):
                if e1 == 0.0 and (e0 == 1.0 or e0 == -1.0):  # _unit_column's result
                    unit = _UNIT_X0_POS if e0 > 0.0 else _UNIT_X0_NEG
                elif e0 == 0.0 and (e1 == 1.0 or e1 == -1.0):
                    unit = _UNIT_X1_POS if e1 > 0.0 else _UNIT_X1_NEG
                else:
                    unit = ()
                _LP(self, ((e0, e1), b, unit, None, name))
                return
        coefs = None
        unit = None  # see _unit_column
        if type(a) is list and 0 < len(a) <= 8:
            # a short list of finite floats (the common case): kept as a tuple, the read-only
            # array is made on first use (_arr); the unit-coefficient evaluation never needs it
            nonzero = -1
            for i, e in enumerate(a):
                if type(e) is not float or e - e != 0.0:  # e - e is NaN for inf and NaN
                    break
                if e != 0.0:
                    nonzero = i if nonzero == -1 else -2
            else:
                coefs = tuple(a)
                if dims is None:  # _unit_column's result, found in the same pass
                    e = a[nonzero] if nonzero >= 0 else 0.0
                    unit = (nonzero, e > 0.0, len(a)) if e == 1.0 or e == -1.0 else ()
        if coefs is None:
            av = _vector(a, "LinearPredicate a")
            coefs = tuple(av.tolist())
            _set(self, "_a", av)
        bf = b if type(b) is float else real_number(b, "LinearPredicate b")
        if bf - bf != 0.0:  # inf or NaN
            raise SpecificationError(f"LinearPredicate b = {b!r}: expected a finite offset")
        sel = None if dims is None else _dims(dims, len(coefs), "LinearPredicate")
        _LP(
            self,
            (
                coefs,
                bf,
                unit,
                sel,
                name if name is None or type(name) is str else _name_arg(name, "LinearPredicate"),
            ),
        )

    @property
    def _coefs(self) -> tuple[float, ...]:
        return self._lp[0]

    @property
    def _b(self) -> float:
        return self._lp[1]

    @property
    def _sel(self) -> tuple[int, ...] | None:
        return self._lp[3]

    @property
    def name(self) -> str:
        """Text used by ``str()``."""
        name = self._lp[4]
        if name is None:  # the default name is formatted on first use
            try:
                return self._name
            except AttributeError:
                name = self._default_name()
                _NAME(self, name)
        return name

    def renamed(self, name: str) -> LinearPredicate:
        """The same predicate under another ``name`` (what ``str()`` prints); ``self`` unchanged."""
        out = super().renamed(name)
        _LP(out, (*self._lp[:4], out._name))
        return out

    def _arr(self) -> np.ndarray:
        """``(d,)`` read-only coefficient array (made on first use)."""
        try:
            return self._a
        except AttributeError:
            av = np.array(self._coefs)
            av.setflags(write=False)
            _set(self, "_a", av)
            return av

    def _default_name(self) -> str:
        av, bf, sel = self._arr(), self._b, self._sel
        idx = [sel[i] if sel else i for i in range(av.size)]
        nz = np.flatnonzero(av)
        if nz.size == 1 and abs(av[nz[0]]) == 1.0:
            i = idx[int(nz[0])]
            return f"x{i} >= {bf:g}" if av[nz[0]] > 0 else f"x{i} <= {-bf:g}"
        return f"{_list(av)}·x >= {bf:g}"

    @property
    def a(self) -> np.ndarray:
        """``(d,)`` coefficients."""
        return self._arr()

    @property
    def b(self) -> float:
        """Offset."""
        return self._b

    def _key(self) -> tuple[Any, ...]:
        return (self._arr().tobytes(), self._b, self._sel, self.name)

    def _dim(self) -> int:
        return len(self._coefs)

    def _h(self, x: np.ndarray, k: Any, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        return _affine(self._pick(x, len(self._coefs)), self._arr(), -self._b)

    def _unit_column(self) -> tuple[int, bool, int] | tuple[()]:
        """``(column, sign > 0, columns needed)`` if a single coefficient is non-zero and is
        +-1, else ``()``; kept on the node (it depends only on ``a`` and ``dims``)."""
        lp = self._lp
        unit = lp[2]
        if unit is not None:
            return unit
        coefs = lp[0]
        unit = ()
        if coefs.count(0.0) == len(coefs) - 1:  # one non-zero coefficient (-0.0 counts as 0)
            i = 0
            for ai in coefs:
                if ai != 0.0:
                    break
                i += 1
            if ai == 1.0 or ai == -1.0:
                sel = lp[3]
                col = i if sel is None else sel[i]
                unit = (col, ai > 0.0, len(coefs) if sel is None else max(sel) + 1)
        _LP(self, (coefs, lp[1], unit, lp[3], lp[4]))
        return unit

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        lp = self._lp
        unit = lp[2]
        if unit is None:
            unit = self._unit_column()
        if unit and not boolean:
            col, positive, need = unit
            width = ctx.x.shape[1]
            if width == need or (lp[3] is not None and width > need):
                # +-x_col - b in one pass: x_col * 1 + c is x_col + c, and x_col * -1 + c is
                # c - x_col, to the bit (IEEE: c + -v = c - v). No NaN check: the samples are
                # finite (Signal) and the offset is, so the sum is a number (at worst +-inf).
                # On a whole signal the column is read from its contiguous copy (same values).
                cols = ctx._cols
                if cols is False:
                    v = ctx.x[:, col]
                else:
                    v = (cols if cols is not None else ctx.columns())[col]
                if positive:
                    return v + (-lp[1])
                return np.subtract(-lp[1], v)
        return super()._eval(ctx, boolean)

    def _into(self, ctx: _Context, dst: np.ndarray) -> bool:
        # the one-column form of _eval (same operation, same values), written into dst
        lp = self._lp
        unit = lp[2]
        if unit is None:
            unit = self._unit_column()
        if not unit:
            return False
        col, positive, need = unit
        width = ctx.x.shape[1]
        if not (width == need or (lp[3] is not None and width > need)):
            return False
        cols = ctx._cols
        if cols is None:
            cols = ctx.columns()
        v = ctx.x[:, col] if cols is False else cols[col]
        c = _offsets.get(lp[1])
        if c is None:
            c = _offset(lp[1])
        if positive:
            np.add(v, c, out=dst)
        else:
            np.subtract(c, v, out=dst)
        return True

    def _grad(self, p: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self._arr(), p.shape)

    def _native(self, n: int) -> np.ndarray | None:
        if self._sel is None and n != len(self._coefs):  # it reads the whole d-state
            raise SpecificationError(
                f"predicate {self.name!r} reads all {len(self._coefs)} state components, but Q "
                f"is {n}x{n}; pass a {len(self._coefs)}x{len(self._coefs)} Q, or dims=... to "
                "choose the components"
            )
        a = np.zeros(n)
        sel = self._sel if self._sel is not None else tuple(range(len(self._coefs)))
        if max(sel) >= n:
            raise SpecificationError(
                f"predicate {self.name!r} reads state components {sel}, but Q is {n}x{n}"
            )
        a[list(sel)] = self._arr()
        return np.outer(a, a)

    def _constant(self, Q: np.ndarray | None) -> float:
        norm = float(np.linalg.norm(self._arr()))
        if Q is None or norm == 0.0:
            return norm
        return norm_ratio(self._native(Q.shape[0]), Q)


# _unit_column's results for a planar predicate reading one coordinate, made once
_UNIT_X0_POS, _UNIT_X0_NEG, _UNIT_X1_POS, _UNIT_X1_NEG = (
    (0, True, 2),
    (0, False, 2),
    (1, True, 2),
    (1, False, 2),
)
_LP = LinearPredicate.__dict__["_lp"].__set__

# -b as a 0-d array, per offset b: numpy adds a 0-d float64 array to an array ~0.3 us faster than
# a Python float (the same IEEE operation: x + (-b) and -b - x, the same values)
_offsets: dict[float, np.ndarray] = {}


def _offset(b: float) -> np.ndarray:
    if len(_offsets) >= 256:
        _offsets.clear()
    c = _offsets[b] = np.array(-b)
    c.setflags(write=False)
    return c


_NAME = Predicate.__dict__["_name"].__set__


class BoxDistance(_SelectPredicate):
    """Signed Euclidean distance to the box ``lower <= x <= upper``: positive inside.

    Inside: distance to the nearest face, ``min_i min(x_i - lower_i, upper_i - x_i)``; outside:
    ``-||max(lower - x, x - upper, 0)||``. Lipschitz 1 (Lemma 1, sign fixed). Gradient: inside,
    ``-+e_i`` of the nearest face (the first on a tie); outside, ``-d / ||d||`` with ``d`` the
    excess vector.

    Args:
        lower: ``(d,)`` lower corner.
        upper: ``(d,)`` upper corner, ``>= lower``.
        dims: state components the box constrains (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_lower", "_sel", "_upper")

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
        self._setup(
            sel, name if name is None or type(name) is str else _name_arg(name, type(self).__name__)
        )

    def _default_name(self) -> str:
        return f"in_box({_list(self._lower)}, {_list(self._upper)})"

    def _key(self) -> tuple[Any, ...]:
        return (self._lower.tobytes(), self._upper.tobytes(), self._sel, self.name)

    def _dim(self) -> int:
        return self._lower.size

    def _h(self, x: np.ndarray, k: Any, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        p = self._pick(x, self._lower.size)
        d = np.maximum(self._lower - p, p - self._upper)  # > 0 outside along i
        outside = np.sqrt(np.sum(np.maximum(d, 0.0) ** 2, axis=1))
        inside = -np.max(d, axis=1)
        return np.where(outside > 0.0, -outside, inside)

    def _grad(self, p: np.ndarray) -> np.ndarray:
        below = self._lower - p
        above = p - self._upper
        d = np.maximum(below, above)
        sign = np.where(below >= above, 1.0, -1.0)  # d h / d p_i of the face term: +1 at lower
        pos = np.maximum(d, 0.0)
        outside = np.sqrt(np.sum(pos**2, axis=1))
        g = np.zeros_like(p)
        out = outside > 0.0
        g[out] = sign[out] * pos[out] / outside[out, None]
        rows = np.flatnonzero(~out)
        i = np.argmax(d[rows], axis=1)
        g[rows, i] = sign[rows, i]
        return g


class BallDistance(_SelectPredicate):
    """Signed distance to the ball ``||x - center|| <= radius``: ``radius - ||x - center||``.

    Gradient ``-(x - center) / ||x - center||`` (0 at the centre, a subgradient there).

    Args:
        center: ``(d,)`` center.
        radius: ``>= 0``.
        dims: state components (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_center", "_radius", "_sel")

    def __init__(
        self,
        center: Any,
        radius: float,
        dims: Sequence[int] | None = None,
        name: str | None = None,
    ) -> None:
        c = _vector(center, "BallDistance center")
        r = real_number(radius, "BallDistance radius")
        if not (math.isfinite(r) and r >= 0.0):
            raise SpecificationError(f"BallDistance radius = {radius!r}: expected a finite r >= 0")
        sel = _dims(dims, c.size, "BallDistance")
        object.__setattr__(self, "_center", c)
        object.__setattr__(self, "_radius", r)
        self._setup(
            sel, name if name is None or type(name) is str else _name_arg(name, type(self).__name__)
        )

    def _default_name(self) -> str:
        return f"in_ball({_list(self._center)}, {self._radius:g})"

    def _key(self) -> tuple[Any, ...]:
        return (self._center.tobytes(), self._radius, self._sel, self.name)

    def _dim(self) -> int:
        return self._center.size

    def _h(self, x: np.ndarray, k: Any, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        p = self._pick(x, self._center.size)
        return self._radius - np.linalg.norm(p - self._center, axis=1)

    def _grad(self, p: np.ndarray) -> np.ndarray:
        v = p - self._center
        r = np.linalg.norm(v, axis=1)
        return -v / np.where(r > 0.0, r, 1.0)[:, None]


class HalfspaceDistance(_SelectPredicate):
    """Signed distance to the halfspace ``normal . x <= offset``: ``(offset - normal . x) / norm``.

    Gradient ``-normal / ||normal||``.

    Args:
        normal: ``(d,)`` outward normal, non-zero.
        offset: the set is ``normal . x <= offset``.
        dims: state components (default: all, ``d = n``).
        name: text used by ``str()``.
    """

    __slots__ = ("_normal", "_offset", "_sel")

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
        off = real_number(offset, "HalfspaceDistance offset")
        if not math.isfinite(off):
            raise SpecificationError(f"HalfspaceDistance offset = {offset!r}: expected finite")
        sel = _dims(dims, nv.size, "HalfspaceDistance")
        object.__setattr__(self, "_normal", nv)
        object.__setattr__(self, "_offset", off)
        self._setup(
            sel, name if name is None or type(name) is str else _name_arg(name, type(self).__name__)
        )

    def _default_name(self) -> str:
        return f"{_list(self._normal)}·x <= {self._offset:g}"

    def _key(self) -> tuple[Any, ...]:
        return (self._normal.tobytes(), self._offset, self._sel, self.name)

    def _dim(self) -> int:
        return self._normal.size

    def _h(self, x: np.ndarray, k: Any, exo: Mapping[str, np.ndarray]) -> np.ndarray:
        scale = float(np.linalg.norm(self._normal))
        p = self._pick(x, self._normal.size)
        out = _affine(p, -self._normal, self._offset)
        out /= scale
        return out

    def _grad(self, p: np.ndarray) -> np.ndarray:
        return np.broadcast_to(-self._normal / float(np.linalg.norm(self._normal)), p.shape)
