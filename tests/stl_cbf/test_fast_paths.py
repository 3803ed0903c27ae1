"""Every evaluation and construction shortcut against the plain path, to the bit.

The shortcuts (see docs/stl.md, "Evaluation cost"): scipy's compiled sliding min/max on signals
up to ``sliding._FILTER_MAX`` samples, one
suffix scan for windows that reach the end of the signal, kernels writing over their operand's
trace, kept arrays and views up to ``sliding._PLAN_MAX``, the
whole-signal context kept on a Signal with its contiguous columns, LinearPredicate's one-column
evaluation, the loop-free construction of planar predicates and sample intervals, and the
parser's one-call scan. The plain path is the same formula with those switched off: the
kernels' size limits set to 0 and the context of ``Formula._run`` (strided columns, made per
call). Traces are compared with ``tobytes()``, so the signs of zeros and the infinities count.
"""

from __future__ import annotations

import copy
import importlib
import math
import pickle

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    Always,
    And,
    Eventually,
    Interval,
    LinearPredicate,
    Not,
    Or,
    Signal,
    Until,
    parse,
    sliding,
)
from tests.stl_cbf._formulas import PREDICATES, formulas

INF = math.inf
parse_module = importlib.import_module("stl_cbf.parse")  # (stl_cbf.parse is the function)


def _plain(fn):
    """``fn()`` with the kernels' shortcuts off (compiled filter and kept plans)."""
    kept = sliding._FILTER_MAX, sliding._PLAN_MAX
    sliding._FILTER_MAX = sliding._PLAN_MAX = 0
    try:
        return fn()
    finally:
        sliding._FILTER_MAX, sliding._PLAN_MAX = kept


def _forward_reference(r: np.ndarray, a: int, b: int | None, op: np.ufunc) -> np.ndarray:
    """The window by ``sliding._forward`` alone (doubling or three scans), truncated windows
    neutral: the plain algorithm with none of ``_window``'s dispatch."""
    T = r.shape[0]
    neutral = INF if op is np.minimum else -INF
    out = np.full(T, neutral)
    if a < T:
        w = T - a if b is None else min(b - a + 1, T - a)
        sliding._forward(r[a:].copy(), w, op, out[: T - a])
    return out


def test_compiled_filter_is_available_and_checked() -> None:
    # scipy is a dependency of the project (and on the Robotarium server): the shortcut must be
    # on here, or every comparison below would compare the numpy passes with themselves.
    assert sliding._compiled_filter() is not None
    r = np.array([2.0, 8.0, 0.5, 4.0, 1.0, 9.0, 9.0, 3.0])
    # G[0,2] by hand: min of r[t .. t+2], truncated at the end
    np.testing.assert_array_equal(
        sliding.window_min(r, 0, 2), [0.5, 0.5, 0.5, 1.0, 1.0, 3.0, 3.0, 3.0]
    )
    # F[1,3] by hand: max of r[t+1 .. t+3]; -inf where the window is cut away
    np.testing.assert_array_equal(
        sliding.window_max(r, 1, 3), [8.0, 4.0, 9.0, 9.0, 9.0, 9.0, 3.0, -INF]
    )


@settings(max_examples=160)
@given(
    st.integers(1, 1100),
    st.integers(0, 40),
    st.one_of(st.none(), st.integers(0, 700)),
    st.integers(0, 2**32 - 1),
    st.booleans(),
)
def test_window_kernels_equal_the_plain_passes_to_the_bit(
    T: int, a: int, w: int | None, seed: int, with_zeros: bool
) -> None:
    rng = np.random.default_rng(seed)
    if with_zeros:  # ties between +0 and -0 are where algorithms could pick differently
        values = np.array([-INF, INF, -0.0, 0.0, 1.0, -1.0, 2.5])
        r = rng.choice(values, size=T)
    else:
        r = rng.normal(size=T)
        r[rng.random(T) < 0.05] = INF
        r[rng.random(T) < 0.05] = -INF
        r = np.round(r, 1) + 0.05  # ties between equal values, no zeros
    b = None if w is None else a + w
    for kernel in (sliding.window_min, sliding.window_max):
        fast = kernel(r, a, b)
        again = kernel(r, a, b)
        plain = _plain(lambda kernel=kernel: kernel(r, a, b))
        assert fast.tobytes() == plain.tobytes()
        assert again.tobytes() == plain.tobytes()
    for op, neutral in ((np.minimum, INF), (np.maximum, -INF)):
        # written over its input (a formula node's operand trace), against _forward alone
        reference = _forward_reference(r, a, b, op)
        work = r.copy()
        fresh = sliding._window(work, a, b, op, neutral, True)
        assert fresh.tobytes() == reference.tobytes()
        assert sliding._window(r, a, b, op, neutral).tobytes() == reference.tobytes()


