"""Robustness semantics: hand-computed traces per operator, until edge cases, end of signal.

Every reference trace below is worked out by hand from the definitions in stl_cbf/formulas.py's
module docstring on the 6-sample signals

    x = [1, -2, 3, 0, -1, 2]     (phi: "x >= 0", robustness x)
    y = [-1, 0, 2, -3, 1, 1]     (psi: "y >= 0", robustness y)

with dt = 1 s, so seconds and samples coincide. The comment next to each trace shows the
arithmetic. A brute-force evaluator written straight from the definitions (``reference_trace``)
checks random formulas; it is reused by test_lipschitz.py and test_crosscheck.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    Always,
    And,
    Eventually,
    Formula,
    Interval,
    LinearPredicate,
    Not,
    Or,
    Predicate,
    Signal,
    SignalError,
    Until,
    sliding,
)

INF = math.inf
X = [1.0, -2.0, 3.0, 0.0, -1.0, 2.0]
Y = [-1.0, 0.0, 2.0, -3.0, 1.0, 1.0]
SIG = Signal(np.c_[X, Y], dt=1.0)
P = LinearPredicate([1.0, 0.0], 0.0, name="p")  # robustness x
Q = LinearPredicate([0.0, 1.0], 0.0, name="q")  # robustness y


# --------------------------------------------------------------------------------------------
# Reference evaluator (brute force, from the definitions) and a formula strategy
# --------------------------------------------------------------------------------------------
def reference_trace(phi: Formula, sig: Signal) -> np.ndarray:
    """rho(phi, t) for every t by direct enumeration; truncated windows, neutral if empty."""
    T = len(sig)
    if not phi.children:
        return np.asarray(phi.robustness_trace(sig), dtype=float)
    if isinstance(phi, Not):
        return -reference_trace(phi.child, sig)
    if isinstance(phi, (And, Or)):
        rs = np.array([reference_trace(c, sig) for c in phi.children])
        return rs.min(axis=0) if isinstance(phi, And) else rs.max(axis=0)
    a, b = phi.interval.to_samples(sig.dt)
    out = np.empty(T)
    if isinstance(phi, (Always, Eventually)):
        r = reference_trace(phi.child, sig)
        for t in range(T):
            hi = T - 1 if b is None else min(t + b, T - 1)
            vals = r[t + a : hi + 1] if t + a <= hi else np.array([])
            if isinstance(phi, Always):
                out[t] = vals.min() if vals.size else INF
            else:
                out[t] = vals.max() if vals.size else -INF
        return out
    r1 = reference_trace(phi.left, sig)
    r2 = reference_trace(phi.right, sig)
    for t in range(T):
        hi = T - 1 if b is None else min(t + b, T - 1)
        best = -INF
        for tp in range(t + a, hi + 1):
            best = max(best, min(r2[tp], r1[t : tp + 1].min()))
        out[t] = best
    return out


def reference_boolean(phi: Formula, sig: Signal) -> np.ndarray:
    """Boolean semantics by enumeration (mu holds iff h_mu >= 0)."""
    T = len(sig)
    if not phi.children:
        return phi.robustness_trace(sig) >= 0.0
    if isinstance(phi, Not):
        return ~reference_boolean(phi.child, sig)
    if isinstance(phi, (And, Or)):
        bs = np.array([reference_boolean(c, sig) for c in phi.children])
        return bs.all(axis=0) if isinstance(phi, And) else bs.any(axis=0)
    a, b = phi.interval.to_samples(sig.dt)
    out = np.zeros(T, dtype=bool)
    if isinstance(phi, (Always, Eventually)):
        v = reference_boolean(phi.child, sig)
        for t in range(T):
            hi = T - 1 if b is None else min(t + b, T - 1)
            w = v[t + a : hi + 1] if t + a <= hi else np.array([], dtype=bool)
            out[t] = w.all() if isinstance(phi, Always) else w.any()
        return out
    v1 = reference_boolean(phi.left, sig)
    v2 = reference_boolean(phi.right, sig)
    for t in range(T):
        hi = T - 1 if b is None else min(t + b, T - 1)
        out[t] = any(v2[tp] and v1[t : tp + 1].all() for tp in range(t + a, hi + 1))
    return out


ATOMS = [
    LinearPredicate([1.0, 0.0], 0.0, name="x >= 0"),
    LinearPredicate([0.0, -1.0], -0.5, name="y <= 0.5"),
    LinearPredicate([1.0, 1.0], 0.2, name="x + y >= 0.2"),
]


def _interval_st() -> st.SearchStrategy[tuple[int, int | None]]:
    """Sample intervals [a, a + w] (often) or [a, inf] (sometimes)."""
    bounded = st.tuples(st.integers(0, 4), st.integers(0, 6)).map(lambda v: (v[0], v[0] + v[1]))
    unbounded = st.integers(0, 3).map(lambda a: (a, None))
    return st.one_of(bounded, bounded, unbounded)


def _extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
    iv = _interval_st()
    return st.one_of(
        children.map(Not),
        st.lists(children, min_size=2, max_size=3).map(lambda cs: And(*cs)),
        st.lists(children, min_size=2, max_size=3).map(lambda cs: Or(*cs)),
        st.tuples(children, iv).map(lambda c: Always(c[0], c[1][0], c[1][1], unit="samples")),
        st.tuples(children, iv).map(lambda c: Eventually(c[0], c[1][0], c[1][1], unit="samples")),
        st.tuples(children, children, iv).map(
            lambda c: Until(c[0], c[1], c[2][0], c[2][1], unit="samples")
        ),
    )


formulas_st = st.recursive(st.sampled_from(ATOMS), _extend, max_leaves=5)


def signals_st(min_len: int = 1, max_len: int = 14, n: int = 2) -> st.SearchStrategy[Signal]:
    """Signals with values on a coarse grid, so that ties (and rho = 0) occur."""
    return st.integers(min_len, max_len).flatmap(
        lambda T: st.lists(
            st.lists(st.integers(-4, 4), min_size=n, max_size=n), min_size=T, max_size=T
        ).map(lambda rows: Signal(np.asarray(rows, dtype=float) / 4.0, dt=1.0))
    )


# --------------------------------------------------------------------------------------------
# Hand-computed traces
# --------------------------------------------------------------------------------------------
HAND = [
    # predicate: x itself
    (P, [1, -2, 3, 0, -1, 2]),
    # not: -x
    (~P, [-1, 2, -3, 0, 1, -2]),
    # and: min(x, y) = [min(1,-1), min(-2,0), min(3,2), min(0,-3), min(-1,1), min(2,1)]
    (P & Q, [-1, -2, 2, -3, -1, 1]),
    # or: max(x, y) = [max(1,-1), max(-2,0), max(3,2), max(0,-3), max(-1,1), max(2,1)]
    (P | Q, [1, 0, 3, 0, 1, 2]),
    # n-ary and: min(x, y, -x) = [min(-1,-1), min(-2,2), min(2,-3), min(-3,0), min(-1,1), min(1,-2)]
    (And(P, Q, ~P), [-1, -2, -3, -3, -1, -2]),
    # G[0,2]: min(1,-2,3), min(-2,3,0), min(3,0,-1), min(0,-1,2), min(-1,2) cut, min(2) cut
    (Always(P, 0, 2), [-2, -2, -1, -1, -1, 2]),
    # F[0,2]: max(1,-2,3), max(-2,3,0), max(3,0,-1), max(0,-1,2), max(-1,2), max(2)
    (Eventually(P, 0, 2), [3, 3, 3, 2, 2, 2]),
    # G[1,3]: min(x1..x3)=min(-2,3,0), min(3,0,-1), min(0,-1,2), min(-1,2), min(2), empty=+inf
    (Always(P, 1, 3), [-2, -1, -1, -1, 2, INF]),
    # F[1,3]: max(-2,3,0), max(3,0,-1), max(0,-1,2), max(-1,2), max(2), empty=-inf
    (Eventually(P, 1, 3), [3, 3, 2, 2, 2, -INF]),
    # G[2,2] (a = b): x shifted by two, +inf past the end
    (Always(P, 2, 2), [3, 0, -1, 2, INF, INF]),
    # G[0,inf]: suffix minima of x
    (Always(P), [-2, -2, -1, -1, -1, 2]),
    # F[0,inf]: suffix maxima of x
    (Eventually(P, 0, INF), [3, 3, 3, 2, 2, 2]),
    # G[0,1] F[0,1]: F[0,1] x = [1, 3, 3, 0, 2, 2]; then min over [t, t+1]
    (Always(Eventually(P, 0, 1), 0, 1), [1, 3, 0, 0, 2, 2]),
    # p U[0,inf] q: backward u[s] = min(x[s], max(y[s], u[s+1])), u[6] = -inf:
    #   u5 = min(2, max(1, -inf)) = 1;  u4 = min(-1, max(1, 1)) = -1;  u3 = min(0, max(-3, -1)) = -1
    #   u2 = min(3, max(2, -1)) = 2;    u1 = min(-2, max(0, 2)) = -2;  u0 = min(1, max(-1, -2)) = -1
    (Until(P, Q), [-1, -2, 2, -1, -1, 1]),
    # p U[0,2] q: t=0: t'=0 min(-1, 1)=-1, t'=1 min(0, -2)=-2, t'=2 min(2, -2)=-2 -> -1
    #   t=1: t'=1 min(0,-2)=-2, t'=2 min(2,-2)=-2, t'=3 min(-3,..)=-3 -> -2
    #   t=2: t'=2 min(2,3)=2 -> 2;  t=3: t'=4 min(1, min(0,-1))=-1, t'=5 min(1,-1)=-1 -> -1
    #   t=4: t'=4 min(1,-1)=-1, t'=5 min(1, min(-1,2))=-1 -> -1;  t=5: t'=5 min(1, 2)=1 -> 1
    (Until(P, Q, 0, 2), [-1, -2, 2, -1, -1, 1]),
    # p U[1,2] q: t=0: t'=1 min(0, min(1,-2))=-2, t'=2 min(2, -2)=-2 -> -2
    #   t=1: t'=2 min(2, min(-2,3))=-2, t'=3 -3 -> -2;  t=2: t'=3 min(-3,0)=-3, t'=4 min(1,-1)=-1
    #   -> -1;  t=3: t'=4 min(1, min(0,-1))=-1, t'=5 min(1,-1)=-1 -> -1
    #   t=4: t'=5 min(1, min(-1,2))=-1 -> -1;  t=5: no t' left -> -inf
    (Until(P, Q, 1, 2), [-2, -2, -1, -1, -1, -INF]),
    # p U[2,2] q (a = b): min(y[t+2], min x[t..t+2]):
    #   t=0 min(2, -2)=-2; t=1 min(-3, -2)=-3; t=2 min(1, -1)=-1; t=3 min(1, -1)=-1; then -inf
    (Until(P, Q, 2, 2), [-2, -3, -1, -1, -INF, -INF]),
]


@pytest.mark.parametrize(("phi", "expected"), HAND, ids=[str(p) for p, _ in HAND])
def test_hand_computed_trace(phi: Formula, expected: list[float]) -> None:
    trace = phi.robustness_trace(SIG)
    np.testing.assert_array_equal(trace, np.asarray(expected, dtype=float))
    for t in range(len(SIG)):  # the pointwise call agrees with the trace everywhere
        assert phi.robustness(SIG, t) == trace[t]


def test_until_psi_true_at_t_still_needs_phi_at_t() -> None:
    # Inclusive until: t'' ranges over [t, t'] INCLUDING t' = t, so psi holding at t is not
    # enough: rho = max_t' min(psi(t'), min phi[t..t']) = min(5, -1) = -1 at both samples.
    sig = Signal([[-1.0, 5.0], [-1.0, 5.0]], dt=1.0)
    np.testing.assert_array_equal(Until(P, Q, 0, 1).robustness_trace(sig), [-1.0, -1.0])
    # With phi true at t as well: min(5, 2) = 2 at t' = t.
    sig = Signal([[2.0, 5.0], [-1.0, 5.0]], dt=1.0)
    np.testing.assert_array_equal(Until(P, Q, 0, 1).robustness_trace(sig), [2.0, -1.0])


def test_until_a_zero_equals_b_zero_is_conjunction() -> None:
    # phi U[0,0] psi = min(psi(t), phi(t)) = (p & q) trace from HAND.
    np.testing.assert_array_equal(Until(P, Q, 0, 0).robustness_trace(SIG), [-1, -2, 2, -3, -1, 1])


def test_until_decomposition_identity() -> None:
    # phi U[a,b] psi = G[0,a] phi & F[a,b] psi & F[a,a](phi U psi) (Donzé et al. 2013).
    for a, b in [(0, 0), (0, 3), (1, 2), (2, 5), (3, 3)]:
        lhs = Until(P, Q, a, b).robustness_trace(SIG)
        rhs = And(Always(P, 0, a), Eventually(Q, a, b), Eventually(Until(P, Q), a, a))
        np.testing.assert_array_equal(lhs, rhs.robustness_trace(SIG))


# --------------------------------------------------------------------------------------------
# End-of-signal rule: windows truncated, neutral element when empty
# --------------------------------------------------------------------------------------------
def test_end_of_signal_truncates_windows() -> None:
    short = Signal([[1.0, 0.0], [-3.0, 0.0], [2.0, 0.0]], dt=1.0)
    # G[0,10] on 3 samples: min over what is there, min(1, -3, 2) = -3, then -3, 2
    np.testing.assert_array_equal(Always(P, 0, 10).robustness_trace(short), [-3, -3, 2])
    # F[5,10]: every window starts past the end -> -inf; G[5,10] -> +inf; U[5,10] -> -inf
    assert Eventually(P, 5, 10).robustness(short) == -INF
    assert Always(P, 5, 10).robustness(short) == INF
    assert Until(P, Q, 5, 10).robustness(short) == -INF
    # Boolean semantics agree: an empty F is false, an empty G is true
    assert not Eventually(P, 5, 10).satisfies(short)
    assert Always(P, 5, 10).satisfies(short)


def test_horizon_fits_reports_truncation() -> None:
    phi = Eventually(Always(P, 0, 2), 1, 3)  # horizon 3 + 2 = 5 s
    assert phi.horizon == 5.0
    assert phi.horizon_samples(0.5) == 10
    assert phi.horizon_fits(SIG, 0)  # 0 + 5 <= T - 1 = 5
    assert not phi.horizon_fits(SIG, 1)
    assert not Always(P).horizon_fits(SIG, 0)  # unbounded: never fits a finite signal
    assert Always(P).horizon == INF


@pytest.mark.parametrize("t", [-1, 6, 2.0, True, "0"])
def test_robustness_rejects_bad_time_index(t: object) -> None:
    with pytest.raises(SignalError, match="t = "):
        P.robustness(SIG, t)  # type: ignore[arg-type]


def test_robustness_rejects_non_signal() -> None:
    with pytest.raises(SignalError, match="Signal"):
        P.robustness(np.zeros((3, 2)))  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Boolean satisfaction and its relation to robustness
# --------------------------------------------------------------------------------------------
def test_satisfaction_hand_values_and_boundary() -> None:
    # p holds where x >= 0: [T, F, T, T, F, T]; G[0,2] holds only at t = 5 (window {x5 = 2}).
    np.testing.assert_array_equal(
        Always(P, 0, 2).satisfaction_trace(SIG), [False, False, False, False, False, True]
    )
    # x3 = 0: rho(p, 3) = 0 = rho(~p, 3) (the boundary), but only p is satisfied.
    assert P.robustness(SIG, 3) == 0.0 and (~P).robustness(SIG, 3) == 0.0
    assert P.satisfies(SIG, 3)
    assert not (~P).satisfies(SIG, 3)


@settings(max_examples=150)
@given(formulas_st, signals_st())
def test_trace_matches_brute_force_and_boolean_is_sound(phi: Formula, sig: Signal) -> None:
    trace = phi.robustness_trace(sig)
    np.testing.assert_array_equal(trace, reference_trace(phi, sig))
    sat = phi.satisfaction_trace(sig)
    np.testing.assert_array_equal(sat, reference_boolean(phi, sig))
    # rho > 0 => satisfied, rho < 0 => violated (rho = 0: boundary, either)
    assert np.all(sat[trace > 0])
    assert not np.any(sat[trace < 0])
    for t in {0, len(sig) // 2, len(sig) - 1}:
        assert phi.robustness(sig, t) == trace[t]
        assert phi.satisfies(sig, t) == sat[t]


# --------------------------------------------------------------------------------------------
# Kernels, every code path: doubling and three-scan windows, until by doubling
# --------------------------------------------------------------------------------------------
@settings(max_examples=60)
@given(
    st.integers(1, 700),
    st.integers(0, 40),
    st.one_of(st.none(), st.integers(0, 600)),
    st.integers(0, 2**32 - 1),
)
def test_kernels_match_brute_force(T: int, a: int, w: int | None, seed: int) -> None:
    rng = np.random.default_rng(seed)
    r1 = rng.integers(-5, 6, size=T).astype(float)
    r2 = rng.integers(-5, 6, size=T).astype(float)
    b = None if w is None else a + w
    got_min = sliding.window_min(r1, a, b)
    got_max = sliding.window_max(r1, a, b)
    got_u = sliding.until(r1, r2, a, b)
    # brute force on a few sample positions (all positions would be O(T^2 w))
    for t in sorted({0, 1, T // 3, T // 2, T - w_or(w, T) - 1, T - 2, T - 1} & set(range(T))):
        hi = T - 1 if b is None else min(t + b, T - 1)
        win = r1[t + a : hi + 1] if t + a <= hi else np.array([])
        assert got_min[t] == (win.min() if win.size else INF)
        assert got_max[t] == (win.max() if win.size else -INF)
        best = -INF
        for tp in range(t + a, hi + 1):
            best = max(best, min(r2[tp], r1[t : tp + 1].min()))
        assert got_u[t] == best


def w_or(w: int | None, T: int) -> int:
    return T if w is None else w


@settings(max_examples=80)
@given(
    st.integers(1, 700),
    st.integers(0, 40),
    st.one_of(st.none(), st.integers(0, 600)),
    st.integers(0, 2**32 - 1),
)
def test_kept_plans_equal_the_kernels_without_them_to_the_bit(
    T: int, a: int, w: int | None, seed: int
) -> None:
    # Signals up to sliding._PLAN_MAX samples run the same passes on kept arrays and views (the
    # windows' tails padded with the neutral element); with _PLAN_MAX = 0 every call takes the
    # plain path. The traces must agree bit for bit, zeros' signs and infinities included.
    rng = np.random.default_rng(seed)
    values = np.array([-INF, INF, -0.0, 0.0, 1.0, -1.0, 2.5])
    r1 = rng.choice(values, size=T)
    r2 = rng.choice(values, size=T)
    b = None if w is None else a + w
    kernels = (
        lambda: sliding.window_min(r1, a, b),
        lambda: sliding.window_max(r1, a, b),
        lambda: sliding.until(r1, r2, a, b),
    )
    planned = [k() for k in kernels]
    planned_again = [k() for k in kernels]  # a kept plan reused
    kept = sliding._PLAN_MAX
    sliding._PLAN_MAX = 0
    try:
        plain = [k() for k in kernels]
    finally:
        sliding._PLAN_MAX = kept
    for got, again, ref in zip(planned, planned_again, plain, strict=True):
        assert got.tobytes() == ref.tobytes()
        assert again.tobytes() == ref.tobytes()


def test_unbounded_until_matches_recursion_on_long_signal() -> None:
    # The blocked clamp scan against the plain backward recursion u[s] = min(r1, max(r2, u[s+1])).
    rng = np.random.default_rng(7)
    r1 = rng.normal(size=5003)
    r2 = rng.normal(size=5003)
    u = np.empty(5003)
    nxt = -INF
    for s in range(5002, -1, -1):
        nxt = min(r1[s], max(r2[s], nxt))
        u[s] = nxt
    np.testing.assert_array_equal(sliding.until_unbounded(r1, r2), u)


# --------------------------------------------------------------------------------------------
# Predicates depending on k and on exogenous signals; seconds intervals at dt != 1
# --------------------------------------------------------------------------------------------
def test_k_and_exogenous_dependence_survive_slicing() -> None:
    # h(x, k, exo) = x0 - 0.5 k + B[k]; robustness(s, t) evaluates only [t, t + horizon] but must
    # pass ABSOLUTE indices k and the matching rows of B.
    B = np.array([0.0, 1.0, 0.0, 2.0, 0.0, 0.0])
    sig = Signal(np.c_[X, Y], dt=1.0, exogenous={"B": B})
    pk = Predicate(lambda x, k, exo: x[:, 0] - 0.5 * k + exo["B"], lipschitz=1.0, name="pk")
    # h = [1 - 0 + 0, -2 - 0.5 + 1, 3 - 1 + 0, 0 - 1.5 + 2, -1 - 2 + 0, 2 - 2.5 + 0]
    h = [1.0, -1.5, 2.0, 0.5, -3.0, -0.5]
    np.testing.assert_array_equal(pk.robustness_trace(sig), h)
    phi = Always(pk, 0, 1)  # min(h[t], h[t+1]) = [-1.5, -1.5, 0.5, -3, -3, -0.5]
    np.testing.assert_array_equal(phi.robustness_trace(sig), [-1.5, -1.5, 0.5, -3, -3, -0.5])
    for t in range(6):
        assert phi.robustness(sig, t) == phi.robustness_trace(sig)[t]


def test_seconds_intervals_use_nearest_sample() -> None:
    # dt = 0.5 s: [0.5, 1.0] s -> samples [1, 2]; G[1,2] samples of x from HAND-style arithmetic:
    # min(x[t+1..t+2]) = [min(-2,3), min(3,0), min(0,-1), min(-1,2), min(2), +inf]
    sig = Signal(np.c_[X, Y], dt=0.5)
    np.testing.assert_array_equal(
        Always(P, 0.5, 1.0).robustness_trace(sig), [-2, 0, -1, -1, 2, INF]
    )
    # 0.74 s / 0.5 s = 1.48 -> 1; 1.24 s -> 2.48 -> 2 (nearest sample at each end)
    assert Interval(0.74, 1.24).to_samples(0.5) == (1, 2)
    # [0.74, 0.76] holds no sample time (0.5, 1.0): ONE sample, nearest the midpoint 0.75 s
    # (1.5 samples, halves round up), not the two samples 1 and 2 the ends round to
    assert Interval(0.74, 0.76).to_samples(0.5) == (2, 2)
    assert Interval(0.4, 0.45).to_samples(0.3) == (1, 1)  # midpoint 0.425 s = 1.42 samples
    assert Interval(0.4, 0.6).to_samples(0.3) == (1, 2)  # 0.6 s is sample 2: inside, kept
    assert Interval(10.0, 10.0).to_samples(0.033) == (303, 303)
