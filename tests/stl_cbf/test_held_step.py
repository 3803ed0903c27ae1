"""The held-step set of docs/guarantee.md §1: hand values, rps's exact step, exact projection."""

from __future__ import annotations

import importlib
import math
import pkgutil

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from stl_cbf import BoxInputSet, ExpertTube, FilterError, WheelSpeedLimit
from stl_cbf.held_step import HeldStep, HeldStepCBF, HeldStepSet, HeldStepStatus

DT = 0.033  # rps TIME_STEP (robotarium.md §2.2)
# The maze's U: the paper's box & the wheel cap at 0.99 * 12.5 rad/s (stl_cbf/maze/trial.py).
U = BoxInputSet.paper() & WheelSpeedLimit(max_wheel_speed=12.5 * 0.99)
V_TOP = 0.016 * 12.5 * 0.99  # 0.198 m/s, U's largest |v| (at omega = 0)
CBF = HeldStepCBF(U, alpha=2.0)
STEP = HeldStep()


def tube_through(s_now, s_next, rho, Q=(1.0, 1.0, 0.0)):
    """A 2-sample tube with s(0) = s_now and s(dt) = s_next (linear in between, held after)."""
    return ExpertTube(np.array([s_now, s_next], dtype=float), DT, rho=rho, lipschitz=1.0, Q=Q)


# ------------------------------------------------------------------------------- rps's step
def test_held_step_matches_the_measured_rps_numbers():
    # robotarium.md §4: (0.3, 2.0) is thresholded to (0.195, 0.0909) on rps 2.x; v = 0.1,
    # omega = 1 from theta = 0 gives x = 0.0033, theta = 0.033 after one step.
    v, w = STEP.threshold(0.3, 2.0)
    assert (v, w) == pytest.approx((0.195, 0.0909), abs=1e-4)
    np.testing.assert_allclose(STEP.next_pose([0, 0, 0], [0.1, 1.0]), [0.0033, 0.0, 0.033])
    # the heading before the step moves the position; the heading wraps at pi
    pose = STEP.next_pose([0, 0, math.pi - 0.01], [0.1, 1.0])
    np.testing.assert_allclose(pose[:2], [-0.0033 * math.cos(0.01), 0.0033 * math.sin(0.01)])
    assert pose[2] == pytest.approx(-math.pi + 0.023)


def test_held_step_agrees_with_the_shim_robotarium():
    from rps_shim.robotarium import Robotarium

    ic = np.array([[0.1], [-0.2], [3.1]])
    r = Robotarium(
        number_of_robots=1, initial_conditions=ic, sim_in_real_time=False, skip_initialization=True
    )
    pose = ic[:, 0]
    for u in ([0.3, 2.0], [-0.1, -4.0], [0.15, 0.7], [0.0, 3.6]):
        x = r.get_poses()
        np.testing.assert_allclose(x[:, 0], pose, atol=1e-12)
        r.set_velocities(np.arange(1), np.array(u, dtype=float).reshape(2, 1))
        r.step()
        pose = STEP.next_pose(pose, u)
    np.testing.assert_allclose(r.get_poses()[:, 0], pose, atol=1e-12)


# ------------------------------------------------------------------------------ hand values
def test_band_by_hand():
    # pose 0 heading 0, s(t+dt) = (5 mm, 0), rho = 1 cm, h_k = rho^2 (a query step):
    # level = 0.934 rho^2, e = (-0.005, 0): v* = 0.005 / 0.033 = 0.151515, b = 0,
    # budget = 0.066 rho^2 = 6.6e-6, w_v = dt^2: r_v = sqrt(6.6e-6) / 0.033 = 0.077850.
    tube = tube_through([0, 0, 0], [0.005, 0, 0], 0.01)
    S = CBF.admissible_set(tube, [0.0, 0.0, 0.0], 0.0)
    assert S.shape == "band" and not S.is_empty
    assert S.v_star == pytest.approx(0.005 / DT)
    assert S.cross_track == pytest.approx(0.0, abs=1e-15)
    assert S.budget == pytest.approx(0.066e-4)
    r_v = math.sqrt(6.6e-6) / DT
    lo = 0.005 / DT - r_v  # 0.073665
    assert S.v_interval(0.0) == pytest.approx((lo, V_TOP))  # the band's top is cut by U
    top = V_TOP - 0.055 * math.pi / 4  # U's |v| at |omega| = pi/4
    assert S.v_interval(math.pi / 4) == pytest.approx((lo, top))
    expected = {
        (round(lo, 9), round(-math.pi / 4, 9)),
        (round(top, 9), round(-math.pi / 4, 9)),
        (round(V_TOP, 9), 0.0),
        (round(top, 9), round(math.pi / 4, 9)),
        (round(lo, 9), round(math.pi / 4, 9)),
    }
    assert {(round(v, 9), round(w, 9) + 0.0) for v, w in S.polygon()} == expected
    # projections: from the left of the band straight onto v = lo; a nominal inside is kept
    p = S.project([0.0, 0.5])
    assert p.status is HeldStepStatus.PROJECTED
    np.testing.assert_allclose(p.u, [lo, 0.5], atol=1e-9)
    assert S.project([0.1, -0.2]).status is HeldStepStatus.OK
    # the stage's one call is the same projection
    np.testing.assert_array_equal(CBF.filter(tube, [0.0, 0.0, 0.0], 0.0, [0.0, 0.5]).u, p.u)
    assert CBF.level(1e-4) == pytest.approx(0.934e-4)