def test_window_kernels_on_signed_zeros_equal_the_plain_passes() -> None:
    # Many short cases where +0 and -0 meet in a window: a compiled filter picking the other
    # zero than the numpy passes shows here (about 7% of these cases without the guard).
    rng = np.random.default_rng(20261222)
    values = np.array([-INF, INF, -0.0, 0.0, 1.0, -1.0, 2.5])
    for _ in range(400):
        T = int(rng.integers(4, 120))
        r = rng.choice(values, size=T)
        a = int(rng.integers(0, 3))
        b = a + int(rng.integers(2, T))
        for kernel in (sliding.window_min, sliding.window_max):
            fast = kernel(r, a, b)
            plain = _plain(lambda kernel=kernel, r=r, a=a, b=b: kernel(r, a, b))
            assert fast.tobytes() == plain.tobytes()


def _signal(seed: int, T: int, zeros: bool) -> Signal:
    rng = np.random.default_rng(seed)
    values = rng.normal(size=(T, 2))
    if zeros:  # exact zeros of the predicates p (x = 0.1) and of some linear terms
        values[rng.random(T) < 0.2, 0] = 0.1
        values[rng.random(T) < 0.1] = 0.0
    return Signal(values, dt=0.1)


@settings(max_examples=150, deadline=None)
@given(formulas(max_end=3.0), st.integers(1, 400), st.integers(0, 2**32 - 1), st.booleans())
def test_formula_traces_equal_the_plain_path_to_the_bit(
    phi, T: int, seed: int, zeros: bool
) -> None:
    sig = _signal(seed, T, zeros)
    fast = phi.robustness_trace(sig)  # makes the kept context and columns
    again = phi.robustness_trace(sig)  # reuses them
    plain = _plain(lambda: phi._run(sig, 0, T, boolean=False))  # per-call context, strided
    assert fast.tobytes() == plain.tobytes()
    assert again.tobytes() == plain.tobytes()
    assert phi.robustness(sig, 0) == plain[0]


def test_kept_context_is_not_pickled_and_is_remade() -> None:
    sig = _signal(3, 50, zeros=False)
    phi = Always(LinearPredicate([1.0, 0.0], 0.1), 0, 7, unit="samples")
    ref = phi.robustness_trace(sig)
    assert sig._ctx is not None
    for clone in (pickle.loads(pickle.dumps(sig)), copy.copy(sig), copy.deepcopy(sig)):
        assert clone._ctx is None or clone._ctx is sig._ctx  # copy.copy may share it
        np.testing.assert_array_equal(clone.values, sig.values)
        assert phi.robustness_trace(clone).tobytes() == ref.tobytes()
    assert "_ctx" not in sig.__getstate__()


def _fresh_and_general(coefs: list[float], b: float, lo: int, hi: int):
    """The same formula by the loop-free construction and by the general checks."""
    fast = Eventually(Always(LinearPredicate(coefs, b), lo, hi, unit="samples"), 0, 2, "samples")
    general = Eventually(
        Always(
            LinearPredicate(np.array(coefs), np.float64(b)),
            Interval(float(lo), float(hi), unit="samples"),
        ),
        Interval(0, 2, unit="samples"),
    )
    return fast, general


