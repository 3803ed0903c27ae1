"""STL formulas as immutable trees: robustness, Boolean satisfaction, horizon and Lipschitz bound.

Syntax (Eq. (6)): ``phi ::= mu | ~phi | phi & phi | phi | phi | phi U[a,b] phi`` with
``F[a,b] phi`` and ``G[a,b] phi``; ``0 <= a <= b``, ``b = inf`` allowed. Predicates live in
:mod:`stl_cbf.predicates`.

Semantics on a sampled :class:`~stl_cbf.signal.Signal` (sample ``k`` at time ``k * dt``; ``t``
below is a sample index; max/min space robustness):

- ``rho(mu, t) = h_mu(x[t])`` (positive inside the predicate's set, Lemma 1 with the sign fixed);
- ``rho(~phi, t) = -rho(phi, t)`` (Lemma 2 with the sign fixed);
- ``rho(phi_1 & ... & phi_m, t) = min_i rho(phi_i, t)``, ``|`` uses ``max``;
- ``rho(G[a,b] phi, t) = min_{t' in [t+a, t+b]} rho(phi, t')``, ``F`` uses ``max``;
- ``rho(phi U[a,b] psi, t) = max_{t' in [t+a, t+b]} min(rho(psi, t'),
  min_{t'' in [t, t']} rho(phi, t''))`` (inclusive Donzé–Maler, Lemma 3).

**End of signal: windows are truncated.** A window ``[t+a, t+b]`` is intersected with the
samples ``0 .. T-1``; the signal is never extended. A window with no sample left gives the
neutral element: ``+inf`` for ``G``, ``-inf`` for ``F`` and ``U``. ``robustness(s, t)`` is
therefore defined for every ``0 <= t < T`` and equals ``robustness_trace(s)[t]``; use
:meth:`Formula.horizon_fits` to check that no window was cut (``t + horizon`` inside the signal),
which is what Theorem 2's bound assumes of a finite expert.

**Satisfaction.** :meth:`Formula.satisfies` is the Boolean semantics (``mu`` holds iff
``h_mu >= 0``, Eq. (7)), computed with the same kernels on +-1 values. Robustness is
sound for it: ``rho > 0`` implies satisfied, ``rho < 0`` implies violated; ``rho = 0`` is the
boundary, where either can hold (e.g. ``h_mu = 0``: ``mu`` and ``~mu`` both have ``rho = 0``).

**Intervals** are given in seconds (default) or samples; :meth:`Interval.to_samples` is the one
place where seconds become samples: each end to its nearest sample, ``floor(a / dt + 1/2)``, and
an interval holding no sample time reads the one sample nearest its midpoint. Each interval is
converted on its own, so on a grid the windows add up in samples: :meth:`Formula.horizon_samples`
and ``lipschitz_bound(...).samples(dt)`` are exactly what ``rho`` reads, while
:attr:`Formula.horizon` is the continuous-time horizon.

Text: :func:`stl_cbf.parse` reads what ``str()`` writes. Gradients:
:meth:`Formula.robustness_gradient` (:mod:`stl_cbf.gradient`). Evaluation: one vectorized kernel
per operator over the whole trace, for every window length (:mod:`stl_cbf.sliding`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from stl_cbf import sliding
from stl_cbf._depth import guard_recursion, too_deep
from stl_cbf.errors import FormulaDepthError, SignalError, SpecificationError
from stl_cbf.lipschitz import LipschitzBound
from stl_cbf.signal import Signal, _set_state, as_weighting, real_number

__all__ = [
    "Always",
    "And",
    "Eventually",
    "Formula",
    "Interval",
    "Not",
    "Or",
    "Until",
]

_UNITS = ("seconds", "samples")
_set = object.__setattr__  # the nodes are immutable: fields are set past their __setattr__
_EXACT_INT = 2**53  # whole numbers of samples below this are exact as floats
_FAR = int(sys.float_info.max)  # [samples] a start whose index overflows a float: no sample


def _fmt(v: float) -> str:
    """Shortest text that reads back as the same float (``10`` not ``10.0``; ``0.1``; ``inf``)."""
    if v == math.inf:
        return "inf"
    if type(v) is int:  # a sample bound (below 2**53: exact as the float parse reads)
        return str(v)
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


def _what(a: Any, b: Any, which: str) -> str:
    return f"interval [{a!r}, {b!r}]: {which}"


def _bound(a: Any, b: Any, value: Any, which: str) -> float:
    """An interval bound as a float, or a SpecificationError naming it (an int beyond the
    float range included: ``10**400`` is no number of seconds; ``math.inf`` is unbounded)."""
    try:
        # int/float first without a call: intervals are built on hot paths (formula per query)
        if type(value) is int or type(value) is float:
            return float(value)
        return real_number(value, _what(a, b, which))
    except OverflowError:
        digits = len(str(abs(int(value))))
        raise SpecificationError(
            f"interval bound {which} = an integer of {digits} digits is too large for a float "
            f"(at most {sys.float_info.max:.4g}): use math.inf for an unbounded interval"
        ) from None


class Interval:
    """A time interval ``[a, b]``, ``0 <= a <= b``, ``b = inf`` allowed; immutable.

    Args:
        a: start, finite, ``>= 0``.
        b: end, ``>= a`` (``math.inf`` for unbounded).
        unit: ``"seconds"`` (default) or ``"samples"`` (then ``a`` and ``b`` are integers below
            ``2**53``, or ``b = inf``).

    Raises:
        SpecificationError: on negative, reversed, non-finite or non-integer (samples) bounds,
            sample bounds of ``2**53`` or more, and integers beyond the float range.
    """

    __slots__ = ("_a", "_b", "_cache", "_unit")

    def __init__(self, a: float = 0.0, b: float = math.inf, unit: str = "seconds") -> None:
        ta, tb = type(a), type(b)
        if unit == "samples":
            if ta is int and tb is int and 0 <= a <= b < _EXACT_INT:  # the common case
                _set(self, "_a", a)
                _set(self, "_b", b)
                _set(self, "_unit", "samples")
                return
        elif unit == "seconds" and (ta is float or ta is int) and (tb is float or tb is int):
            try:
                af, bf = float(a), float(b)
            except OverflowError:  # an int beyond the float range: the checks below name it
                af = bf = math.nan
            if 0.0 <= af <= bf and af != math.inf:  # False for NaN: the checks below name it
                _set(self, "_a", af)
                _set(self, "_b", bf)
                _set(self, "_unit", "seconds")
                return
        if unit != "seconds" and unit != "samples":
            raise SpecificationError(f"interval unit {unit!r}: use 'seconds' or 'samples'")
        af = _bound(a, b, a, "a")
        bf = _bound(a, b, b, "b")
        if not (0.0 <= af <= bf) or af == math.inf:  # also False for NaN
            if math.isnan(af) or math.isnan(bf) or not math.isfinite(af):
                raise SpecificationError(
                    f"interval [{a}, {b}]: a must be finite and neither bound may be NaN"
                )
            if af < 0.0:
                raise SpecificationError(f"interval [{a}, {b}]: a must be >= 0 (future-time STL)")
            raise SpecificationError(f"interval [{a}, {b}]: a must be <= b")
        if unit == "samples":
            if af != int(af) or (bf != math.inf and bf != int(bf)):
                raise SpecificationError(
                    f"interval [{a}, {b}] in samples: bounds must be whole numbers of samples "
                    "(or use unit='seconds')"
                )
            if af >= _EXACT_INT or (bf != math.inf and bf >= _EXACT_INT):
                # from 2**53 on, whole numbers are not all floats: the bound would not read
                # back from str() (printed as a float) nor through parse (numbers are floats)
                raise SpecificationError(
                    f"interval [{a}, {b}] in samples: bounds must be below 2**53 = {_EXACT_INT} "
                    "samples (use b=math.inf for an unbounded interval)"
                )
            a_v: float = int(af)
            b_v: float = int(bf) if bf != math.inf else math.inf
        else:
            a_v, b_v = af, bf
        _set(self, "_a", a_v)
        _set(self, "_b", b_v)
        _set(self, "_unit", unit)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Interval is immutable: cannot set {name!r}")

    def __setstate__(self, state: Any) -> None:
        _set_state(self, state)

    @property
    def a(self) -> float:
        """Start (in :attr:`unit`)."""
        return self._a

    @property
    def b(self) -> float:
        """End (in :attr:`unit`), possibly ``math.inf``."""
        return self._b

    @property
    def unit(self) -> str:
        """``"seconds"`` or ``"samples"``."""
        return self._unit

    @property
    def bounded(self) -> bool:
        """Whether ``b`` is finite."""
        return math.isfinite(self._b)

    def to_samples(self, dt: float | None) -> tuple[int, int | None]:
        """Sample bounds ``(a_k, b_k)``, ``b_k = None`` if unbounded: THE seconds -> samples rule.

        Each end maps to its nearest sample, ``floor(x / dt + 1/2)`` (so ``[10, 10]`` at
        ``dt = 0.033`` is sample 303, 9.999 s). An interval with no sample time inside it (e.g.
        ``[0.4, 0.45]`` at ``dt = 0.3``, between samples 1 and 2) reads ONE sample, the one
        nearest its midpoint, never the two samples around it: a point interval ``[c, c]`` is
        the nearest sample to ``c`` either way. An end whose sample index overflows a float
        (``b = 1e308`` s) reads as unbounded, past the end of every signal.

        Args:
            dt: sampling period [s] (unused for sample intervals).

        Raises:
            SpecificationError: if ``dt`` is missing or not positive for a seconds interval.
        """
        if self._unit == "samples":
            return int(self._a), (int(self._b) if self._b != math.inf else None)
        dtf = None if dt is None else real_number(dt, "dt")
        try:
            cache = self._cache
        except AttributeError:  # made on the first conversion (most intervals never convert)
            cache = {}
            _set(self, "_cache", cache)
        hit = cache.get(dtf)
        if hit is not None:
            return hit
        if dtf is None or not (dtf > 0.0 and math.isfinite(dtf)):
            raise SpecificationError(
                f"interval {self}: converting seconds to samples needs a sampling period dt > 0 "
                f"(got {dt!r})"
            )
        eps = 1e-9  # times within 1e-9 samples of a grid point are on it
        a_q = self._a / dtf
        b_q = self._b / dtf
        # An end whose sample index overflows a float (b = 1e308 s) reads like b = inf: past the
        # end of every signal; a start that far reads no sample.
        a_k = math.floor(a_q + 0.5 + eps) if a_q != math.inf else _FAR
        b_k = math.floor(b_q + 0.5 + eps) if b_q != math.inf else None
        if (
            b_k is not None
            and b_k > a_k
            and math.ceil(self._a / dtf - eps) > math.floor(self._b / dtf + eps)
        ):
            # Rounded apart (b_k = a_k + 1) although no sample time lies in [a, b]: read the
            # sample nearest the midpoint.
            a_k = b_k = math.floor((self._a + self._b) / (2.0 * dtf) + 0.5 + eps)
        out = (a_k, b_k)
        if len(cache) < 8:
            cache[dtf] = out
        return out

    def bounds(self, dt: float | None) -> tuple[float, float]:
        """``(a, b)`` in seconds if ``dt`` is ``None``, else in samples (``b`` may be inf).

        Raises:
            SpecificationError: a sample interval without ``dt``.
        """
        if dt is None:
            if self._unit == "samples":
                raise SpecificationError(
                    f"interval {self} is in samples: pass dt to express it in seconds"
                )
            return self._a, self._b
        a_k, b_k = self.to_samples(dt)
        return float(a_k), (math.inf if b_k is None else float(b_k))

    def _key(self) -> tuple[Any, ...]:
        return (self._a, self._b, self._unit)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Interval) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(("Interval", *self._key()))

    def __str__(self) -> str:
        suffix = " samples" if self._unit == "samples" else ""
        return f"[{_fmt(self._a)},{_fmt(self._b)}{suffix}]"

    def __repr__(self) -> str:
        return f"Interval({self._a!r}, {self._b!r}, unit={self._unit!r})"


def _interval(a: Any, b: Any, unit: str) -> Interval:
    if isinstance(a, Interval):
        if b is not None or unit != "seconds":
            raise SpecificationError(
                f"got an Interval {a} and also b={b!r}/unit={unit!r}: pass one or the other"
            )
        return a
    return Interval(a, math.inf if b is None else b, unit)


def _sample_bounds(a: Any, b: Any, unit: str) -> tuple[Interval | None, int | None, Any]:
    """A temporal node's interval fields: ``(iv, a_k, b_k)``, the sample bounds when the
    interval is whole samples (``b_k`` ``None`` if unbounded; then ``iv`` is ``None`` and the
    :class:`Interval` is made on first use of ``interval``), else ``(iv, None, None)``: the
    bounds depend on the signal's ``dt``. A formula of sample intervals is built and evaluated
    without an Interval object: the checks are the Interval's own fast path."""
    if unit == "samples" and type(a) is int and type(b) is int and 0 <= a <= b < _EXACT_INT:
        return None, a, b
    iv = _interval(a, b, unit)
    if iv._unit == "samples":
        a_k, b_k = iv.to_samples(None)
        return iv, a_k, b_k
    return iv, None, None