def test_empty_when_the_next_centre_is_off_the_heading_line_by_more_than_the_radius():
    # s(t+dt) = (5 mm, 3 mm): b = 3 mm > R = sqrt(0.066) rho = 2.569 mm: no v helps.
    tube = tube_through([0, 0, 0], [0.005, 0.003, 0], 0.01)
    S = CBF.admissible_set(tube, [0.0, 0.0, 0.0], 0.0)
    assert S.cross_track == pytest.approx(0.003)
    assert S.radius == pytest.approx(math.sqrt(0.066) * 0.01)
    assert S.is_empty and S.budget < 0 and len(S.polygon()) == 0
    assert S.v_interval(0.0) is None
    p = S.project([0.0, 0.3])
    # best effort: the speed that ends nearest s(t+dt), v* = 0.1515 (inside U), omega kept
    assert p.status is HeldStepStatus.EMPTY and not p.satisfied
    np.testing.assert_allclose(p.u, [0.005 / DT, 0.3])
    assert p.h_next == pytest.approx(1e-4 - 0.003**2)


def test_empty_when_the_band_misses_the_feasible_speeds():
    # s(t+dt) = 1 cm straight ahead in a 1 cm tube: v* = 0.303, r_v = 0.0779: the band
    # [0.225, 0.381] misses v <= 0.198; the best command of U is its vertex (0.198, 0).
    tube = tube_through([0, 0, 0], [0.01, 0, 0], 0.01)
    S = CBF.admissible_set(tube, [0.0, 0.0, 0.0], 0.0)
    assert S.budget > 0 and S.is_empty
    p = S.project([0.1, 0.5])
    assert p.status is HeldStepStatus.EMPTY
    np.testing.assert_allclose(p.u, [V_TOP, 0.0], atol=1e-12)


def test_ellipse_by_hand():
    # q_theta = 0.5, s_theta(t+dt) = 0.01 from theta = 0: omega* = 0.01 / 0.033; budget as in
    # the band case; semi-axes r_v = sqrt(budget) / dt and r_w = sqrt(budget / 0.5) / dt.
    tube = tube_through([0, 0, 0], [0.005, 0, 0.01], 0.01, Q=(1.0, 1.0, 0.5))
    S = CBF.admissible_set(tube, [0.0, 0.0, 0.0], 0.0)
    assert S.shape == "ellipse" and not S.is_empty
    h_k = 1e-4 - 0.5 * 0.0**2  # pose heading 0 = s_theta(0)
    assert S.level == pytest.approx(0.934 * h_k)
    r_w = math.sqrt(S.budget / 0.5) / DT
    w_star = 0.01 / DT
    lo, hi = S.v_interval(w_star)  # at omega*, the full v half-axis, cut by U's wheel edge
    assert lo == pytest.approx(0.005 / DT - math.sqrt(S.budget) / DT)
    assert hi == pytest.approx(V_TOP - 0.055 * w_star)
    assert S.v_interval(w_star + 0.999 * r_w) is not None
    assert S.v_interval(w_star + 1.001 * r_w) is None
    with pytest.raises(FilterError, match="v_interval"):
        S.polygon()