@settings(max_examples=80)
@given(
    st.sampled_from([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [0.3, -0.8], [0.0, 0.0]]),
    st.floats(-2.0, 2.0),
    st.integers(0, 5),
    st.integers(0, 5),
    st.integers(0, 2**32 - 1),
)
def test_fast_construction_equals_the_general_one(
    coefs: list[float], b: float, lo: int, w: int, seed: int
) -> None:
    fast, general = _fresh_and_general(coefs, b, lo, lo + w)
    assert fast == general and hash(fast) == hash(general) and str(fast) == str(general)
    p_fast, p_general = fast.child.child, general.child.child
    assert p_fast._unit_column() == p_general._unit_column()
    assert fast.child.interval == general.child.interval
    sig = _signal(seed, 60, zeros=True)
    assert fast.robustness_trace(sig).tobytes() == general.robustness_trace(sig).tobytes()
    assert fast.lipschitz_bound(dt=0.1).constant == general.lipschitz_bound(dt=0.1).constant


def test_packed_fields_survive_names_renaming_and_pickle() -> None:
    # The loop-free constructions keep each node's fields in one tuple: the names (given,
    # default, renamed), the sample bounds and the operands read back as the general path's,
    # and pickle / copy round trips give equal nodes with the same trace.
    named = LinearPredicate([1.0, 0.0], 0.1, name="x_gt")
    general = LinearPredicate(np.array([1.0, 0.0]), 0.1, name="x_gt")
    assert named == general and named.name == general.name == "x_gt"
    default = LinearPredicate([0.0, -1.0], -1.0)
    # -x1 - (-1) >= 0 is x1 <= 1
    assert default.name == LinearPredicate((0.0, -1.0), -1).name == "x1 <= 1"
    renamed = default.renamed("y_lt1")
    assert (renamed.name, default.name) == ("y_lt1", "x1 <= 1")
    assert renamed.a.tolist() == [0.0, -1.0] and renamed.b == -1.0 and renamed.dims is None
    left, right = named, LinearPredicate([0.0, 1.0], 0.5)
    until = Until(left, right, 2, 8, unit="samples")
    assert until == Until(left, right, Interval(2, 8, unit="samples"))
    assert (until.left, until.right, until.children) == (left, right, (left, right))
    unbounded = Always(named, Interval(3, INF, unit="samples"))
    assert unbounded.interval == Interval(3, INF, unit="samples")
    seconds = Eventually(named, 0.2, 0.5)
    assert seconds.interval == Interval(0.2, 0.5)
    sig = _signal(11, 40, zeros=True)
    for phi in (named, renamed, until, unbounded, seconds, Always(until, 0, 3, "samples")):
        ref = phi.robustness_trace(sig)
        for clone in (pickle.loads(pickle.dumps(phi)), copy.copy(phi), copy.deepcopy(phi)):
            assert clone == phi and str(clone) == str(phi)
            assert clone.robustness_trace(sig).tobytes() == ref.tobytes()


def test_two_operand_and_or_equal_the_general_construction() -> None:
    # And(p, q) / Or(p, q) with operands of another class take the two-operand shortcut; the
    # list form And([p, q]) takes the general loop: same children, equal, same hash and str,
    # and nested operands of the same class are still flattened.
    p = LinearPredicate([1.0, 0.0], 0.1)
    q = Always(LinearPredicate([0.0, -1.0], -1.0), 0, 3, unit="samples")
    r = LinearPredicate([0.3, -0.8], 0.2)
    sig = _signal(7, 50, zeros=True)
    for cls in (And, Or):
        fast, general = cls(p, q), cls([p, q])
        assert fast.children == general.children == (p, q)
        assert fast == general and hash(fast) == hash(general) and str(fast) == str(general)
        assert fast.robustness_trace(sig).tobytes() == general.robustness_trace(sig).tobytes()
        assert cls(cls(p, q), r).children == (p, q, r)  # flattened: not the shortcut
        assert cls(r, cls(p, q)).children == (r, p, q)
    assert Or(And(p, q), r).children == (And(p, q), r)  # another class: kept as one operand