def _node_interval(node: Any, a_k: int, b_k: int | None) -> Interval:
    """``node._iv``, made from the sample bounds on first use (a node built from sample ints)."""
    try:
        return node._iv
    except AttributeError:
        iv = Interval(a_k, math.inf if b_k is None else b_k, "samples")
        _set(node, "_iv", iv)
        return iv


class _Context:
    """Samples a node is evaluated on: a slice ``[start, start + T')`` of a signal.

    ``k`` (the absolute sample indices) is built on first use: the built-in predicates do not
    read it.
    """

    __slots__ = ("_cols", "_k", "dt", "exo", "into", "start", "x")

    def __init__(
        self,
        x: np.ndarray,
        start: int,
        exo: Mapping[str, np.ndarray],
        dt: float,
        columns: bool = False,
    ):
        self.x = x
        self.start = start
        self.exo = exo
        self.dt = dt
        self._k: np.ndarray | None = None
        # window nodes may have their operands write into kept arrays (Formula._into): only on
        # signals the kept doubling plans and suffix input serve (set once, read per node)
        self.into = sliding._FILTER_MAX < x.shape[0] <= sliding._PLAN_MAX
        # False: read columns of x as they are; None: make the contiguous copy on first use
        # (a context kept on its Signal, see Formula.robustness_trace)
        self._cols: np.ndarray | bool | None = None if columns else False

    def columns(self) -> np.ndarray | None:
        """``(n, T')`` contiguous copy of ``x`` (made on first use) if this context keeps one,
        else ``None``. A contiguous column is read about twice as fast as a strided one."""
        cols = self._cols
        if cols is None:
            cols = self._cols = np.ascontiguousarray(self.x.T)
            cols.setflags(write=False)
        return cols if cols is not False else None

    @property
    def k(self) -> np.ndarray:
        """``(T',)`` int sample indices ``start .. start + T' - 1``."""
        if self._k is None:
            self._k = np.arange(self.start, self.start + self.x.shape[0])
        return self._k


