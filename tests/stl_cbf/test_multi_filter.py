"""SafetyFilter: several CBFs, R-weighted cost, soft rows, statuses, backends, validation.

Hand values are small QPs solved by hand with their KKT conditions (stated at each test); the
backends are compared with each other and with a brute-force enumeration of active sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    ActiveSetError,
    BoxInputSet,
    CBFFilter,
    DiscBarrier,
    ExpertTube,
    FilterError,
    FilterStatus,
    FunctionBarrier,
    HalfspaceBarrier,
    PairwiseDistanceBarrier,
    SafetyFilter,
    SingleIntegrator,
    TubeBarrier,
    Unicycle,
    WheelSpeedLimit,
)
from stl_cbf.input_sets import enumerate_active_sets
from stl_cbf.multi_filter import RELAX_MARGIN

BACKENDS = ("numpy", "cvxopt", "cvxpy")
HEXAGON = BoxInputSet.paper() & WheelSpeedLimit()
Q_PAPER = np.diag([1.0, 1.0, 0.0])  # Eq. (29)


def halfspace(normal, offset, **kwargs):
    return HalfspaceBarrier(normal, offset, **kwargs)


# ------------------------------------------------------------------------------- hand values
@pytest.mark.parametrize("backend", BACKENDS)
def test_weighted_cost_by_hand(backend):
    # h = x0 + x1 - 1 at x = 0: h = -1, alpha = 1, so the row is u0 + u1 >= 1. u_nom = 0 and
    # R = diag(1, 4): min u0^2 + 4 u1^2 s.t. u0 + u1 >= 1. KKT: 2 u0 = lam, 8 u1 = lam, tight:
    # u = (0.8, 0.2), lam = 1.6 >= 0.
    filt = SafetyFilter(
        SingleIntegrator(2), [halfspace([1, 1], 1, name="h")], R=[1.0, 4.0], backend=backend
    )
    result = filt.filter([0.0, 0.0], 0.0, [0.0, 0.0])
    np.testing.assert_allclose(result.u, [0.8, 0.2], atol=1e-9)
    assert result.status is FilterStatus.OK and not result.fallback
    report = result["h"]
    assert report.h == -1.0 and report.active and report.value == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_rows_and_a_box_by_hand(backend):
    # rows u0 >= 0 (h = x0) and u1 >= 0 (h = x1) at x = 0, U = [-1, 0.5]^2, u_nom = (-1, 2):
    # the projection of u_nom onto {u0 >= 0, u1 >= 0, u <= 0.5} is (0, 0.5): row 1 and u1 <= 0.5
    # active (KKT: u - u_nom = (1, -1.5) = 1 * (1, 0) + 1.5 * (0, -1), multipliers 1, 1.5).
    filt = SafetyFilter(
        SingleIntegrator(2),
        [halfspace([1, 0], 0, name="a"), halfspace([0, 1], 0, name="b")],
        input_set=BoxInputSet([-1, -1], [0.5, 0.5]),
        backend=backend,
    )
    result = filt.filter([0.0, 0.0], 0.0, [-1.0, 2.0])
    np.testing.assert_allclose(result.u, [0.0, 0.5], atol=1e-9)
    assert result.status is FilterStatus.OK
    assert result["a"].active and not result["b"].active
    assert result["b"].value == pytest.approx(0.5)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("penalty", [1.0, 10.0])
def test_soft_row_slack_by_hand(backend, penalty):
    # soft row u0 + u1 + delta >= 1 (as above, R = I): min u0^2 + u1^2 + pi delta^2. By symmetry
    # u0 = u1 = a, delta = 1 - 2 a, d/da [2 a^2 + pi (1 - 2 a)^2] = 0: a = pi / (1 + 2 pi).
    filt = SafetyFilter(
        SingleIntegrator(2),
        [halfspace([1, 1], 1, soft=True, penalty=penalty, name="h")],
        backend=backend,
    )
    result = filt.filter([0.0, 0.0], 0.0, [0.0, 0.0])
    a = penalty / (1 + 2 * penalty)
    np.testing.assert_allclose(result.u, [a, a], atol=1e-9)
    assert result.status is FilterStatus.SOFTENED
    assert result["h"].slack == pytest.approx(1 - 2 * a, abs=1e-9)
    assert result["h"].value == pytest.approx(2 * a - 1, abs=1e-9) and result["h"].soft


@pytest.mark.parametrize("backend", BACKENDS)
def test_conflicting_hard_rows_are_relaxed_by_hand(backend):
    # rows u0 >= 1 (h = x0 - 1 at x0 = 0, alpha = 1) and -u0 >= 0 (h = -x0). No u satisfies both.
    # Phase 1: min M t^2 + u0^2 + (u1 - 0.3)^2, t >= max(1 - u0, u0): for u0 < 0.5 the cost
    # M (1 - u0)^2 + u0^2 falls with u0, for u0 > 0.5 M u0^2 + u0^2 rises: u_1 = (0.5, 0.3).
    # Phase 2: levels min(c_i, a_i . u_1) - mu: 0.5 - mu <= u0 <= 0.5 + mu; nearest u_nom = (0, 0.3)
    # is u = (0.5 - mu, 0.3); the rows miss by 0.5 + mu and 0.5 - mu.
    filt = SafetyFilter(
        SingleIntegrator(2),
        [halfspace([1, 0], 1, name="up"), halfspace([-1, 0], 0, name="down")],
        backend=backend,
    )
    result = filt.filter([0.0, 0.0], 0.0, [0.0, 0.3])
    np.testing.assert_allclose(result.u, [0.5 - RELAX_MARGIN, 0.3], atol=1e-9)
    assert result.status is FilterStatus.RELAXED
    assert result["up"].slack == pytest.approx(0.5 + RELAX_MARGIN, abs=1e-9)
    assert result["down"].slack == pytest.approx(0.5 - RELAX_MARGIN, abs=1e-9)


def test_one_infeasible_row_relaxes_like_the_cbf_filter():
    # one hard row that U cannot meet: u0 >= 0.5 (h = x0 - 0.25 at 0, alpha = 2) in the box
    # [-0.2, 0.2] x [-1, 1]. CBFFilter: the point of U nearest u_nom within 1e-6 of the face
    # u0 = 0.2; SafetyFilter phase 1 (shared slack, penalty M) reaches u0 = 0.2 exactly too.
    box = BoxInputSet([-0.2, -1.0], [0.2, 1.0])
    args = ([0.0, 0.0], 0.0, [0.0, 0.7])
    new = SafetyFilter(SingleIntegrator(2), [halfspace([1, 0], 0.25, alpha=2.0)], input_set=box)
    old = CBFFilter(SingleIntegrator(2), input_set=box, mode="qp")
    legacy = old.filter([0.0, 0.0], [0.0, 0.7], -0.25, [1.0, 0.0], 0.0)
    result = new.filter(*args)
    assert result.status is legacy.status is FilterStatus.RELAXED
    np.testing.assert_allclose(result.u, legacy.u, atol=1e-9)
    np.testing.assert_allclose(result.u, [0.2 - RELAX_MARGIN, 0.7], atol=1e-9)


def test_degenerate_rows_say_uncontrolled_or_relaxed():
    # Unicycle heading (0, 1) at x = (1, 0) with a disc at the origin: dh/dp = 2 (1, 0) is
    # perpendicular to the heading and dh/dtheta = 0: L_g h = 0. h = 1 - 0.25 > 0: the row holds
    # (0 >= -alpha(h)) but the filter cannot act: UNCONTROLLED.
    disc = DiscBarrier([0.0, 0.0], 0.5, name="disc")
    filt = SafetyFilter(Unicycle(), [disc])
    result = filt.filter([1.0, 0.0, math.pi / 2], 0.0, [0.2, 0.1])
    assert result.status is FilterStatus.UNCONTROLLED and result["disc"].degenerate
    np.testing.assert_array_equal(result.u, [0.2, 0.1])
    # inside the disc (h < 0) the same geometry cannot be helped: RELAXED
    disc.move([0.9, -0.5])  # e = (0.1, 0.5): dh/dp = (0.2, 1.0), heading (0, 1): not degenerate
    assert not filt.filter([1.0, 0.0, 0.0], 0.0, [0.2, 0.1])["disc"].degenerate
    disc.move([1.0, 0.0])  # on the centre: dh/dp = 0, h = -0.25, alpha(h) < 0
    result = filt.filter([1.0, 0.0, 0.0], 0.0, [0.2, 0.1])
    assert result.status is FilterStatus.RELAXED and result["disc"].value < 0


def test_on_the_expert_the_tube_row_is_uncontrolled():
    tube = ExpertTube(np.zeros((3, 3)), dt=0.1, rho=0.2, lipschitz=1.0, Q=Q_PAPER)
    result = SafetyFilter(Unicycle(), [TubeBarrier(tube)]).filter(np.zeros(3), 0.0, [0.1, 0.0])
    assert result.status is FilterStatus.UNCONTROLLED
    assert result.constraints[0].h == pytest.approx(0.04)


def test_project_mode_reports_clipping():
    # row u0 + u1 >= 0.5, U = [-0.2, 0.2] x [-1, 1], u_nom = 0 (test_filter.py's hand case):
    # QP without U: (0.25, 0.25); projected: (0.2, 0.25), row value -0.05: CLIPPED.
    filt = SafetyFilter(
        SingleIntegrator(2),
        [halfspace([1, 1], 0.25, alpha=2.0)],  # h = -0.25 at 0, alpha(h) = -0.5
        input_set=BoxInputSet([-0.2, -1.0], [0.2, 1.0]),
        mode="project",
    )
    result = filt.filter([0.0, 0.0], 0.0, [0.0, 0.0])
    np.testing.assert_allclose(result.u, [0.2, 0.25])
    assert result.status is FilterStatus.CLIPPED
    assert result.constraints[0].value == pytest.approx(-0.05)


# ------------------------------------------------------- one tube: the CBFFilter's closed form
def _tube(rho=0.1):
    k = np.arange(41)[:, None] * 0.25
    values = np.hstack([0.1 * k, 0.02 * k, np.zeros_like(k)])
    return ExpertTube(values, dt=0.25, rho=rho, lipschitz=1.0, Q=Q_PAPER)


@settings(max_examples=60)
@given(
    t=st.floats(0.0, 10.0),
    radius=st.floats(0.0, 0.15),
    phi=st.floats(-math.pi, math.pi),
    theta=st.floats(-3.0, 3.0),
    v=st.floats(-0.3, 0.3),
    omega=st.floats(-2.0, 2.0),
    mode=st.sampled_from(["qp", "project"]),
)
def test_one_tube_equals_the_cbf_filter(t, radius, phi, theta, v, omega, mode):
    tube = _tube()
    s, _ = tube.reference(t)
    x = np.array([s[0] + radius * math.cos(phi), s[1] + radius * math.sin(phi), theta])
    legacy = CBFFilter(Unicycle(), input_set=HEXAGON, mode=mode).filter_tube(x, t, [v, omega], tube)
    new = SafetyFilter(Unicycle(), [TubeBarrier(tube)], input_set=HEXAGON, mode=mode).filter(
        x, t, [v, omega]
    )
    if legacy.status is FilterStatus.RELAXED or legacy.degenerate:
        return  # the best efforts differ by definition (module docstrings)
    np.testing.assert_allclose(new.u, legacy.u, atol=1e-12)
    assert new.status is legacy.status


# --------------------------------------------------------------- backends agree (hypothesis)
SI_BARRIERS = [
    halfspace([1.0, 0.0], 0.0, name="h0"),
    halfspace([0.0, 1.0], 0.0, alpha=3.0, name="h1"),
    halfspace([1.0, 1.0], 0.0, soft=True, penalty=5.0, name="s2"),
    halfspace([1.0, -1.0], 0.0, alpha=0.5, name="h3"),
]
SI_FILTERS = {
    b: SafetyFilter(
        SingleIntegrator(2),
        SI_BARRIERS,
        input_set=BoxInputSet([-1.0, -0.5], [1.0, 2.0]),
        R=[[2.0, 0.5], [0.5, 1.0]],
        backend=b,
    )
    for b in BACKENDS
}
TUBE_BARRIER = TubeBarrier(_tube(), name="tube")
DISCS = [DiscBarrier([0.3 + 0.3 * i, 0.1], 0.05, name=f"disc{i}") for i in range(4)]
UNI_FILTERS = {
    b: SafetyFilter(Unicycle(), [TUBE_BARRIER, *DISCS], input_set=HEXAGON, R=[1.0, 0.1], backend=b)
    for b in BACKENDS
}
#: R = I: the numpy backend's planar path (U's polygon clipped by the rows)
UNI_FILTERS_I = {
    b: SafetyFilter(Unicycle(), [TUBE_BARRIER, *DISCS], input_set=HEXAGON, backend=b)
    for b in BACKENDS
}
FAMILIES = {"R": UNI_FILTERS, "I": UNI_FILTERS_I}
coordinate = st.floats(-2.0, 2.0)


def _agree(results):
    # ``fallback`` is allowed (coincident discs give repeated rows, on which an interior-point
    # solver may stall or end off the optimum): it means the backend's answer was replaced by
    # the exact numpy solver's, so the result then names the numpy backend, the numpy backend
    # itself never falls back, and the answer agrees to 1e-6 with the same status either way.
    reference = results["cvxpy"]
    assert not results["numpy"].fallback
    for name, result in results.items():
        assert result.backend == ("numpy" if result.fallback else name), name
        assert result.status is reference.status, name
        np.testing.assert_allclose(result.u, reference.u, atol=1e-6, rtol=0, err_msg=name)
        for mine, theirs in zip(result.constraints, reference.constraints, strict=True):
            assert mine.value == pytest.approx(theirs.value, abs=1e-5)


@settings(max_examples=60)
@given(
    normals=st.lists(st.tuples(coordinate, coordinate), min_size=4, max_size=4),
    offsets=st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4),
    x=st.tuples(coordinate, coordinate),
    u_nominal=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
)
def test_backends_agree_on_random_halfspace_problems(normals, offsets, x, u_nominal):
    # feasible and infeasible (conflicting rows against the box): the same status and u
    for barrier, n, b in zip(SI_BARRIERS, normals, offsets, strict=True):
        if abs(n[0]) + abs(n[1]) < 1e-3:
            n = (1.0, 0.0)
        barrier.normal, barrier.offset = list(n), b
    results = {b: f.filter(list(x), 0.0, list(u_nominal)) for b, f in SI_FILTERS.items()}
    _agree(results)


@pytest.mark.parametrize("family", sorted(FAMILIES))
@settings(max_examples=40)
@given(
    t=st.floats(0.0, 10.0),
    offset=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
    theta=st.floats(-3.0, 3.0),
    centers=st.lists(st.tuples(coordinate, st.floats(-0.3, 0.3)), min_size=4, max_size=4),
    u_nominal=st.tuples(st.floats(-0.4, 0.4), st.floats(-3, 3)),
)
def test_backends_agree_on_the_unicycle_with_a_tube_and_four_discs(
    family, t, offset, theta, centers, u_nominal
):
    s, _ = TUBE_BARRIER.tube.reference(t)
    x = [s[0] + offset[0], s[1] + offset[1], theta]
    for disc, c in zip(DISCS, centers, strict=True):
        disc.move(list(c))
    results = {b: f.filter(x, t, list(u_nominal)) for b, f in FAMILIES[family].items()}
    _agree(results)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_backends_agree_on_coincident_discs_and_a_forced_fallback(family, monkeypatch):
    # four discs at one centre repeat one row four times; the state is 3 cm from it inside
    # the 5 cm radius (h < 0), so every row is violated at u_nom and the rows decide u
    s, _ = TUBE_BARRIER.tube.reference(2.0)
    x = [s[0] + 0.01, s[1] + 0.02, 0.4]
    for disc in DISCS:
        disc.move([s[0] + 0.01, s[1] + 0.05])
    results = {b: f.filter(x, 2.0, [0.2, 0.5]) for b, f in FAMILIES[family].items()}
    _agree(results)
    # a numerical backend that fails: the exact active-set answer, flagged and named (family
    # "I": the numpy backend answers from the polygon geometry instead, equal up to rounding)
    from stl_cbf.filter_backends import BackendSolveError

    def fail(data):
        raise BackendSolveError("forced")

    forced = FAMILIES[family]["cvxopt"]
    monkeypatch.setattr(forced, "_solve_backend", fail)
    result = forced.filter(x, 2.0, [0.2, 0.5])
    assert result.fallback and result.backend == "numpy"
    np.testing.assert_allclose(result.u, results["numpy"].u, atol=1e-12, rtol=0)
    _agree({**results, "cvxopt": result})


@settings(max_examples=100)
@given(
    rows=st.integers(1, 9),
    d=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
)
def test_exact_solver_equals_brute_force_enumeration(rows, d, seed):
    # min 1/2 ||y||^2 s.t. G y <= r: the dual active-set answer is the KKT point that the
    # enumeration of every active set finds (or both say infeasible)
    from stl_cbf.filter_backends.active_set import solve_projection, solve_projection_lists

    rng = np.random.default_rng(seed)
    G = rng.normal(size=(rows, d))
    r = rng.normal(size=rows)
    reference = enumerate_active_sets(G, r, np.zeros(d))
    y, lam, _ = solve_projection(G, r)
    y_lists = solve_projection_lists(G.tolist(), r.tolist())
    if reference is None:
        assert y is None and y_lists is None
        return
    scale = 1.0 + float(np.max(np.abs(reference)))
    np.testing.assert_allclose(y, reference, atol=1e-9 * scale)
    np.testing.assert_allclose(y_lists, reference, atol=1e-9 * scale)
    # KKT: y = -G^T lam, lam >= 0, feasibility, complementary slackness
    np.testing.assert_allclose(y, -G.T @ lam, atol=1e-9 * scale)
    assert np.all(lam >= 0) and np.all(G @ y - r <= 1e-9 * scale)
    assert np.all(np.abs(lam * (G @ y - r)) <= 1e-8 * scale * (1 + np.max(lam)))


@given(
    rows=st.integers(1, 13),
    seed=st.integers(0, 2**32 - 1),
    flat=st.booleans(),
)
def test_exact_solver_3d_unrolled_equals_generic_loops_to_the_bit(rows, seed, flat):
    # d = 3 (the planar filter with one slack) has its own unrolled loop; it performs the same
    # floating-point operations in the same order as the generic loop, so the answers are equal
    # bit for bit (or both say infeasible); flat: a small third column like the phase-1 slack
    from stl_cbf.filter_backends.active_set import _projection_3, _projection_any

    rng = np.random.default_rng(seed)
    G = rng.normal(size=(rows, 3))
    if flat:
        G[:, 2] *= 1e-3
    r = rng.normal(size=rows)

    def outcome(solver):
        try:
            return solver(G.tolist(), r.tolist(), None, 200)
        except ActiveSetError as error:  # the step bound on a near-degenerate random problem
            return str(error)

    unrolled, generic = outcome(_projection_3), outcome(_projection_any)
    if isinstance(generic, str):
        assert unrolled == generic
    elif generic is None:
        assert unrolled is None
    else:
        assert unrolled is not None
        assert np.array(unrolled).tobytes() == np.array(generic).tobytes()


# ------------------------------------------------------------------------- built-in barriers
def test_built_in_barrier_values_and_gradients_by_hand():
    disc = DiscBarrier([1.0, 2.0], 0.5, velocity=[0.1, 0.0])
    # e = (0, -2) - (1, 2)... at x = (2, 2, 0): e = (1, 0): h = 1 - 0.25, grad (2, 0, 0),
    # dh/dt = -2 e . c_dot = -0.2
    assert disc.evaluate([2.0, 2.0, 0.0], 0.0) == (0.75, [2.0, 0.0, 0.0], -0.2)
    inside = DiscBarrier([0.0, 0.0], 1.0, inside=True)
    assert inside.evaluate([0.5, 0.0], 0.0) == (0.75, [-1.0, -0.0], -0.0)
    plane = HalfspaceBarrier([0.0, 2.0], 1.0, coords=(1, 2))
    assert plane.evaluate([9.0, 0.0, 1.0], 0.0) == (1.0, [0.0, 0.0, 2.0], 0.0)  # 2 * 1 - 1
    pair = PairwiseDistanceBarrier((0, 1), (2, 3), 1.0)
    # p_i - p_j = (3, 4): h = 25 - 1, grad (6, 8, -6, -8)
    assert pair.evaluate([3.0, 4.0, 0.0, 0.0], 0.0) == (24.0, [6.0, 8.0, -6.0, -8.0], 0.0)


def test_tube_barrier_shifts_time_by_t0():
    tube = _tube()
    barrier = TubeBarrier(tube, t0=2.0)
    x = [0.5, 0.1, 0.0]
    h, grad, h_t = barrier.evaluate(x, 3.0)
    h_ref, grad_ref, h_t_ref = tube.evaluate_floats(x, 1.0)
    assert (h, grad, h_t) == (h_ref, list(grad_ref), h_t_ref)
    barrier.reset(_tube(rho=0.2), t0=3.0)
    assert barrier.evaluate(x, 3.0)[0] == _tube(rho=0.2).value(x, 0.0)


def test_pairwise_distance_keeps_two_stacked_integrators_apart():
    # x = (p_1, p_2) in R^4, u = (u_1, u_2): the agents 1.1 apart head at each other at 1 m/s;
    # d = 1, alpha = 1: h = 0.21, row 2 e . (u_1 - u_2) >= -0.21 with e = (1.1, 0) (p_1 - p_2)
    # so u_1x - u_2x >= -0.21 / 2.2; symmetric: u_1x = -u_2x = -0.21 / 4.4.
    filt = SafetyFilter(SingleIntegrator(4), [PairwiseDistanceBarrier((0, 1), (2, 3), 1.0)])
    result = filt.filter([1.1, 0.0, 0.0, 0.0], 0.0, [-1.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(result.u, [-0.21 / 4.4, 0.0, 0.21 / 4.4, 0.0], atol=1e-12)


def test_function_barrier_checks_the_callables():
    good = FunctionBarrier(lambda x, t: 1.0 - x[0], lambda x, t: [-1.0, 0.0], name="wall")
    result = SafetyFilter(SingleIntegrator(2), [good]).filter([0.0, 0.0], 0.0, [5.0, 0.0])
    np.testing.assert_allclose(result.u, [1.0, 0.0])  # -u0 >= -1
    bad = FunctionBarrier(lambda x, t: math.nan, lambda x, t: [0.0, 0.0], name="nan")
    with pytest.raises(FilterError, match="nan: h"):
        SafetyFilter(SingleIntegrator(2), [bad]).filter([0.0, 0.0], 0.0, [0.0, 0.0])
    short = FunctionBarrier(lambda x, t: 1.0, lambda x, t: [0.0], name="short")
    with pytest.raises(FilterError, match="short: grad"):
        SafetyFilter(SingleIntegrator(2), [short]).filter([0.0, 0.0], 0.0, [0.0, 0.0])


# ------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"barriers": []}, "empty"),
        ({"barriers": [1.0]}, r"barriers\[0\] = 1.0 is not a Barrier"),
        ({"barriers": [DiscBarrier([0, 0], 1, coords=(3, 4))]}, "reads state index 4"),
        ({"barriers": [DiscBarrier([0, 0], 1, name="a")] * 2}, "repeat"),
        ({"R": [[1.0, 0.0], [0.0, 0.0]]}, "not positive definite"),
        ({"R": [[1.0, 1.0], [0.0, 1.0]]}, "symmetric"),
        ({"R": np.eye(3)}, r"shape \(3, 3\)"),
        ({"mode": "clip"}, "mode"),
        ({"backend": "osqp"}, "backend"),
        ({"input_set": BoxInputSet([0, 0, 0], [1, 1, 1])}, "dimension 3"),
        ({"relax_penalty": 0.0}, "relax_penalty"),
    ],
)
def test_bad_filter_configuration(kwargs, match):
    args = {"dynamics": Unicycle(), "barriers": [DiscBarrier([0, 0], 1)]} | kwargs
    with pytest.raises(FilterError, match=match):
        SafetyFilter(**args)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: DiscBarrier([0, 0], -1.0), "radius"),
        (lambda: DiscBarrier([0, 0, 0], 1.0), "center has 3 entries"),
        (lambda: DiscBarrier([0, 0], 1.0, coords=(0, 0)), "repeated"),
        (lambda: DiscBarrier([0, 0], 1.0, alpha=0.0), "alpha = 0.0"),
        (lambda: DiscBarrier([0, 0], 1.0, alpha=np.int64(2)).gain == 2.0 or 1 / 0, None),
        (lambda: DiscBarrier([0, 0], 1.0, soft=True, penalty=-1.0), "penalty"),
        (lambda: HalfspaceBarrier([0.0, 0.0], 1.0), "non-zero normal"),
        (lambda: HalfspaceBarrier(["a", 1.0], 1.0), "not a real number"),
        (lambda: PairwiseDistanceBarrier((0, 1), (1, 2), 1.0), "no shared index"),
        (lambda: TubeBarrier(np.zeros(3)), "ExpertTube"),
        (lambda: TubeBarrier(_tube(), coords=(0, 1)), "tube has n = 3"),
    ],
)
def test_bad_barriers(make, match):
    if match is None:
        assert make()
        return
    with pytest.raises(FilterError, match=match):
        make()


def test_bad_filter_calls():
    filt = SafetyFilter(Unicycle(), [DiscBarrier([0, 0], 0.1)])
    with pytest.raises(FilterError, match="x has 2 entries"):
        filt.filter([0.0, 0.0], 0.0, [0.0, 0.0])
    with pytest.raises(FilterError, match="not finite"):
        filt.filter([math.nan, 0.0, 0.0], 0.0, [0.0, 0.0])
    with pytest.raises(FilterError, match="u_nominal"):
        filt.filter([1.0, 0.0, 0.0], 0.0, ["a", 0.0])
    with pytest.raises(FilterError, match="t = inf"):
        filt.filter([1.0, 0.0, 0.0], math.inf, [0.0, 0.0])
    with pytest.raises(KeyError, match="no constraint named 'x'"):
        filt.filter([1.0, 0.0, 0.0], 0.0, [0.0, 0.0])["x"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_input_set_without_the_origin(backend):
    # a forward-only box U = [0.5, 1]^2 (bug 2's set): u_nom = 0 -> the corner (0.5, 0.5)
    filt = SafetyFilter(
        SingleIntegrator(2),
        [halfspace([1.0, 0.0], -1.0)],
        input_set=BoxInputSet([0.5, 0.5], [1.0, 1.0]),
        backend=backend,
    )
    result = filt.filter([0.0, 0.0], 0.0, [0.0, 0.0])
    np.testing.assert_allclose(result.u, [0.5, 0.5], atol=1e-9)
    assert result.status is FilterStatus.OK


@pytest.mark.parametrize("family", sorted(FAMILIES))
@settings(max_examples=150)
@given(
    t=st.floats(0.0, 12.0),
    offset=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    theta=st.floats(-4.0, 4.0),
    on_expert=st.booleans(),
    centers=st.lists(st.tuples(st.floats(-0.5, 1.5), st.floats(-0.3, 0.3)), min_size=4, max_size=4),
    u_nominal=st.tuples(st.floats(-5, 5), st.floats(-50, 50)),
)
def test_never_nan_always_in_u_and_ok_means_every_hard_row_holds(
    family, t, offset, theta, on_expert, centers, u_nominal
):
    s, _ = TUBE_BARRIER.tube.reference(t)
    x = [s[0], s[1], theta] if on_expert else [s[0] + offset[0], s[1] + offset[1], theta]
    for disc, c in zip(DISCS, centers, strict=True):
        disc.move(list(c))
    result = FAMILIES[family]["numpy"].filter(x, t, list(u_nominal))
    assert np.all(np.isfinite(result.u)) and HEXAGON.contains(result.u, tol=1e-9)
    for report in result.constraints:
        assert math.isfinite(report.value) and math.isfinite(report.slack)
    if result.status in (FilterStatus.OK, FilterStatus.UNCONTROLLED):
        assert all(r.value >= -1e-7 * (1 + abs(r.h)) for r in result.constraints)


def test_a_phase_one_failure_on_tiny_gradients_still_returns_a_command_in_u():
    # Found by hypothesis (Python 3.10's hypothesis 6.168): family I at t = 0 with the state on
    # the tube's centre line, discs at (0, 0), (0, 0), (1, 0) and (-1e-12, 0). The exact phase-1
    # solve fails on the near-degenerate rows (a gradient of 2e-12); the filter must still return
    # a finite command in U, never raise.
    s, _ = TUBE_BARRIER.tube.reference(0.0)
    for disc, c in zip(DISCS, [(0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (-1e-12, 0.0)], strict=True):
        disc.move(list(c))
    result = FAMILIES["I"]["numpy"].filter([s[0], s[1], 0.0], 0.0, [0.0, 0.0])
    assert np.all(np.isfinite(result.u)) and HEXAGON.contains(result.u, tol=1e-9)


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), with_limits=st.booleans())
def test_relaxed_rows_unit_shortcut_equals_the_general_phase_one_to_the_bit(seed, with_limits):
    # R = I with hard rows only: phase 1 of the best effort builds its rows directly instead of
    # through the QPData of phase 2; the rows, levels and u_1 must be the same floats
    rng = np.random.default_rng(seed)
    discs = [
        DiscBarrier(rng.uniform(-1, 1, 2).tolist(), 0.3, alpha=1.0, name=f"d{i}") for i in range(4)
    ]
    filt = SafetyFilter(Unicycle(), discs, input_set=HEXAGON)
    x = [*rng.uniform(-1, 1, 2).tolist(), float(rng.uniform(-3, 3))]
    w = [float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-2, 2))]
    rows = filt._rows(x, 0.0)
    shortcut = filt._relaxed_rows(w, rows, with_limits)
    filt._any_soft = True  # the flag only: the general path, same rows
    general = filt._relaxed_rows(w, rows, with_limits)
    assert repr(shortcut) == repr(general)


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1))
def test_unicycle_rows_with_cos_and_sin_once_equal_the_dynamics_lie_derivatives(seed):
    # a Unicycle's L_g h is computed in _rows with cos/sin taken once per call, with the
    # arithmetic of Unicycle.lie_derivatives: the same rows, hence the same answer, to the bit
    rng = np.random.default_rng(seed)
    discs = [
        DiscBarrier(rng.uniform(-1, 1, 2).tolist(), 0.3, alpha=1.0, name=f"d{i}") for i in range(3)
    ]
    shortcut = SafetyFilter(Unicycle(), discs, input_set=HEXAGON)
    general = SafetyFilter(Unicycle(), discs, input_set=HEXAGON)
    general._unicycle = False  # the flag only: the dynamics' lie_derivatives per row
    x = [*rng.uniform(-1, 1, 2).tolist(), float(rng.uniform(-3, 3))]
    w = [float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-2, 2))]
    assert repr(shortcut._rows(x, 0.5)) == repr(general._rows(x, 0.5))
    a, b = shortcut.filter(x, 0.5, w), general.filter(x, 0.5, w)
    assert a.u.tobytes() == b.u.tobytes() and a.constraints == b.constraints


# ------------------------------------------------------ the exact solver's step bound, phase 1
def test_the_active_set_step_bound_is_a_typed_error():
    # min 1/2 ||y||^2 s.t. y >= (1, 1): y = (1, 1) by hand, after two additions (one per row)
    # and the step that finds nothing violated: 3 steps
    from stl_cbf import STLCBFError
    from stl_cbf.filter_backends.active_set import solve_projection, solve_projection_lists

    G, r = [[-1.0, 0.0], [0.0, -1.0]], [-1.0, -1.0]
    assert solve_projection_lists(G, r, None, 3) == [1.0, 1.0]
    assert solve_projection(np.array(G), np.array(r), 3)[0].tolist() == [1.0, 1.0]
    G3, r3 = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], [-1.0, -1.0]  # the unrolled d = 3 loop
    for call in (
        lambda: solve_projection_lists(G, r, None, 1),
        lambda: solve_projection_lists(G3, r3, None, 1),
        lambda: solve_projection(np.array(G), np.array(r), 1),
    ):
        with pytest.raises(ActiveSetError, match=r"max_iter = 1 steps \(2 rows") as err:
            call()
        assert isinstance(err.value, STLCBFError) and isinstance(err.value, RuntimeError)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_filter_raises_the_typed_error_when_the_qp_runs_out_of_steps(backend):
    # rows u0 >= 0.5, u1 >= 0.5 (h = x_i - 0.5 at x = 0, alpha = 1), R = diag(1, 4), u_nom = 0:
    # u = (0.5, 0.5) by hand (both rows tight, lam = (1, 4) >= 0), two solver steps; with one
    # step no command is certified, so none is returned
    def make(**kw):
        rows = [halfspace([1, 0], 0.5, name="a"), halfspace([0, 1], 0.5, name="b")]
        return SafetyFilter(SingleIntegrator(2), rows, R=[1.0, 4.0], backend=backend, **kw)

    result = make().filter([0.0, 0.0], 0.0, [0.0, 0.0])
    np.testing.assert_allclose(result.u, [0.5, 0.5], atol=1e-9)
    assert result.status is FilterStatus.OK and not result.projected
    with pytest.raises(ActiveSetError, match=r"max_iter = 1 steps"):
        make(max_iter=1).filter([0.0, 0.0], 0.0, [0.0, 0.0])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    ("u_nominal", "u_phase1", "u_projected"),
    [
        # the row u0 >= 2 (h = x0 - 2 at x = 0) against U = [-1, 1]^2, so RELAXED. Phase 1 (by
        # hand): min 1e6 t^2 + ||u - u_nom||^2 s.t. u0 + t >= 2, u0 <= 1 ends at u0 = 1, t = 1,
        # level min(2, 1) - 1e-6 (RELAX_MARGIN): u = (1 - 1e-6, u_nom1 clipped).
        # Projected: u_1 = proj_U(u_nom); level min(2, u_1[0]) - 1e-6.
        ([0.0, 0.0], [1.0 - RELAX_MARGIN, 0.0], [0.0, 0.0]),  # u_nom in U holds the level
        ([3.0, 0.5], [1.0, 0.5], [1.0, 0.5]),  # u_1 = (1, 0.5), the nearest point of U
    ],
)
def test_the_phase1_projection_fallback_is_flagged(backend, u_nominal, u_phase1, u_projected):
    # max_iter = 1: phase 1 needs two steps (the row, then U's face u0 <= 1), so its exact
    # solve fails and u_1 = proj_U(u_nom) sets the relaxed levels: result.projected says so
    # (the polygon geometry decides feasibility without the solver: m = 2, R = I, hard rows)
    def make(**kw):
        return SafetyFilter(
            SingleIntegrator(2),
            [halfspace([1, 0], 2.0, name="far")],
            input_set=BoxInputSet([-1.0, -1.0], [1.0, 1.0]),
            backend=backend,
            **kw,
        )

    normal = make().filter([0.0, 0.0], 0.0, u_nominal)
    assert normal.status is FilterStatus.RELAXED and not normal.projected
    np.testing.assert_allclose(normal.u, u_phase1, atol=1e-9)
    projected = make(max_iter=1).filter([0.0, 0.0], 0.0, u_nominal)
    assert projected.status is FilterStatus.RELAXED and projected.projected
    np.testing.assert_allclose(projected.u, u_projected, atol=1e-9)
    assert projected["far"].slack == pytest.approx(2.0 - u_projected[0], abs=1e-9)


@pytest.mark.parametrize("max_iter", [0, -3, 1.5, True, "200"])
def test_max_iter_is_validated(max_iter):
    with pytest.raises(FilterError, match="max_iter"):
        SafetyFilter(SingleIntegrator(2), [halfspace([1, 0], 0.0)], max_iter=max_iter)