def test_bad_input_is_rejected_with_the_fix():
    with pytest.raises(FilterError, match="WheelSpeedLimit"):
        HeldStepCBF(BoxInputSet.paper())  # its corners need 15.2 rad/s on a wheel
    with pytest.raises(FilterError, match="alpha"):
        HeldStepCBF(U, alpha=40.0)
    with pytest.raises(FilterError, match="blockdiag"):
        HeldStepSet([0, 0, 0], [0, 0, 0], 0.1, 0.0, U, Q=[[1, 0, 0.1], [0, 1, 0], [0.1, 0, 1]])
    with pytest.raises(FilterError, match="not finite"):
        HeldStepSet([0, math.nan, 0], [0, 0, 0], 0.1, 0.0, U)
    with pytest.raises(FilterError, match="rho"):
        HeldStepSet([0, 0, 0], [0, 0, 0], -0.1, 0.0, U)


# ------------------------------------------------------------------------------- properties
@st.composite
def situations(draw, heading_weight=False):
    """A pose, a tube step (s_k -> s_{k+1}, <= 0.2 m/s) and a tube radius with h_k >= 0."""
    theta = draw(st.floats(-math.pi, math.pi))
    rho = draw(st.floats(0.003, 0.2))
    r = draw(st.floats(0.0, 1.0)) * rho  # ||p_k - s_k|| <= rho: h_k >= 0
    phi = draw(st.floats(-math.pi, math.pi))
    s_now = [r * math.cos(phi), r * math.sin(phi), draw(st.floats(-3.0, 3.0))]
    speed = draw(st.floats(0.0, 0.2))
    psi = draw(st.floats(-math.pi, math.pi))
    s_next = [
        s_now[0] + DT * speed * math.cos(psi),
        s_now[1] + DT * speed * math.sin(psi),
        s_now[2] + draw(st.floats(-0.2, 0.2)),
    ]
    q = (1.0, draw(st.floats(0.2, 3.0)), draw(st.floats(0.05, 2.0)) if heading_weight else 0.0)
    pose = [0.0, 0.0, theta]
    return pose, tube_through(s_now, s_next, rho, Q=q)


def rps_value(tube, pose, u):
    """h(x_{k+1}, t_{k+1}) measured after rps's exact step."""
    return tube.value(STEP.next_pose(pose, u), DT)


command = st.tuples(st.floats(-0.25, 0.25), st.floats(-1.0, 1.0))


@given(situations(), command)
def test_membership_is_exactly_the_condition_after_rps_step(case, u):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    value = rps_value(tube, pose, u)
    assume(abs(value - S.level) > 1e-13 and U.contains(u) == U.contains(u, tol=-1e-9))
    assert S.h_next(u) == pytest.approx(value, abs=1e-15) or not U.contains(u)
    assert S.contains(u) == (U.contains(u) and value >= S.level)


@given(situations(heading_weight=True), command)
def test_membership_with_a_heading_weight_including_the_wrap(case, u):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    value = rps_value(tube, pose, u)
    assume(abs(value - S.level) > 1e-12 and U.contains(u) == U.contains(u, tol=-1e-9))
    assert S.contains(u) == (U.contains(u) and value >= S.level)


@given(st.one_of(situations(), situations(heading_weight=True)), command)
def test_every_returned_command_keeps_the_condition_after_rps_step(case, u_nom):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    p = S.project(u_nom)
    assert U.contains(p.u, tol=1e-12)
    value = rps_value(tube, pose, p.u)
    if S.is_empty:
        assert p.status is HeldStepStatus.EMPTY
        assert value < S.level
    else:
        assert p.status in (HeldStepStatus.OK, HeldStepStatus.PROJECTED)
        assert value >= S.level - 1e-15
        if p.status is HeldStepStatus.OK:
            np.testing.assert_array_equal(p.u, u_nom)


def dense_grid(n=241):
    """The points of U on an n x n grid of its bounding box (the brute-force reference)."""
    v = np.linspace(-V_TOP, V_TOP, n)
    w = np.linspace(-math.pi / 4, math.pi / 4, n)
    grid = np.array(np.meshgrid(v, w)).reshape(2, -1).T
    A, b = U.irredundant()
    return grid[np.all(grid @ A.T <= b, axis=1)]


GRID = dense_grid()