def test_fast_construction_still_refuses_bad_values() -> None:
    import pytest

    from stl_cbf import SpecificationError

    for bad in ([1.0, math.inf], [math.nan, 0.0]):
        with pytest.raises(SpecificationError, match="finite"):
            LinearPredicate(bad, 0.0)
    for b in (math.inf, math.nan):
        with pytest.raises(SpecificationError, match="finite offset"):
            LinearPredicate([1.0, 0.0], b)
    with pytest.raises(SpecificationError, match="a must be <= b"):
        Always(LinearPredicate([1.0, 0.0], 0.0), 3, 2, unit="samples")
    with pytest.raises(SpecificationError, match=">= 0"):
        Until(LinearPredicate([1.0, 0.0], 0.0), LinearPredicate([0.0, 1.0], 0.0), -1, 2, "samples")
    # a valid sample interval does not let a non-formula operand through
    with pytest.raises(SpecificationError, match="Always expects a Formula, got float"):
        Always(1.0, 0, 3, unit="samples")  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="right operand: expected a Formula"):
        Until(LinearPredicate([1.0, 0.0], 0.0), "x", 0, 3, unit="samples")  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="finite"):
        LinearPredicate([1.0, 0.0], math.inf, name="x_gt")
    for cls in (And, Or):  # the two-operand shortcut falls through to the general checks
        with pytest.raises(SpecificationError, match="expects Formulas, got float"):
            cls(LinearPredicate([1.0, 0.0], 0.0), 1.0)
        with pytest.raises(SpecificationError, match="expects Formulas, got str"):
            cls("x", LinearPredicate([1.0, 0.0], 0.0))


_GARBAGE = st.text(alphabet="GFU!&|~-><()[], .0123456789eEpqinfsamplesballhalf_x\t#$", max_size=40)


@settings(max_examples=300)
@given(st.one_of(formulas(max_end=3.0).map(str), _GARBAGE))
def test_parser_scan_equals_the_tokenizer(text: str) -> None:
    scanned = parse_module._scan(text)
    try:
        tokens = parse_module._tokens(text)
    except Exception:  # the tokenizer's error: the scan must have refused too
        assert scanned is None
        return
    assert scanned is not None
    assert [t[:3] for t in scanned] == [t[:3] for t in tokens]
    assert [t[3] for t in scanned] == list(range(len(tokens)))


@settings(max_examples=100, deadline=None)
@given(formulas(max_end=3.0))
def test_parse_round_trip_with_the_scan(phi) -> None:
    assert parse(str(phi), PREDICATES) == phi


# Window nodes whose operand writes into the window's kept input array (Formula._into: a
# one-column LinearPredicate, a [0, b] window on the doubling plan path, Not, And, Or), on
# signals of sliding._FILTER_MAX < T <= sliding._PLAN_MAX samples: the same passes, no copy.
_INTO_PREDICATES = (
    LinearPredicate([1.0, 0.0], 0.2, name="x"),  # one column, +
    LinearPredicate([0.0, -1.0], -0.5, name="neg_y"),  # one column, -
    LinearPredicate([1.0], 0.3, dims=[1], name="y_sel"),  # one column, dims given
    LinearPredicate([0.5, 0.3], 0.1, name="mixed"),  # two columns: no _into, copied as before
)


def _into_formulas():
    leaves = st.sampled_from(_INTO_PREDICATES)
    # widths up to 400 samples (the doubling plans), past the signal's end (one suffix scan:
    # 5000 > T) and unbounded
    bounds = st.tuples(
        st.integers(0, 2), st.one_of(st.integers(0, 400), st.just(5000), st.just(math.inf))
    )

    def extend(children):
        return st.one_of(
            st.tuples(children, bounds).map(
                lambda c: Always(c[0], c[1][0], c[1][0] + c[1][1], unit="samples")
            ),
            st.tuples(children, bounds).map(
                lambda c: Eventually(c[0], c[1][0], c[1][0] + c[1][1], unit="samples")
            ),
            st.tuples(children, children).map(lambda c: And(*c)),
            st.tuples(children, children, children).map(lambda c: Or(*c)),
            children.map(Not),
            st.tuples(children, children, bounds).map(
                lambda c: Until(c[0], c[1], c[2][0], min(c[2][0] + c[2][1], 5000), unit="samples")
            ),
        )

    return st.recursive(leaves, extend, max_leaves=5)