def _check_signal(signal: Any) -> None:
    if not isinstance(signal, Signal):
        raise SignalError(
            f"expected a stl_cbf.Signal, got {type(signal).__name__}; wrap the samples as "
            "Signal(values, dt)"
        )


class _Ref(NamedTuple):
    """A reference to an earlier node of a flattened formula (see :func:`_flatten`)."""

    index: int


_SLOT_NAMES: dict[type, tuple[str, ...]] = {}


def _slot_names(cls: type) -> tuple[str, ...]:
    names = _SLOT_NAMES.get(cls)
    if names is None:
        names = tuple(
            n
            for c in reversed(cls.__mro__)
            for n in c.__dict__.get("__slots__", ())
            if n not in ("__dict__", "__weakref__")
        )
        _SLOT_NAMES[cls] = names
    return names


def _flatten(root: Formula) -> list[tuple[type, dict[str, Any]]]:
    """``root``'s operator nodes in post order, each ``(class, fields)`` with every operator
    child (a field, or an entry of a tuple field) replaced by the :class:`_Ref` of its earlier
    position; predicates stay as they are. Iterative (an explicit stack), so it serves any
    depth; a subformula shared by several parents appears once and is rebuilt shared."""
    index: dict[int, int] = {}
    out: list[tuple[type, dict[str, Any]]] = []
    stack: list[tuple[Formula, bool]] = [(root, False)]

    def ref(v: Any) -> Any:
        if isinstance(v, Formula) and v.children:
            return _Ref(index[id(v)])
        if type(v) is tuple:
            return tuple(ref(e) for e in v)
        return v

    while stack:
        node, expanded = stack.pop()
        if id(node) in index:
            continue
        if not expanded:
            stack.append((node, True))
            stack.extend((c, False) for c in node.children if c.children and id(c) not in index)
            continue
        fields = {}
        for name in _slot_names(type(node)):
            value = getattr(node, name, _Ref)  # _Ref: a slot never set (a cache made on use)
            if value is not _Ref:
                fields[name] = ref(value)
        # a user's subclass without __slots__ keeps its own fields in the instance dict
        for name, value in getattr(node, "__dict__", {}).items():
            fields[name] = ref(value)
        index[id(node)] = len(out)
        out.append((type(node), fields))
    return out


