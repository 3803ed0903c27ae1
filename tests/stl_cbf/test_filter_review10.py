"""Regressions from the issue-10 new-user review (filter, barrier, dynamics, tube, bundle side)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    BoxInputSet,
    FilterStatus,
    HalfspaceBarrier,
    PolytopeInputSet,
    SafetyFilter,
    SingleIntegrator,
    Unicycle,
    WheelSpeedLimit,
)
from stl_cbf.filter_backends.active_set import solve_projection, solve_projection_lists
from stl_cbf.multi_filter import RELAX_MARGIN, RELAX_PENALTY

# ------------------------------------------------------------ 1: the active set never cycles


def test_the_reviewers_three_conflicting_halfspaces_are_relaxed():
    # review finding 1: three hard rows with no common point raised "no answer after 200 steps".
    bars = [
        HalfspaceBarrier([-1.4, -0.6], -1.9),
        HalfspaceBarrier([1.0, -0.7], -0.4),
        HalfspaceBarrier([0.1, 0.4], 2.1),
    ]
    result = SafetyFilter(SingleIntegrator(2), bars).filter([-1.0, -0.1], 0.0, [0.7, -0.6])
    assert result.status is FilterStatus.RELAXED
    # the three normalized rows miss by the same amount (phase 1's shared slack t is tight on
    # all three: 3 rows, 3 unknowns u0, u1, t); t = 1.12506... agrees with the numpy-array
    # solver below, which never re-adds an active row
    slacks = [c.slack for c in result.constraints]
    assert max(slacks) - min(slacks) < 1e-5 and all(c.active for c in result.constraints)


def test_phase_one_of_the_reviewers_case_agrees_with_the_array_solver():
    # The phase-1 data of the case above (rows -a_i with the shared slack column -1/sqrt(1e6)):
    # the plain-float solver re-picked an active row (its slack rounded a few ulps below -tol)
    # and added it twice. Both solvers now give the KKT point: y = -G^T lam, lam >= 0, tight rows.
    G = [
        [0.91914503, 0.3939193, -0.001],
        [-0.81923192, 0.57346234, -0.001],
        [-0.24253563, -0.9701425, -0.001],
    ]
    r = [1.79889813, 0.48334683, -5.84510856]
    y_list = np.array(solve_projection_lists(G, r))
    y, lam, active = solve_projection(np.array(G), np.array(r))
    np.testing.assert_allclose(y_list, y, rtol=1e-9)
    assert sorted(active) == [0, 1, 2] and np.all(lam >= 0)
    np.testing.assert_allclose(-np.array(G).T @ lam, y, rtol=1e-9)
    np.testing.assert_allclose(np.array(G) @ y, r, atol=1e-9)


def _violation_cost(filt: SafetyFilter, x: list, t: float, w: np.ndarray, u: np.ndarray) -> float:
    """Phase 1's objective at u: M max(0, largest normalized violation)^2 + ||u - w||_R^2 with
    M = relax_penalty (the best effort minimizes it over U, up to RELAX_MARGIN)."""
    viol = 0.0
    for _, base, lg, norm in filt._rows(x, t):
        if norm > filt.degenerate_tol:
            viol = max(viol, -(base + float(np.dot(lg, u))) / norm)
    d = u - w
    return RELAX_PENALTY * viol**2 + float(d @ filt.R @ d)


@settings(max_examples=150)
@given(seed=st.integers(0, 2**32 - 1), unicycle=st.booleans(), weighted=st.booleans())
def test_random_infeasible_problems_give_the_best_effort_never_an_exception(
    seed, unicycle, weighted
):
    # Random hard halfspace rows (2-5) and input limits; before the fix 29 of 3000 such
    # unicycle calls and 25 of 2000 double-integrator calls raised RuntimeError. The answer must
    # be in U, RELAXED when no input meets every row, and (the best effort's definition) no point
    # of U may have a smaller phase-1 cost: checked against the vertices of U and against
    # Clarabel's solution of the same phase-1 problem (cvxpy), each with a relative slack of
    # 1e-5 (phase 2 moves u1 by at most RELAX_MARGIN per row: a change of 2 M t RELAX_MARGIN).
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(seed)
    if unicycle:
        dyn, U = Unicycle(), BoxInputSet.paper() & WheelSpeedLimit()
        x = [*rng.uniform(-1, 1, 2), float(rng.uniform(-np.pi, np.pi))]
    else:
        dyn = SingleIntegrator(2)
        A = rng.normal(size=(3, 2))
        U = PolytopeInputSet(
            np.vstack([A, np.eye(2), -np.eye(2)]),
            np.r_[np.abs(rng.normal(size=3)) + 0.5, 1.5 * np.ones(4)],
        )
        x = list(rng.uniform(-1, 1, 2))
    bars = [
        HalfspaceBarrier(rng.normal(size=2), float(rng.normal()), alpha=float(rng.uniform(0.5, 3)))
        for _ in range(int(rng.integers(2, 6)))
    ]
    R = list(rng.uniform(0.1, 3, 2)) if weighted else None
    w = rng.uniform(-0.5, 0.5, 2)
    filt = SafetyFilter(dyn, bars, input_set=U, R=R)
    result = filt.filter(x, 0.0, w)
    assert np.all(np.isfinite(result.u)) and U.contains(result.u, tol=1e-9)
    cost = _violation_cost(filt, x, 0.0, w, result.u)
    rows = [row for row in filt._rows(x, 0.0) if row[3] > filt.degenerate_tol]
    a = np.array([lg for _, _, lg, _ in rows]) / np.array([n for *_, n in rows])[:, None]
    c = np.array([-b / n for _, b, _, n in rows])
    An, bn = U.irredundant()
    u, s = cp.Variable(2), cp.Variable()
    cp.Problem(
        cp.Minimize(RELAX_PENALTY * s**2 + cp.quad_form(u - w, filt.R)),
        [a @ u + s >= c, An @ u <= bn],
    ).solve(solver=cp.CLARABEL)
    refs = list(U.vertices) + ([np.asarray(u.value)] if u.value is not None else [])
    for ref in refs:
        ref_cost = _violation_cost(filt, x, 0.0, w, np.asarray(ref))
        assert cost <= ref_cost * (1 + 1e-5) + 4 * RELAX_PENALTY * RELAX_MARGIN
    assert all(math.isfinite(r.slack) and math.isfinite(r.value) for r in result.constraints)


# ------------------------------------------- 2, 3: interior-point answers are checked or replaced


def _tube():
    from stl_cbf import ExpertTube

    k = np.arange(41)[:, None] * 0.25
    expert = np.hstack([0.1 * k, 0 * k, 0 * k])
    return ExpertTube(expert, dt=0.25, rho=0.1, lipschitz=1.0, Q=[1, 1, 0])


@pytest.mark.parametrize("backend", ["cvxopt", "cvxpy"])
def test_a_box_1e8_wide_gives_the_exact_answer_or_says_fallback(backend):
    # review finding 2: cvxopt returned u = (-78.03, 0), status OK, fallback False. The exact
    # answer (numpy, and by hand: the tube row alone is active, u0 = 0.15) is (0.15, 0).
    from stl_cbf import DiscBarrier, TubeBarrier

    pytest.importorskip(backend)
    U = BoxInputSet([-1e8, -1e8], [1e8, 1e8])
    bars = [TubeBarrier(_tube()), DiscBarrier([0.3, 0.08], 0.05)]
    args = ([0.1, 0.05, np.pi / 2], 1.0, [0.2, 0.0])
    exact = SafetyFilter(Unicycle(), bars, input_set=U, R=[1.0, 0.1]).filter(*args)
    got = SafetyFilter(Unicycle(), bars, input_set=U, R=[1.0, 0.1], backend=backend).filter(*args)
    np.testing.assert_allclose(exact.u, [0.15, 0.0], atol=1e-12)
    assert np.max(np.abs(got.u - exact.u)) <= 1e-6 or got.fallback
    if got.fallback:
        assert got.backend == "numpy" and np.array_equal(got.u, exact.u)


@pytest.mark.parametrize(
    "box",
    [
        BoxInputSet([0.1, 0.0], [0.1 + 1e-9, 1e-9]),
        BoxInputSet([1e6, 1e6], [1e6 + 1, 1e6 + 1]),
        BoxInputSet([-1e5, -1e5], [1e5, 1e5]),
    ],
)
def test_clarabel_without_solved_at_construction_falls_back_never_raises(box):
    # review finding 3: CBFFilter(..., backend="cvxpy") raised BackendSolveError ("AlmostSolved",
    # "InsufficientProgress") from construction's fast-path check. Now it is built, and each call
    # gives the closed form's answer (fallback=True) or agrees with it.
    from stl_cbf import CBFFilter

    pytest.importorskip("cvxpy")
    args = ([0.1, 0.05, np.pi / 2], 1.0, [0.2, 0.0], _tube())
    exact = CBFFilter(Unicycle(), input_set=box, mode="qp").filter_tube(*args)
    got = CBFFilter(Unicycle(), input_set=box, mode="qp", backend="cvxpy").filter_tube(*args)
    assert got.status is exact.status
    if got.fallback:
        assert got.backend == "closed_form" and np.array_equal(got.u, exact.u)
    else:
        np.testing.assert_allclose(got.u, exact.u, atol=1e-6)


def test_a_fast_path_that_cannot_be_checked_is_not_used():
    # the box at 1e6: Clarabel solves none of the 5 check points of 'qp', so every call goes
    # through problem.solve (whose failures fall back); the 1e5 box is checked at a later point
    from stl_cbf.filter_backends import make_backend

    pytest.importorskip("cvxpy")
    assert make_backend("cvxpy", 2, BoxInputSet([1e6, 1e6], [1e6 + 1, 1e6 + 1])).fast is False
    assert make_backend("cvxpy", 2, BoxInputSet([-1e5, -1e5], [1e5, 1e5])).fast is True


# ------------------------------------------- 4, 5, 16: switches, HighOrderBarrier, penalty


@pytest.mark.parametrize("bad", ["no", 1, 0, None, 1.0, "False"])
def test_switches_accept_only_bools(bad):
    # review finding 4: DiscBarrier(inside="no").inside was True (bool("no")); ExpertTube
    # (degenerate="no") silenced the warning; Unicycle(wrap_angle="no") wrapped.
    from stl_cbf import DiscBarrier, ExpertTube, TubeError
    from stl_cbf.errors import FilterError

    with pytest.raises(FilterError, match=rf"inside = {bad!r}: pass True or False"):
        DiscBarrier([0, 0], 0.1, inside=bad)
    with pytest.raises(FilterError, match=rf"wrap_angle = {bad!r}: pass True or False"):
        Unicycle(wrap_angle=bad)
    with pytest.raises(TubeError, match=rf"degenerate = {bad!r}: pass True or False"):
        ExpertTube(np.zeros((3, 2)), dt=0.1, rho=0.0, lipschitz=1.0, degenerate=bad)


def test_switches_take_numpy_bools():
    from stl_cbf import DiscBarrier

    assert DiscBarrier([0, 0], 0.1, inside=np.bool_(True)).inside is True
    assert Unicycle(wrap_angle=np.bool_(False)).wrap_angle is False


def test_high_order_barrier_refuses_other_dynamics_and_names_them():
    # review finding 5: on SingleIntegrator(4) it read x[2:4] as velocities and returned a command
    from stl_cbf import DiscBarrier, DoubleIntegrator, HighOrderBarrier
    from stl_cbf.errors import FilterError

    hocbf = HighOrderBarrier(DiscBarrier([1, 0], 0.3), alpha1=1.0)
    for dynamics in (SingleIntegrator(4), Unicycle()):
        with pytest.raises(
            FilterError, match=r"needs DoubleIntegrator dynamics.*" + re.escape(repr(dynamics))
        ):
            SafetyFilter(dynamics, [hocbf])
    offset = HighOrderBarrier(DiscBarrier([1, 0], 0.3), velocity_offset=3)
    with pytest.raises(FilterError, match=r"velocity_offset = 3: DoubleIntegrator\(d=2\)"):
        SafetyFilter(DoubleIntegrator(2), [offset])
    SafetyFilter(DoubleIntegrator(2), [hocbf])  # its own dynamics: accepted


def test_high_order_barrier_refuses_the_inner_barriers_soft_and_alpha():
    # review finding 5: DiscBarrier(..., soft=True) inside was filtered as hard, its alpha unused
    from stl_cbf import DiscBarrier, HighOrderBarrier, TubeBarrier
    from stl_cbf.errors import FilterError

    with pytest.raises(FilterError, match=r"is soft: .* pass soft=True \(and penalty\) to the"):
        HighOrderBarrier(DiscBarrier([1, 0], 0.3, soft=True))
    with pytest.raises(FilterError, match=r"alpha=3.0\) has its own alpha"):
        HighOrderBarrier(DiscBarrier([1, 0], 0.3, alpha=3.0))
    with pytest.raises(FilterError, match=r"has its own alpha"):
        HighOrderBarrier(DiscBarrier([1, 0], 0.3, alpha=lambda h: h**3))
    # the class defaults (1.0; a tube's 2.0, the paper's) are no choice of the user's: accepted
    HighOrderBarrier(TubeBarrier(_tube(), coords=(0, 1, 2)))
    soft = HighOrderBarrier(DiscBarrier([1, 0], 0.3), soft=True, penalty=7.0)
    assert soft.soft and soft.penalty == 7.0


def test_penalty_on_a_hard_barrier_is_refused():
    # review finding 16: penalty= without soft=True was silently ignored
    from stl_cbf.errors import FilterError

    with pytest.raises(FilterError, match=r"penalty = 5.0 on a hard barrier"):
        HalfspaceBarrier([1.0, 0.0], 0.0, penalty=5.0)
    assert HalfspaceBarrier([1.0, 0.0], 0.0, soft=True, penalty=5.0).penalty == 5.0


# ------------------------------------------------------------ 14, 16: boxes of many inputs


def test_a_box_of_40_inputs_is_built_and_filters_at_once():
    # review finding 14: BoxInputSet enumerated C(2n, n) row subsets (n = 13: > 10 min). By
    # hand: the row sum(u) >= 0 at x = 0 (h = 0) from u_nom = -2 (1, ..., 1) projects to u = 0,
    # inside the box [-1, 1]^40.
    import time

    n = 40
    start = time.perf_counter()
    box = BoxInputSet(-np.ones(n), np.ones(n))
    row = HalfspaceBarrier(np.ones(n), 0.0, coords=tuple(range(n)))
    result = SafetyFilter(SingleIntegrator(n), [row], input_set=box).filter(
        np.zeros(n), 0.0, -2 * np.ones(n)
    )
    assert time.perf_counter() - start < 5.0  # a bound against the hang, not a speed figure
    np.testing.assert_allclose(result.u, np.zeros(n), atol=1e-12)
    assert result.status is FilterStatus.OK
    assert box.support(np.r_[1.0, -2.0, np.zeros(n - 2)]) == 3.0  # 1 * 1 + (-2) * (-1)
    np.testing.assert_array_equal(box.project(np.r_[5.0, -0.5, np.zeros(n - 2)])[:2], [1.0, -0.5])


def test_box_vertices_on_request_and_refused_above_the_limit():
    from stl_cbf.errors import FilterError

    corners = BoxInputSet([0, 0, 0], [1, 2, 3]).vertices
    assert corners.shape == (8, 3) and {tuple(c) for c in corners} == {
        (a, b, c) for a in (0.0, 1.0) for b in (0.0, 2.0) for c in (0.0, 3.0)
    }
    with pytest.raises(FilterError, match=r"has 2\^17 vertices; listing them is refused"):
        _ = BoxInputSet(np.zeros(17), np.ones(17)).vertices


def test_an_empty_box_names_its_bounds_not_a_matrix():
    # review finding 16: BoxInputSet([], []) complained about "A has shape (0, 0)"
    from stl_cbf.errors import FilterError

    with pytest.raises(FilterError, match=r"lower and upper are empty"):
        BoxInputSet([], [])


# ------------------------------------------------------------ 8, 13: tube time


@pytest.mark.parametrize("bad", ["1", True, 1j, None, [1.0], np.array([1.0])])
def test_tube_time_must_be_a_real_number(bad):
    # review finding 8: tube.value(x, "1") and (x, True) returned -0.8; 1j, None, [1.0] raised
    # a bare TypeError; CBFFilter.filter_tube(x, "1", ...) returned a command
    from stl_cbf import CBFFilter, TubeError

    tube = _tube()
    match = r"t = " + re.escape(repr(bad)) + r": the tube time must be a real number"
    for call in (
        lambda: tube.value([1, 0, 0], bad),
        lambda: tube.evaluate_floats([1, 0, 0], bad),
        lambda: CBFFilter(Unicycle()).filter_tube([0, 0.05, 0], bad, [0.1, 0], tube),
    ):
        with pytest.raises(TubeError, match=match):
            call()
    # real numbers of any type still work: h at x = (1, 0, 0), t = 1 is rho^2 - L^2 |x - s(1)|^2
    # = 0.01 - (1 - 0.1)^2 = -0.8 (s(1) = (0.1, 0, 0): sample k = 4 of 0.025 k)
    assert tube.value([1, 0, 0], np.float32(1.0)) == pytest.approx(-0.8)
    assert tube.value([1, 0, 0], np.int64(1)) == pytest.approx(-0.8)


def test_a_tube_barrier_before_its_t0_names_t_and_t0():
    # review finding 13: "TubeError t = -4.0: tube time must be >= 0" named neither t nor t0
    from stl_cbf import TubeBarrier, TubeError

    filt = SafetyFilter(SingleIntegrator(3), [TubeBarrier(_tube(), t0=5.0)])
    with pytest.raises(TubeError, match=r"filter time t = 1.0 with t0 = 5.0 is tube time t - t0"):
        filt.filter([0.0, 0.0, 0.0], 1.0, [0.1, 0.0, 0.0])


# ------------------------------------------------------------ 11: docs/filter.md's claim


def test_one_hard_row_relaxes_like_the_cbf_filter_within_the_stated_bound():
    # docs/filter.md: SafetyFilter with one hard row gives CBFFilter's best effort up to phase
    # 1's penalty: a . u1 >= m* - D^2 / (2 M t*), and over these 300 calls (the review's cf.py,
    # seed 3, mode "qp") the two differ by at most 4e-8 input units (measured 3.4e-8; before the
    # active-set fix 1.1e-4, from rows added twice in phase 1).
    from stl_cbf import CBFFilter, TubeBarrier

    rng = np.random.default_rng(3)
    tube = _tube()
    U = BoxInputSet.paper() & WheelSpeedLimit()
    old = CBFFilter(Unicycle(), input_set=U, mode="qp")
    new = SafetyFilter(Unicycle(), [TubeBarrier(tube)], input_set=U)
    worst, relaxed = 0.0, 0
    for _ in range(300):
        t = float(rng.uniform(0, 10))
        s, _ = tube.reference(t)
        x = s + np.r_[rng.normal(scale=0.1, size=2), rng.uniform(-np.pi, np.pi)]
        w = rng.uniform(-0.4, 0.4, 2)
        a, b = old.filter_tube(x, t, w, tube), new.filter(x, t, w)
        worst = max(worst, float(np.max(np.abs(a.u - b.u))))
        if b.status is FilterStatus.RELAXED:
            relaxed += 1
            _, base, lg, norm = new._rows(x.tolist(), t)[0]
            unit = np.array(lg) / norm
            best = U.support(unit)
            t_star = -base / norm - best
            D2 = max(float((v - w) @ (v - w)) for v in U.vertices)  # >= D^2 (R = I)
            bound = RELAX_MARGIN + D2 / (2 * RELAX_PENALTY * t_star) + 1e-12
            assert float(unit @ b.u) >= best - bound
    assert relaxed > 50  # the claim is exercised (the measured count is printed on failure)
    assert worst <= 4e-8, worst


# ------------------------------------------------------------ 9, 16: user callables, lengths


@pytest.mark.parametrize(
    "grad, shown",
    [(["a", 0], "['a', 0]"), ([True, False], "[True, False]"), (np.zeros((2, 1)), "shape (2, 1)")],
)
def test_function_barrier_gradient_of_the_wrong_kind_is_refused(grad, shown):
    # review finding 9: strings gave a bare ValueError; bools and a (2, 1) column were accepted
    from stl_cbf import FunctionBarrier
    from stl_cbf.errors import FilterError

    barrier = FunctionBarrier(lambda x, t: 1.0, lambda x, t: grad, name="user")
    with pytest.raises(FilterError, match=r"(?s)user: grad\(x, t\) = .*" + re.escape(shown)):
        SafetyFilter(SingleIntegrator(2), [barrier]).filter([0.0, 0.0], 0.0, [0.0, 0.0])


def test_dynamics_refuse_wrong_lengths_and_complex_outputs():
    # review finding 16: DoubleIntegrator(2).lie_derivatives(zeros(3), zeros(4)) raised a bare
    # IndexError; a complex g gave only a ComplexWarning and its real part was used
    from stl_cbf import ControlAffine, DoubleIntegrator
    from stl_cbf.errors import FilterError

    with pytest.raises(FilterError, match=r"x has 3 entries and dh_dx has 4; .* n = 4"):
        DoubleIntegrator(2).lie_derivatives(np.zeros(3), np.zeros(4))
    with pytest.raises(FilterError, match=r"x has 2 entries and dh_dx has 3; .* n = 2"):
        SingleIntegrator(2).lie_derivatives(np.zeros(2), np.zeros(3))
    complex_g = ControlAffine(lambda x: np.zeros(2), lambda x: 1j * np.eye(2), 2, 2)
    with pytest.raises(
        FilterError, match=r"(?s)g\(x\) = .*expected real numbers, got dtype complex"
    ):
        complex_g.g(np.zeros(2))
    # by hand: DoubleIntegrator(1), x = (p, v) = (0, 3), dh/dx = (2, 5): L_f h = 2 * 3, L_g h = 5
    assert DoubleIntegrator(1).lie_derivatives(np.array([0.0, 3.0]), np.array([2.0, 5.0])) == (
        6.0,
        (5.0,),
    )


def test_an_ok_result_holds_every_hard_row_to_the_documented_tolerance():
    # review finding 16 / docs/filter.md: an active row may show value = -2.8e-17 (rounding);
    # the documented guarantee of status OK is value >= -FEASIBILITY_TOL ||L_g h|| per hard row
    from stl_cbf.safety_filter import FEASIBILITY_TOL

    rng = np.random.default_rng(7)
    for _ in range(200):
        bars = [HalfspaceBarrier(rng.normal(size=2), float(rng.normal())) for _ in range(3)]
        filt = SafetyFilter(SingleIntegrator(2), bars, input_set=BoxInputSet([-2, -2], [2, 2]))
        x = list(rng.uniform(-1, 1, 2))
        result = filt.filter(x, 0.0, list(rng.uniform(-1, 1, 2)))
        if result.status is FilterStatus.OK:
            for report, (*_, norm) in zip(result.constraints, filt._rows(x, 0.0), strict=True):
                assert report.value >= -FEASIBILITY_TOL * norm