def rps_values(tube, pose, u):
    """rps_value for many commands u (k, 2) at once: wheel clip, Euler step, wrap, then h."""
    r, half, cap = 0.016, 0.055, 12.5
    left = np.clip((u[:, 0] - half * u[:, 1]) / r, -cap, cap)
    right = np.clip((u[:, 0] + half * u[:, 1]) / r, -cap, cap)
    v, w = r * (left + right) / 2, r * (right - left) / (2 * half)
    theta = pose[2] + DT * w
    nxt = np.stack(
        [
            pose[0] + DT * v * math.cos(pose[2]),
            pose[1] + DT * v * math.sin(pose[2]),
            np.arctan2(np.sin(theta), np.cos(theta)),
        ],
        axis=1,
    )
    e = nxt - tube.reference(DT)[0]
    return tube.rho**2 - tube.lipschitz**2 * np.einsum("ki,ij,kj->k", e, tube.Q, e)


@given(st.one_of(situations(), situations(heading_weight=True)), command)
def test_projection_is_no_farther_than_any_grid_point_of_the_set(case, u_nom):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    assume(not S.is_empty)
    p = S.project(u_nom)
    values = rps_values(tube, pose, GRID)
    np.testing.assert_allclose(values[:50], [rps_value(tube, pose, g) for g in GRID[:50]])
    inside = GRID[values >= S.level]
    assume(len(inside))
    nearest = float(np.min(np.hypot(*(inside - np.array(u_nom)).T)))
    assert p.distance <= nearest + 1e-9


@given(st.one_of(situations(), situations(heading_weight=True)), command)
def test_projection_agrees_with_a_generic_solver(case, u_nom):
    from scipy.optimize import minimize

    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    assume(not S.is_empty)
    p = S.project(u_nom)
    A, b = U.irredundant()
    constraints = [
        {"type": "ineq", "fun": lambda u: b - A @ u},
        {"type": "ineq", "fun": lambda u: 1e4 * (S.h_next(u) - S.level)},
    ]
    best = math.inf
    for start in (p.u, np.zeros(2), np.array(u_nom), np.array([S.v_star, 0.0])):
        res = minimize(
            lambda u: float(np.sum((u - u_nom) ** 2)),
            start,
            constraints=constraints,
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 200},
        )
        if res.success and S.contains(res.x, tol=1e-10):
            best = min(best, math.hypot(*(res.x - np.array(u_nom))))
    assert p.distance <= best + 1e-6


# ----------------------------------------------------------------- the maze's sampled-data step
def _sampled_data_step():
    """The maze's ``sampled_data_step`` wherever the maze package keeps it."""
    import stl_cbf.maze as maze

    for info in pkgutil.iter_modules(maze.__path__, "stl_cbf.maze."):
        module = importlib.import_module(info.name)
        if hasattr(module, "sampled_data_step"):
            return module.sampled_data_step
    pytest.skip("stl_cbf.maze has no sampled_data_step any more")


@given(situations(), command)
def test_agrees_with_the_maze_sampled_data_step(case, u):
    step = _sampled_data_step()
    pose, tube = case
    tube = ExpertTube(tube.values, DT, rho=tube.rho, lipschitz=1.0, Q=(1.0, 1.0, 0.0))  # its Q
    assume(U.contains(u, tol=-1e-9))
    S = CBF.admissible_set(tube, pose, 0.0)
    assume(abs(S.h_next(u) - S.level) > 1e-13 and abs(S.budget) > 1e-15)
    h = tube.value(pose, 0.0)
    s_next = tube.reference(DT)[0]
    v, w, code = step(list(pose), s_next, h, tube.rho, u[0], u[1], 2.0, DT)
    assert (code == 0) == S.contains(u)  # unchanged exactly when the command is in the set
    assert (code == 2) == S.is_empty  # best effort exactly when the set is empty
    if code == 1 and w == u[1]:  # it moved v only: our projection does the same when U allows
        interval = S.v_interval(u[1])
        assert interval is not None and interval[0] - 1e-9 <= v <= interval[1] + 1e-9