def _rebuild(nodes: list[tuple[type, dict[str, Any]]]) -> Formula:
    """The formula :func:`_flatten` listed (pickle's and copy's constructor of operator nodes)."""
    built: list[Formula] = []

    def deref(v: Any) -> Any:
        if type(v) is _Ref:
            return built[v.index]
        if type(v) is tuple:
            return tuple(deref(e) for e in v)
        return v

    for cls, fields in nodes:
        node = object.__new__(cls)
        _set_state(node, {name: deref(v) for name, v in fields.items()})
        built.append(node)
    return built[-1]


class Formula:
    """Base class of every STL node; nodes are immutable and compare structurally.

    Subclasses implement ``_eval``, ``_constant``, ``_window`` and ``__str__``; everything else
    (robustness at a time, traces, satisfaction, horizon, Lipschitz bound, ``&``/``|``/``~``)
    is written once here.
    """

    __slots__ = ("_windows",)  # dt -> (lo, hi), filled on first use (see _reads)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        # a node's __str__ recurses into its children's: past Python's recursion limit it
        # raises FormulaDepthError naming the depth (stl_cbf._depth), not RecursionError
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("__str__")
        if own is not None and not getattr(own, "_depth_guarded", False):
            cls.__str__ = guard_recursion(own, "str()")  # type: ignore[method-assign]

    # -- composition sugar -------------------------------------------------------------------
    def __and__(self, other: Formula) -> Formula:
        if not isinstance(other, Formula):
            return NotImplemented
        return And(self, other)

    def __or__(self, other: Formula) -> Formula:
        if not isinstance(other, Formula):
            return NotImplemented
        return Or(self, other)

    def __invert__(self) -> Formula:
        return Not(self)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable: cannot set {name!r}")

    def __setstate__(self, state: Any) -> None:
        _set_state(self, state)

    def __reduce_ex__(self, protocol: Any) -> Any:
        # pickle and copy recurse once per object they meet: an operator node is sent as the
        # flat post-order list of its subtree (_flatten), so any depth pickles and deep-copies;
        # a predicate (no children) pickles as before
        if not self.children:
            return super().__reduce_ex__(protocol)
        return _rebuild, (_flatten(self),)

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._key()))

    # past Python's recursion limit: FormulaDepthError naming the depth (stl_cbf._depth)
    __eq__ = guard_recursion(__eq__, "==")  # type: ignore[assignment]
    __hash__ = guard_recursion(__hash__, "hash()")  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self}>"

    # -- structure ---------------------------------------------------------------------------
    @property
    def children(self) -> tuple[Formula, ...]:
        """Direct subformulas (empty for predicates)."""
        return ()

    def _key(self) -> tuple[Any, ...]:
        raise NotImplementedError

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        """``(T',)`` fresh (caller-owned) trace on ``ctx``; +-1 values if ``boolean``."""
        raise NotImplementedError

    def _into(self, ctx: _Context, dst: np.ndarray) -> bool:
        """Write the (non-boolean) trace on ``ctx`` into ``dst`` (``(T',)``) and return True, if
        this node can without a work array of its own; else False, ``dst`` untouched. A window
        node then reads its operand from its kept work array with no copy
        (``sliding.doubling_plan``)."""
        return False

    def _constant(self, Q: np.ndarray | None) -> float:
        raise NotImplementedError

    def _window(self, dt: float | None) -> tuple[float, float]:
        raise NotImplementedError

    def _reads(self, dt: float | None) -> tuple[float, float]:
        """``_window(dt)``, kept per ``dt``: ``robustness(s, t)`` needs it at every call."""
        try:
            memo = self._windows
        except AttributeError:
            memo = {}
            object.__setattr__(self, "_windows", memo)
        hit = memo.get(dt)
        if hit is None:
            hit = self._window(dt)
            if len(memo) < 8:
                memo[dt] = hit
        return hit

    # -- horizon -----------------------------------------------------------------------------
    @property
    def horizon(self) -> float:
        """Seconds after ``t`` that ``rho(s, t)`` reads in continuous time (``inf`` if unbounded).

        On a sample grid use :meth:`horizon_samples`: each interval is converted to samples on
        its own, so the sampled horizon is the sum of the rounded intervals, which can differ
        from ``horizon / dt`` rounded (``G[.4,.4] F[.4,.4]`` at ``dt = 0.3``: 2 samples, while
        0.8 s is nearest to 3).

        Raises:
            SpecificationError: if some interval is in samples (use :meth:`horizon_samples`).
        """
        try:
            return self._reads(None)[1]
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "horizon", err) from None

    def horizon_samples(self, dt: float) -> int | float:
        """Samples after ``t`` that ``rho(s, t)`` reads at sampling period ``dt`` (or inf): exact.

        A signal of ``horizon_samples(dt) + 1`` samples holds every window at ``t = 0``.
        """
        dtf = real_number(dt, "dt")
        try:
            h = self._reads(dtf)[1]
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "horizon_samples", err) from None
        return int(h) if math.isfinite(h) else math.inf

    def horizon_fits(self, signal: Signal, t: int = 0) -> bool:
        """Whether ``signal`` extends to ``t + horizon``, i.e. no window is truncated at ``t``.

        Always ``False`` for an unbounded formula.
        """
        h = self.horizon_samples(signal.dt)
        return math.isfinite(h) and t + int(h) <= len(signal) - 1

    # -- evaluation --------------------------------------------------------------------------
    def _run(self, signal: Signal, start: int, stop: int, boolean: bool) -> np.ndarray:
        _check_signal(signal)
        x = signal._values
        exo = signal._exogenous
        if start != 0 or stop != x.shape[0]:
            x = x[start:stop]
            exo = {name: arr[start:stop] for name, arr in exo.items()}
        return self._eval(_Context(x, start, exo, signal._dt), boolean)

    def _slice(self, signal: Signal, t: Any) -> tuple[int, int]:
        _check_signal(signal)
        T = len(signal)
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, np.integer)):
            raise SignalError(f"t = {t!r}: expected an integer sample index in [0, {T - 1}]")
        if not 0 <= int(t) < T:
            raise SignalError(f"t = {t}: sample index outside the signal [0, {T - 1}]")
        h = self.horizon_samples(signal.dt)
        stop = T if not math.isfinite(h) else min(T, int(t) + int(h) + 1)
        return int(t), stop

    def robustness_trace(self, signal: Signal) -> np.ndarray:
        """Robustness at every sample, ``rho(s, t)`` for ``t = 0 .. T-1``, in O(T).

        Args:
            signal: the signal.

        Returns:
            ``(T,)`` float array (``+-inf`` where every window was cut, see module docstring).
        """
        if type(signal) is not Signal:
            _check_signal(signal)
        ctx = signal._ctx  # the whole-signal context, kept on the Signal (it is read only)
        if ctx is None:
            ctx = _Context(signal._values, 0, signal._exogenous, signal._dt, columns=True)
            object.__setattr__(signal, "_ctx", ctx)
        try:
            return self._eval(ctx, False)
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "robustness_trace", err) from None

    def robustness(self, signal: Signal, t: int = 0) -> float:
        """Robustness ``rho(s, t)`` at sample index ``t``; equals ``robustness_trace(s)[t]``.

        Only the samples ``t .. t + horizon`` are evaluated.

        Args:
            signal: the signal.
            t: sample index, ``0 <= t < T``.
        """
        try:
            start, stop = self._slice(signal, t)
            return float(self._run(signal, start, stop, boolean=False)[0])
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "robustness", err) from None

    def robustness_gradient(self, signal: Signal, t: int = 0) -> tuple[float, np.ndarray]:
        """``rho(s, t)`` and its (sub)gradient w.r.t. the samples, ``(T, n)`` like the signal.

        The active predicate's gradient at the active sample (see :mod:`stl_cbf.gradient`).
        """
        from stl_cbf.gradient import robustness_gradient  # local: gradient imports this module

        return robustness_gradient(self, signal, t)

    def satisfaction_trace(self, signal: Signal) -> np.ndarray:
        """Boolean semantics at every sample, ``(T,)`` bool array (see module docstring)."""
        try:
            return self._run(signal, 0, len(signal), boolean=True) > 0.0
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "satisfaction_trace", err) from None

    def satisfies(self, signal: Signal, t: int = 0) -> bool:
        """Boolean semantics ``(s, t) |= phi``; ``rho > 0`` implies True, ``rho < 0`` False."""
        try:
            start, stop = self._slice(signal, t)
            return bool(self._run(signal, start, stop, boolean=True)[0] > 0.0)
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "satisfies", err) from None

    # -- Lipschitz bookkeeping (Theorem 2) ---------------------------------------------------
    def lipschitz_bound(self, Q: Any = None, dt: float | None = None) -> LipschitzBound:
        """Constant ``L`` and window ``[a, b]`` with ``|rho(s,0) - rho(z,0)| <= L ||s-z||_[a,b]``.

        The recursion of Lemmas 1-3 (thm:stl_lipz), see :mod:`stl_cbf.lipschitz`; the norm is
        ``||v||_Q = sqrt(v^T Q v)`` at each time, ``max`` over the window (def:signal_norm).

        Args:
            Q: state weighting: ``None`` (identity), ``(n,)`` diagonal or ``(n, n)`` PSD.
            dt: if given, the window is computed on the sample grid (each interval converted
                by :meth:`Interval.to_samples`), reported in samples and in seconds as multiples
                of ``dt``; needed when some interval is in samples. Without it the window is the
                continuous-time one; the bound still knows the formula, so
                ``signal_norm(s - z, dt, bound)`` covers exactly the samples read at any ``dt``
                (:meth:`LipschitzBound.samples`).

        Returns:
            :class:`~stl_cbf.lipschitz.LipschitzBound`.
        """
        Qm = as_weighting(Q)
        dtf = None if dt is None else real_number(dt, "dt")
        try:
            constant = float(self._constant(Qm))
            lo, hi = self._reads(dtf)
        except (RecursionError, FormulaDepthError) as err:
            raise too_deep(self, "lipschitz_bound", err) from None
        if dtf is None:
            return LipschitzBound(constant, (float(lo), float(hi)), formula=self)
        samples = (int(lo), int(hi) if math.isfinite(hi) else math.inf)
        window = (lo * dtf, hi * dtf if math.isfinite(hi) else hi)
        return LipschitzBound(constant, window, samples, dtf, formula=self)