@settings(max_examples=120, deadline=None)
@given(_into_formulas(), st.integers(601, 1600), st.integers(0, 2**32 - 1), st.booleans())
def test_window_operands_written_into_the_plan_equal_the_plain_path_to_the_bit(
    phi, T: int, seed: int, zeros: bool
) -> None:
    rng = np.random.default_rng(seed)
    values = rng.normal(size=(T, 2))
    if zeros:  # exact zeros of x - 0.2 and ties between +0 and -0
        values[rng.random(T) < 0.2, 0] = 0.2
        values[rng.random(T) < 0.1] = 0.0
    sig = Signal(values, dt=1.0)
    fast = phi.robustness_trace(sig)
    again = phi.robustness_trace(sig)
    plain = _plain(lambda: phi._run(sig, 0, T, boolean=False))
    assert fast.tobytes() == plain.tobytes()
    assert again.tobytes() == plain.tobytes()
    assert phi.robustness(sig, T // 2) == plain[T // 2]


def test_nested_windows_of_one_plan_share_its_arrays_correctly() -> None:
    # G[0,5](G[0,5](x)) on 1000 samples: both nodes run the same kept plan (one pair of arrays);
    # the inner one writes its last pass into the plan's own input array. By hand: G[0,5] of
    # G[0,5] is G[0,10] (min over [t, t+5] of min over [t', t'+5] = min over [t, t+10]).
    x = _INTO_PREDICATES[0]
    rng = np.random.default_rng(7)
    sig = Signal(rng.normal(size=(1000, 2)), dt=1.0)
    nested = Always(Always(x, 0, 5, unit="samples"), 0, 5, unit="samples")
    wide = Always(x, 0, 10, unit="samples")
    assert nested.robustness_trace(sig).tobytes() == wide.robustness_trace(sig).tobytes()
    F2 = Eventually(Eventually(x, 0, 5, unit="samples"), 0, 5, unit="samples")
    assert F2.robustness_trace(sig).tobytes() == (
        Eventually(x, 0, 10, unit="samples").robustness_trace(sig).tobytes()
    )


def test_window_chain_on_the_plan_path_skips_the_generic_kernel(monkeypatch) -> None:
    # G[0,100](F[0,20](x)) on 1000 samples (benchmark formula (d)): both windows run on their
    # kept plans with the operand written in place, so the generic kernel is never called (a
    # two-column predicate's trace is copied into F's array, still no generic call); a window
    # starting past 0 takes the generic kernel.
    import stl_cbf.formulas as formulas_module

    calls = []
    generic = formulas_module._WINDOW

    def counting(*args):
        calls.append(args[1:3])
        return generic(*args)

    monkeypatch.setattr(formulas_module, "_WINDOW", counting)
    sig = Signal(np.random.default_rng(3).normal(size=(1000, 2)), dt=1.0)
    x, mixed = _INTO_PREDICATES[0], _INTO_PREDICATES[3]
    Always(Eventually(x, 0, 20, unit="samples"), 0, 100, unit="samples").robustness_trace(sig)
    assert calls == []
    Always(Eventually(mixed, 0, 20, unit="samples"), 0, 100, unit="samples").robustness_trace(sig)
    assert calls == []
    Always(Eventually(x, 0, 20, unit="samples"), 1, 100, unit="samples").robustness_trace(sig)
    assert calls == [(1, 100)]  # G[1,100] by the generic kernel; its operand F by its plan
    calls.clear()
    Always(x, 0, 999, unit="samples").robustness_trace(sig)  # benchmark formula (a): a suffix
    Eventually(x, 0, math.inf, unit="samples").robustness_trace(sig)  # scan of a kept array
    assert calls == []
