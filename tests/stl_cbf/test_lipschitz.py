"""Lipschitz bookkeeping (Theorem 2, thm:stl_lipz): recursion values and the bound as a property.

Hand values follow the table in stl_cbf/lipschitz.py (Lemmas 1-3). The properties check the
bound itself, ``|rho(s,0) - rho(z,0)| <= L ||s - z||_[a,b]`` with the max-norm of Definition 3,
and that samples outside ``[a, b]`` do not influence ``rho(s, 0)``, over a catalogue of formulas.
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
    BallDistance,
    BoxDistance,
    Eventually,
    Formula,
    HalfspaceDistance,
    LinearPredicate,
    LipschitzBound,
    Predicate,
    Signal,
    SpecificationError,
    Until,
    norm_ratio,
    signal_norm,
)

QXY = np.diag([1.0, 1.0, 0.0])  # the paper's Q = diag(I_2, 0)
P = LinearPredicate([1.0, 0.0, 0.0], 0.0, name="p")
R = LinearPredicate([0.0, 1.0, 0.0], 0.0, name="r")


# --------------------------------------------------------------------------------------------
# Recursion, by hand
# --------------------------------------------------------------------------------------------
CASES = [
    # predicate: Lemma 1, window [0, 0]
    (P, 1.0, (0.0, 0.0)),
    # not: same constant and window (Lemma 2)
    (~P, 1.0, (0.0, 0.0)),
    # G[1,3] F[0,2]: window shifted twice, [1 + 0, 3 + 2]
    (Always(Eventually(P, 0, 2), 1, 3), 1.0, (1.0, 5.0)),
    # and: max constant (||(3,4)|| = 5), hull of [0, 2] and [4, 5]
    (And(Always(LinearPredicate([3.0, 4.0, 0.0]), 0, 2), Eventually(R, 4, 5)), 5.0, (0.0, 5.0)),
    # Lemma 3: left window [0,1], right [2,3], U[1,4]: [min(0, 1+2), 4 + max(1, 3)] = [0, 7]
    (Until(Always(P, 0, 1), Eventually(R, 2, 3), 1, 4), 1.0, (0.0, 7.0)),
    # Lemma 3: left [2,3], right [0,0], U[1,4]: [min(2, 1+0), 4 + max(3, 0)] = [1, 7]
    (Until(Eventually(P, 2, 3), R, 1, 4), 1.0, (1.0, 7.0)),
    # unbounded operators give an unbounded window
    (Always(P, 0, math.inf), 1.0, (0.0, math.inf)),
    (Until(P, R, 2, math.inf), 1.0, (0.0, math.inf)),
]


@pytest.mark.parametrize(("phi", "L", "window"), CASES, ids=[str(c[0]) for c in CASES])
def test_recursion_hand_values(phi: Formula, L: float, window: tuple[float, float]) -> None:
    assert phi.lipschitz_bound() == LipschitzBound(L, window)
    assert phi.horizon == window[1]  # the horizon is the window's right end


def test_maze_spec_bookkeeping_is_L1_window_0_10() -> None:
    # psi = (B | psi_G) & (~B | psi_H), psi_o = F[10,10](progress_o >= 0) & G[0,10](OA >= 0)
    # (Eq. (23)); progress and OA are 1-Lipschitz in ||.||_Q, B ignores the state.
    def pred(name: str) -> Predicate:
        return Predicate(lambda x, k, exo: x[:, 0], lipschitz=1.0, name=name, Q=QXY)

    B = Predicate(lambda x, k, exo: np.where(exo["B"], 1.0, -1.0), lipschitz=0.0, name="B")
    oa = pred("oa >= 0")
    psi_g = Eventually(pred("progress_G >= 0"), 10, 10) & Always(oa, 0, 10)
    psi_h = Eventually(pred("progress_H >= 0"), 10, 10) & Always(oa, 0, 10)
    spec = (B | psi_g) & (~B | psi_h)
    assert spec.lipschitz_bound(QXY) == LipschitzBound(1.0, (0.0, 10.0))
    # on the Robotarium's dt = 0.033 s grid: 10 s -> sample 303 (nearest), i.e. 9.999 s
    b = spec.lipschitz_bound(QXY, dt=0.033)
    assert b.window_samples == (0, 303)
    assert b.window == pytest.approx((0.0, 9.999))
    # a heading-dependent predicate is not Lipschitz in the (x, y)-seminorm
    assert (spec | LinearPredicate([0.0, 0.0, 1.0])).lipschitz_bound(QXY).constant == math.inf


def test_sample_intervals_need_dt_for_the_window() -> None:
    phi = Always(Eventually(P, 0, 3, unit="samples"), 0, 0.26)
    with pytest.raises(SpecificationError, match="pass dt"):
        phi.lipschitz_bound()
    # dt = 0.1: [0, 0.26] s -> samples [0, 3] (2.6 rounds to 3); total [0, 3 + 3] samples
    b = phi.lipschitz_bound(dt=0.1)
    assert b.window_samples == (0, 6)
    assert b.window == pytest.approx((0.0, 0.6))


@pytest.mark.parametrize(
    ("pred", "Q", "expected"),
    [
        # ||a|| in the Euclidean norm
        (LinearPredicate([3.0, 4.0, 0.0]), None, 5.0),
        # a in range(Q): sqrt(a^T Q^+ a) = sqrt(1 + 4) for a = (1, 2, 0), Q = diag(1, 1, 0)
        (LinearPredicate([1.0, 2.0, 0.0]), QXY, math.sqrt(5.0)),
        # a has a component Q ignores -> infinite
        (LinearPredicate([1.0, 1.0, 1.0]), QXY, math.inf),
        # Q = diag(4, 1, 0), a = e0: sup |v0| / sqrt(4 v0^2 + v1^2) = 1/2
        (LinearPredicate([1.0, 0.0, 0.0]), np.diag([4.0, 1.0, 0.0]), 0.5),
        # non-diagonal Q = [[2, 1], [1, 2]], a = e0: sqrt(a^T Q^-1 a) = sqrt(2/3)
        (LinearPredicate([1.0, 0.0]), np.array([[2.0, 1.0], [1.0, 2.0]]), math.sqrt(2.0 / 3.0)),
        # signed distances read (x, y) only: 1 under identity and under diag(1, 1, 0)
        (BallDistance([0.0, 0.0], 1.0, dims=(0, 1)), QXY, 1.0),
        (BoxDistance([0.0, 0.0], [1.0, 1.0], dims=(0, 1)), None, 1.0),
        (HalfspaceDistance([1.0, 1.0], 0.0, dims=(0, 1)), QXY, 1.0),
        # but reading theta under diag(1, 1, 0) is not Lipschitz
        (BallDistance([0.0, 0.0, 0.0], 1.0), QXY, math.inf),
        # declared for diag(1,1,0), asked for diag(2,2,1): sup (v0^2+v1^2)/(2v0^2+2v1^2+v2^2) = 1/2
        (Predicate(lambda x, k, e: x[:, 0], 1.0, Q=QXY), np.diag([2.0, 2.0, 1.0]), math.sqrt(0.5)),
        # declared 2-Lipschitz for the identity, asked for diag(1,1,0): theta is seen -> inf
        (Predicate(lambda x, k, e: x[:, 0], 2.0), QXY, math.inf),
        # state-independent predicate (a basing signal): 0 whatever Q
        (Predicate(lambda x, k, e: np.ones(len(k)), 0.0), QXY, 0.0),
    ],
)
def test_predicate_constants_under_weightings(pred: Formula, Q: object, expected: float) -> None:
    got = pred.lipschitz_bound(Q).constant
    if math.isinf(expected):
        assert got == math.inf
    else:
        assert got == pytest.approx(expected, rel=1e-12)


def test_norm_ratio_exact_on_the_papers_weighting() -> None:
    assert norm_ratio(None, None) == 1.0
    assert norm_ratio(QXY, QXY) == 1.0  # exactly, no eigen-solver rounding
    assert norm_ratio(np.eye(3), QXY) == math.inf
    assert norm_ratio(QXY, np.eye(3)) == 1.0


def test_bound_is_attained_by_a_constant_shift() -> None:
    # G[0,2](x >= 0) with z = s + c e0: rho moves by exactly c = L ||s - z||_[0,2].
    rng = np.random.default_rng(3)
    s = rng.normal(size=(5, 3))
    z = s + np.array([0.25, 0.0, 0.0])
    phi = Always(P, 0, 2)
    b = phi.lipschitz_bound(QXY, dt=1.0)
    diff = phi.robustness(Signal(z, 1.0)) - phi.robustness(Signal(s, 1.0))
    assert diff == pytest.approx(0.25)
    assert b.constant * signal_norm(z - s, 1.0, b.window, QXY) == pytest.approx(0.25)


# --------------------------------------------------------------------------------------------
# The bound as a property over a catalogue
# --------------------------------------------------------------------------------------------
def _maze_like() -> Formula:
    goal = np.array([0.5, 0.5])

    def progress(x: np.ndarray, k: np.ndarray, exo: object) -> np.ndarray:
        return 1.0 - np.linalg.norm(x[:, :2] - goal, axis=1)  # 1-Lipschitz in (x, y)

    def oa(x: np.ndarray, k: np.ndarray, exo: dict) -> np.ndarray:
        # min(||w - o||_inf - 0.2, ||w - o_i(t)|| - 0.18), obstacles frozen in exo["obs"]
        static = np.max(np.abs(x[:, :2] - np.array([-0.5, 0.0])), axis=1) - 0.2
        moving = np.linalg.norm(x[:, :2] - exo["obs"], axis=1) - 0.18
        return np.minimum(static, moving)

    B = Predicate(lambda x, k, exo: np.where(exo["B"], 1.0, -1.0), lipschitz=0.0, name="B")
    pg = Predicate(progress, 1.0, name="progress >= 0", Q=QXY)
    po = Predicate(oa, 1.0, name="oa >= 0", Q=QXY)
    psi = Eventually(pg, 3, 3) & Always(po, 0, 3)
    return (B | psi) & (~B | Always(pg, 1, 2))


CATALOGUE = [
    Always(BallDistance([0.0, 0.0], 1.0, dims=(0, 1)), 0, 3),
    Eventually(BoxDistance([-0.5, -0.5], [0.5, 0.5], dims=(0, 1)), 1, 4)
    & Always(~BallDistance([0.3, 0.0], 0.2, dims=(0, 1)), 0, 2),
    Until(
        HalfspaceDistance([1.0, 0.0], 0.8, dims=(0, 1)), BoxDistance([0, 0], [1, 1], (0, 1)), 1, 3
    ),
    Always(Eventually(LinearPredicate([2.0, -1.0], 0.3, dims=(0, 1)), 1, 2), 0, 2)
    | ~Until(P, R, 0, math.inf),
    Until(Always(P, 0, 1), Eventually(R, 2, 3), 1, 4),
    _maze_like(),
    # nested bounded operators: windows add up, [1, 2 + 3] and [0, 2 + 3]
    Always(Eventually(BallDistance([0.0, 0.0], 1.5, dims=(0, 1)), 1, 3), 1, 2),
    Eventually(Always(P, 1, 2), 0, 2) & (R | Always(~P, 2, 3)),
    Until(R, Eventually(P, 1, 2), 0, 3),
]


def _pair(seed: int, T: int, spread: float) -> tuple[Signal, Signal]:
    rng = np.random.default_rng(seed)
    # per-component offsets in {-2, 0, 2}: some predicates saturate, so the others decide rho
    s = rng.choice([-2.0, 0.0, 2.0], size=3) + 0.6 * rng.normal(size=(T, 3))
    z = s + spread * rng.normal(size=(T, 3)) * (rng.random((T, 1)) < 0.7)
    exo = {"B": rng.random(T) < 0.5, "obs": np.tile(rng.normal(size=2) * 0.3, (T, 1))}
    return Signal(s, 1.0, exo), Signal(z, 1.0, exo)


@settings(max_examples=120)
@given(
    st.sampled_from(range(len(CATALOGUE))),
    st.sampled_from([None, "xy"]),
    st.integers(1, 12),
    st.floats(0.0, 2.0),
    st.integers(0, 2**32 - 1),
)
def test_lipschitz_bound_holds(idx: int, qname: str | None, T: int, spread: float, seed: int):
    phi = CATALOGUE[idx]
    Q = QXY if qname == "xy" else None
    s, z = _pair(seed, T, spread)
    b = phi.lipschitz_bound(Q, dt=1.0)
    # full traces, not robustness(s, 0): that one only evaluates [0, horizon], which would make
    # a wrong horizon/window self-consistent
    rs, rz = phi.robustness_trace(s)[0], phi.robustness_trace(z)[0]
    if math.isinf(rs) or math.isinf(rz):
        assert rs == rz  # both windows empty at t = 0: the same neutral element
        return
    norm = signal_norm(s.values - z.values, 1.0, b.window, Q)
    assert abs(rs - rz) <= b.constant * norm + 1e-12


@settings(max_examples=120)
@given(st.sampled_from(range(len(CATALOGUE))), st.integers(0, 4), st.integers(0, 2**32 - 1))
def test_samples_outside_the_window_do_not_matter(idx: int, extra: int, seed: int) -> None:
    phi = CATALOGUE[idx]
    lo, hi = phi.lipschitz_bound(dt=1.0).window_samples  # type: ignore[misc]
    T = (int(lo) + 4 if math.isinf(hi) else int(hi) + 1) + extra  # windows fit, plus a tail
    s, _ = _pair(seed, T, 0.0)
    rng = np.random.default_rng(seed + 1)
    inside = np.zeros(T, dtype=bool)
    inside[int(lo) : (T if math.isinf(hi) else int(hi) + 1)] = True
    z = s.values.copy()
    z[~inside] = 10.0 * rng.normal(size=(int((~inside).sum()), 3))
    assert phi.robustness_trace(Signal(z, 1.0, s.exogenous))[0] == phi.robustness_trace(s)[0]


@pytest.mark.parametrize("n", [1, 3])
def test_a_predicate_reading_the_whole_state_needs_a_q_of_its_size(n):
    # BallDistance([0, 0], r) without dims reads both components of a 2-D state: a 1x1 or 3x3 Q
    # weighs another space, so no Lipschitz constant w.r.t. it is meaningful.
    spec = Always(BallDistance([0.0, 0.0], 1.0), 0, 1)
    assert spec.lipschitz_bound(np.eye(2)).constant == 1.0  # the Euclidean case, Lemma 1
    with pytest.raises(SpecificationError, match=f"reads all 2 state components, but Q is {n}x{n}"):
        spec.lipschitz_bound(np.eye(n))