def _operand(phi: Formula) -> str:
    """String of an operand of ``&``, ``|``, ``~``, ``U``: parenthesized if it could mis-parse."""
    s = str(phi)
    if isinstance(phi, (And, Or, Until)) or (not phi.children and any(c.isspace() for c in s)):
        return f"({s})"
    return s


class Not(Formula):
    """Negation, ``rho(~phi, t) = -rho(phi, t)`` (Lemma 2 with the paper's sign typo fixed)."""

    __slots__ = ("_child",)

    def __init__(self, child: Formula) -> None:
        if not isinstance(child, Formula):
            raise SpecificationError(f"Not expects a Formula, got {type(child).__name__}")
        _NOT_CHILD(self, child)

    @property
    def child(self) -> Formula:
        """The negated formula."""
        return self._child

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self._child,)

    def _key(self) -> tuple[Any, ...]:
        return (self._child,)

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        r = self._child._eval(ctx, boolean)
        return np.negative(r, out=r)

    def _into(self, ctx: _Context, dst: np.ndarray) -> bool:
        child = self._child
        if child._into(ctx, dst):
            np.negative(dst, out=dst)
        else:
            np.negative(child._eval(ctx, False), out=dst)
        return True

    def _constant(self, Q: np.ndarray | None) -> float:
        return self._child._constant(Q)

    def _window(self, dt: float | None) -> tuple[float, float]:
        return self._child._window(dt)

    def __str__(self) -> str:
        return f"~{_operand(self._child)}"