def test_the_heading_wrap_branch_by_hand():
    # theta_k = pi - 0.01, s_theta(t+dt) = -pi + 0.005: rps wraps theta_k + dt omega past pi, so
    # the heading error vanishes at omega* = (0.015) / 0.033 = 0.4545 rad/s (branch n = 1).
    theta = math.pi - 0.01
    tube = tube_through([0, 0, theta], [0, 0, -math.pi + 0.005], 0.01, Q=(1.0, 1.0, 1.0))
    S = CBF.admissible_set(tube, [0.0, 0.0, theta], 0.0)
    w_star = 0.015 / DT
    assert S.contains([0.0, w_star])
    assert rps_value(tube, [0.0, 0.0, theta], [0.0, w_star]) == pytest.approx(1e-4, abs=1e-15)
    assert not S.contains([0.0, 0.0])  # unwrapped, the error stays ~2 pi - 0.015
    p = S.project([0.0, 0.0])
    assert p.status is HeldStepStatus.PROJECTED and p.u[1] > 0.3
    assert rps_value(tube, [0.0, 0.0, theta], p.u) >= S.level


def test_a_held_tube_of_radius_zero_admits_exactly_the_turns_in_place():
    # rho = 0 at x0 (turn_first's last resort; docs/guarantee.md §2.5): h = 0 and v = 0 only.
    tube = tube_through([0.3, -0.2, 0.0], [0.3, -0.2, 0.0], 0.0)
    S = CBF.admissible_set(tube, [0.3, -0.2, 1.0], 0.0)
    assert not S.is_empty and S.budget == 0.0
    np.testing.assert_allclose(S.polygon(), [[0.0, -math.pi / 4], [0.0, math.pi / 4]], atol=0)
    p = S.project([0.1, 0.5])
    assert p.status is HeldStepStatus.PROJECTED
    np.testing.assert_allclose(p.u, [0.0, 0.5])
    assert rps_value(tube, [0.3, -0.2, 1.0], p.u) == 0.0


@given(st.one_of(situations(), situations(heading_weight=True)), command)
def test_best_effort_on_an_empty_set_maximizes_the_next_value_over_u(case, u_nom):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    assume(S.is_empty)
    p = S.project(u_nom)
    best_on_grid = float(np.max(rps_values(tube, pose, GRID)))
    tol = 1e-13 * (1.0 + abs(best_on_grid))  # rounding of h ~ rho^2 + q_theta (2 pi)^2
    assert p.h_next >= best_on_grid - tol
    assert p.h_next == pytest.approx(rps_value(tube, pose, p.u), abs=tol)


@given(st.one_of(situations(), situations(heading_weight=True)), st.floats(-1.0, 1.0))
def test_v_interval_is_the_set_at_one_turn_rate(case, omega):
    pose, tube = case
    S = CBF.admissible_set(tube, pose, 0.0)
    interval = S.v_interval(omega)
    vs = np.linspace(-0.25, 0.25, 101)
    inside = [v for v in vs if S.contains((v, omega), tol=0.0)]
    if interval is None:
        assert not inside or all(not S.contains((v, omega), tol=-1e-9) for v in inside)
        return
    lo, hi = interval
    assert S.contains((lo, omega), tol=1e-12) and S.contains((hi, omega), tol=1e-12)
    for v in inside:
        assert lo - 1e-12 <= v <= hi + 1e-12


def test_a_command_on_the_wheel_edge_outside_u_by_rounding_is_returned_unchanged():
    # A static tube of radius 0.1 around the robot: every command of U keeps the condition (a
    # held step moves <= 0.198 * 0.033 = 6.5 mm: h_1 >= 0.01 - 4.3e-5 > (1 - 2 dt) 0.01).
    tube = tube_through([0.3, -0.2, 0.0], [0.3, -0.2, 0.0], 0.1)
    S = CBF.admissible_set(tube, [0.3, -0.2, 0.4], 0.0)
    right, top = U.vertices[2], U.vertices[3]  # (0.198, 0), (0.1548, pi / 4): the wheel edge
    u = right + (top - right) / 200  # on the edge; outside U by rounding (2.8e-17)
    assert not U.contains(u, 0.0) and U.contains(u, 1e-12)
    p = S.project(u)
    assert p.status is HeldStepStatus.OK and p.distance == 0.0
    assert p.u.tolist() == u.tolist()
    # 1e-9 beyond the edge is outside U's tolerance (held_step.U_TOL = 1e-12): projected back
    edge = top - right
    normal = np.array([edge[1], -edge[0]]) / math.hypot(*edge)  # outward (counter-clockwise U)
    p = S.project(u + 1e-9 * normal)
    assert p.status is HeldStepStatus.PROJECTED
    assert p.distance == pytest.approx(1e-9, rel=1e-6) and U.contains(p.u, 1e-12)