class _NAry(Formula):
    __slots__ = ("_children",)
    _symbol = ""
    _ufunc: Any = None

    def __init__(self, *children: Formula) -> None:
        if len(children) == 2:
            # the commonest case, two operands that are not of this class (nothing to
            # flatten): the argument tuple itself, set by the slot descriptor
            c0, c1 = children
            cls = type(self)
            if (
                type(c0) is not cls
                and type(c1) is not cls
                and isinstance(c0, Formula)
                and isinstance(c1, Formula)
            ):
                _NARY_CHILDREN(self, children)
                return
        if len(children) == 1 and isinstance(children[0], (list, tuple)):
            children = tuple(children[0])
        cls = type(self)
        flat: list[Formula] = []
        for c in children:
            if type(c) is cls:
                flat.extend(c._children)
            elif isinstance(c, Formula):
                flat.append(c)
            else:
                raise SpecificationError(f"{cls.__name__} expects Formulas, got {type(c).__name__}")
        if len(flat) < 2:
            raise SpecificationError(
                f"{type(self).__name__} needs at least two operands, got {len(flat)}"
            )
        object.__setattr__(self, "_children", tuple(flat))

    @property
    def children(self) -> tuple[Formula, ...]:
        return self._children

    def _key(self) -> tuple[Any, ...]:
        return self._children

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        out = self._children[0]._eval(ctx, boolean)
        for c in self._children[1:]:
            self._ufunc(out, c._eval(ctx, boolean), out=out)
        return out

    def _into(self, ctx: _Context, dst: np.ndarray) -> bool:
        # _eval's operations in _eval's order, the last one writing into dst
        children = self._children
        out = children[0]._eval(ctx, False)
        for c in children[1:-1]:
            self._ufunc(out, c._eval(ctx, False), out=out)
        self._ufunc(out, children[-1]._eval(ctx, False), out=dst)
        return True

    def _constant(self, Q: np.ndarray | None) -> float:
        return max(c._constant(Q) for c in self._children)

    def _window(self, dt: float | None) -> tuple[float, float]:
        ws = [c._window(dt) for c in self._children]
        return min(w[0] for w in ws), max(w[1] for w in ws)

    def __str__(self) -> str:
        return f" {self._symbol} ".join(_operand(c) for c in self._children)


_NARY_CHILDREN = _NAry.__dict__["_children"].__set__
_NOT_CHILD = Not.__dict__["_child"].__set__


class And(_NAry):
    """Conjunction, ``rho = min_i rho_i`` (n-ary; nested Ands are flattened)."""

    __slots__ = ()
    _symbol = "&"
    _ufunc = np.minimum


class Or(_NAry):
    """Disjunction, ``rho = max_i rho_i`` (n-ary; nested Ors are flattened)."""

    __slots__ = ()
    _symbol = "|"
    _ufunc = np.maximum


class _Temporal(Formula):
    """Shared body of ``G`` and ``F``: a sliding ``_kernel`` (min or max) over ``[t+a, t+b]``.

    Fields: ``_t = (child, a_k, b_k)``, the sample bounds (``b_k`` ``None`` if unbounded) or
    ``(child, None, None)`` for an interval in seconds (then ``_iv`` holds it): one tuple, set
    once, because every field set past the frozen ``__setattr__`` is a call.
    """

    __slots__ = ("_iv", "_t")
    _symbol = ""
    _kernel: Any = None

    def __init__(self, child: Formula, a: Any = 0.0, b: Any = None, unit: str = "seconds") -> None:
        if (
            unit == "samples"
            and type(a) is int
            and type(b) is int
            and 0 <= a <= b < _EXACT_INT
            and isinstance(child, Formula)
        ):
            # _sample_bounds's fast path, inlined (hot: one per node)
            _T_T(self, (child, a, b))
            return
        if not isinstance(child, Formula):
            raise SpecificationError(
                f"{type(self).__name__} expects a Formula, got {type(child).__name__}"
            )
        iv, a_k, b_k = _sample_bounds(a, b, unit)
        if iv is not None:
            _T_IV(self, iv)
        _T_T(self, (child, a_k, b_k))

    @property
    def child(self) -> Formula:
        """The operand."""
        return self._t[0]

    @property
    def interval(self) -> Interval:
        """The time interval."""
        t = self._t
        return _node_interval(self, t[1], t[2])

    @property
    def children(self) -> tuple[Formula, ...]:
        return (self._t[0],)

    def _key(self) -> tuple[Any, ...]:
        return (self._t[0], self.interval)

    def _constant(self, Q: np.ndarray | None) -> float:
        return self._t[0]._constant(Q)

    def _window(self, dt: float | None) -> tuple[float, float]:
        a, b = self.interval.bounds(dt)
        lo, hi = self._t[0]._window(dt)
        return a + lo, b + hi

    def __str__(self) -> str:
        return f"{self._symbol}{self.interval}({self._t[0]})"

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        child, a, b = self._t
        if a is None:
            a, b = self._iv.to_samples(ctx.dt)
        if b == 0:  # [0, 0]: rho(t) = rho_phi(t), the child's trace itself (it is fresh)
            return child._eval(ctx, boolean)
        if ctx.into and a == 0 and not boolean:
            # _WINDOW's plan and suffix-scan paths with the child's trace written straight into
            # their kept input array (see Formula._into): the same operations, no copy and no
            # array of the child's own (ctx.into: the signal's length is in their range; shorter
            # signals take the compiled filter, chosen from the samples)
            T = ctx.x.shape[0]
            if b is None or b >= T - 1:  # every window reaches the end: one suffix scan
                buf = _SUFFIX_INPUT(T)
                if buf is not None and child._into(ctx, buf):
                    out = np.empty(T)
                    self._op.accumulate(buf[::-1], out=out[::-1])
                    return out
            elif 2 * b < T:  # w = b + 1 <= T / 2: maybe the doubling plan's range
                plan = _DOUBLING_PLAN(T, b + 1, self._op, self._neutral)
                if plan is not None and child._into(ctx, plan[0]):
                    op = self._op
                    for x, y, z in plan[1]:
                        op(x, y, out=z)
                    out = np.empty(T)
                    op(plan[2][0], plan[2][1], out=out)
                    return out
        # the child's trace is a fresh float array: the kernel without its input conversion,
        # writing over it
        return _WINDOW(child._eval(ctx, boolean), a, b, self._op, self._neutral, True)

    def _into(self, ctx: _Context, dst: np.ndarray) -> bool:
        child, a, b = self._t
        if a is None:
            a, b = self._iv.to_samples(ctx.dt)
        if a != 0 or b is None or b == 0 or 2 * b >= len(ctx.x):
            return False
        plan = _DOUBLING_PLAN(ctx.x.shape[0], b + 1, self._op, self._neutral)
        if plan is None:
            return False
        op = self._op
        head, passes, last = plan
        if not child._into(ctx, head):
            head[...] = child._eval(ctx, False)
        for x, y, z in passes:
            op(x, y, out=z)
        op(last[0], last[1], out=dst)  # dst may be a view of this plan's arrays: numpy
        # buffers an overlapping input, so the values are the same
        return True


_WINDOW = sliding._window
_DOUBLING_PLAN = sliding.doubling_plan
_SUFFIX_INPUT = sliding.suffix_input
_T_T = _Temporal.__dict__["_t"].__set__
_T_IV = _Temporal.__dict__["_iv"].__set__


class Always(_Temporal):
    """``G[a,b] phi``: ``rho(t) = min_{t' in [t+a, t+b]} rho_phi(t')`` (``+inf`` if cut away).

    Args:
        child: the operand.
        a: start (or an :class:`Interval`), ``>= 0``.
        b: end, ``>= a``; ``None``/``inf`` for unbounded.
        unit: ``"seconds"`` or ``"samples"``.
    """

    __slots__ = ()
    _symbol = "G"
    _kernel = staticmethod(sliding.window_min)
    _op = np.minimum
    _neutral = math.inf


class Eventually(_Temporal):
    """``F[a,b] phi``: ``rho(t) = max_{t' in [t+a, t+b]} rho_phi(t')`` (``-inf`` if cut away).

    Args:
        child: the operand.
        a: start (or an :class:`Interval`), ``>= 0``.
        b: end, ``>= a``; ``None``/``inf`` for unbounded.
        unit: ``"seconds"`` or ``"samples"``.
    """

    __slots__ = ()
    _symbol = "F"
    _kernel = staticmethod(sliding.window_max)
    _op = np.maximum
    _neutral = -math.inf


class Until(Formula):
    """``phi U[a,b] psi``, inclusive Donzé–Maler form of Lemma 3 (lem:until_conjunction).

    ``rho(t) = max_{t' in [t+a, t+b]} min(rho_psi(t'), min_{t'' in [t, t']} rho_phi(t''))``;
    ``-inf`` when no ``t'`` is left in the signal. (rtamt requires ``phi`` on ``[t, t')``, stlpy
    on ``[t+a, t')``; see docs/stl.md.)

    Args:
        left: ``phi``, must hold from ``t`` up to and including ``t'``.
        right: ``psi``, must hold at ``t'``.
        a: start (or an :class:`Interval`), ``>= 0``.
        b: end, ``>= a``; ``None``/``inf`` for unbounded.
        unit: ``"seconds"`` or ``"samples"``.
    """

    __slots__ = ("_iv", "_u")  # _u = (left, right, a_k, b_k), as _Temporal's _t

    def __init__(
        self, left: Formula, right: Formula, a: Any = 0.0, b: Any = None, unit: str = "seconds"
    ) -> None:
        if not (isinstance(left, Formula) and isinstance(right, Formula)):
            side, f = ("left", left) if not isinstance(left, Formula) else ("right", right)
            raise SpecificationError(f"Until {side} operand: expected a Formula, got {f!r}")
        if unit == "samples" and type(a) is int and type(b) is int and 0 <= a <= b < _EXACT_INT:
            _U_U(self, (left, right, a, b))
            return
        iv, a_k, b_k = _sample_bounds(a, b, unit)
        if iv is not None:
            _U_IV(self, iv)
        _U_U(self, (left, right, a_k, b_k))

    @property
    def left(self) -> Formula:
        """``phi``."""
        return self._u[0]

    @property
    def right(self) -> Formula:
        """``psi``."""
        return self._u[1]

    @property
    def interval(self) -> Interval:
        """The time interval."""
        u = self._u
        return _node_interval(self, u[2], u[3])

    @property
    def children(self) -> tuple[Formula, ...]:
        return self._u[:2]

    def _key(self) -> tuple[Any, ...]:
        return (*self._u[:2], self.interval)

    def _eval(self, ctx: _Context, boolean: bool) -> np.ndarray:
        left, right, a, b = self._u
        if a is None:
            a, b = self._iv.to_samples(ctx.dt)
        return sliding.until(left._eval(ctx, boolean), right._eval(ctx, boolean), a, b)

    def _constant(self, Q: np.ndarray | None) -> float:
        return max(self._u[0]._constant(Q), self._u[1]._constant(Q))

    def _window(self, dt: float | None) -> tuple[float, float]:
        a, b = self.interval.bounds(dt)
        lo1, hi1 = self._u[0]._window(dt)
        lo2, hi2 = self._u[1]._window(dt)
        return min(lo1, a + lo2), b + max(hi1, hi2)

    def __str__(self) -> str:
        return f"{_operand(self._u[0])} U{self.interval} {_operand(self._u[1])}"


_U_U = Until.__dict__["_u"].__set__
_U_IV = Until.__dict__["_iv"].__set__
