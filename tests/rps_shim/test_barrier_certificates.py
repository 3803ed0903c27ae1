"""Barrier certificates: the same QP as rps, solved exactly; failure and N < 2 behaviour.

The reference solution is an independent solve of the QP written out from rps 2.1.0's rows
(../shared/robotarium.md §2.3) with cvxpy + Clarabel, built here without the shim's code.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from rps_shim.robotarium import Robotarium
from rps_shim.utilities import barrier_certificates as bc

C8 = np.cos(np.pi / 8)
OCTAGON = [(np.cos(k * np.pi / 4), np.sin(k * np.pi / 4)) for k in range(8)]


def reference_si(dxi, x, radius, gain, limit, boundary=None):
    """argmin ‖v − dxi‖² over rps's rows, by cvxpy/Clarabel; (2, n)."""
    n = dxi.shape[1]
    v = cp.Variable((2, n))
    rows = []
    for i in range(n - 1):
        for j in range(i + 1, n):
            d = x[:2, i] - x[:2, j]
            h = d @ d - radius**2
            rows.append(-2 * d @ v[:, i] + 2 * d @ v[:, j] <= gain * h**3)
    for k in range(n):
        if boundary is not None:
            half = radius / 2
            rows += [
                v[1, k] <= 0.4 * gain * (boundary[3] - half - x[1, k]) ** 3,
                -v[1, k] <= 0.4 * gain * (x[1, k] - boundary[2] - half) ** 3,
                v[0, k] <= 0.4 * gain * (boundary[1] - half - x[0, k]) ** 3,
                -v[0, k] <= 0.4 * gain * (x[0, k] - boundary[0] - half) ** 3,
            ]
        for row, (cx, cy) in enumerate(OCTAGON):
            cap = limit if (row == 0 and boundary is None) else limit * C8
            rows.append(cx * v[0, k] + cy * v[1, k] <= cap)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(v - dxi)), rows)
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert problem.status == cp.OPTIMAL
    return v.value


def reference_uni(dxu, x, radius, gain, d, limit, boundary=None, obstacles=None):
    c, s = np.cos(x[2]), np.sin(x[2])
    xi = x[:2] + d * np.vstack((c, s))
    dxi = np.vstack((c * dxu[0] - s * d * dxu[1], s * dxu[0] + c * d * dxu[1]))
    if obstacles is not None:
        xi = np.hstack((xi, obstacles))
        dxi = np.hstack((dxi, np.zeros_like(obstacles)))
    safe = reference_si(dxi, xi, radius + 2 * d, gain, limit, boundary)[:, : x.shape[1]]
    return np.vstack((c * safe[0] + s * safe[1], (c * safe[1] - s * safe[0]) / d))


def scenario(seed, n):
    """n robots on distinct cells of a 0.4 m grid (x in [-1.2, 1.2], y in [-0.6, 0.6]), jittered
    by ±2 cm, random headings, commands toward the middle: pair rows and walls near the grid's
    edge bind, and the QP stays feasible (every pair farther apart than every safety radius)."""
    rng = np.random.default_rng(seed)
    grid = [(gx, gy) for gx in np.linspace(-1.2, 1.2, 7) for gy in np.linspace(-0.6, 0.6, 4)]
    cells = np.array(grid)[rng.choice(len(grid), size=n, replace=False)].T
    x = np.vstack((cells + rng.uniform(-0.02, 0.02, cells.shape), rng.uniform(-np.pi, np.pi, n)))
    dxu = np.vstack((rng.uniform(-0.2, 0.2, n), rng.uniform(-2.0, 2.0, n)))
    dxi = -0.25 * x[:2] / np.maximum(np.linalg.norm(x[:2], axis=0), 1e-9)  # all toward the middle
    return x, dxu, dxi


CASES = [(seed, n) for seed, n in enumerate((2, 3, 4, 5, 5, 6, 8, 10))]


@pytest.mark.parametrize(("seed", "n"), CASES)
def test_si_certificate_equals_independent_solve(seed, n):
    x, _, dxi = scenario(seed, n)
    out = bc.create_si_barrier_certificate()(dxi, x)
    ref = reference_si(dxi, x, 0.15, 100.0, 0.2)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    assert np.abs(out - dxi).max() > 1e-3  # the constraints did bind in this case


@pytest.mark.parametrize(("seed", "n"), CASES)
def test_si_certificate_with_boundary_equals_independent_solve(seed, n):
    x, _, dxi = scenario(seed, n)
    boundary = np.array([-1.3, 1.3, -0.75, 0.75])  # walls bind near the edge
    out = bc.create_si_barrier_certificate_with_boundary(boundary_points=boundary)(dxi, x)
    ref = reference_si(dxi, x, 0.15, 100.0, 0.2, boundary)
    np.testing.assert_allclose(out, ref, atol=1e-6)


@pytest.mark.parametrize(("seed", "n"), CASES)
def test_uni_certificate_equals_independent_solve(seed, n):
    x, dxu, _ = scenario(seed, n)
    out = bc.create_uni_barrier_certificate()(dxu, x)
    ref = reference_uni(dxu, x, 0.15, 100.0, 0.05, 0.2)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    assert np.abs(out - dxu).max() > 1e-3  # the constraints did bind in this case


@pytest.mark.parametrize(("seed", "n"), CASES)
def test_uni_certificate_with_boundary_equals_independent_solve(seed, n):
    x, dxu, _ = scenario(seed, n)
    out = bc.create_uni_barrier_certificate_with_boundary()(dxu, x)
    ref = reference_uni(dxu, x, 0.12, 150.0, 0.03, 0.2, boundary=[-1.6, 1.6, -1.0, 1.0])
    np.testing.assert_allclose(out, ref, atol=1e-6)


@pytest.mark.parametrize(("seed", "n"), [case for case in CASES if case[1] >= 4])
def test_uni_certificate_with_tight_boundary_equals_independent_solve(seed, n):
    # With the default walls the rows bind in only some CASES (radius 0.18 < the 0.4 m grid);
    # walls at the grid's edge make them bind in every case with n >= 4.
    x, dxu, _ = scenario(seed, n)
    boundary = np.array([-1.3, 1.3, -0.75, 0.75])
    out = bc.create_uni_barrier_certificate_with_boundary(boundary_points=boundary)(dxu, x)
    ref = reference_uni(dxu, x, 0.12, 150.0, 0.03, 0.2, boundary=boundary)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    assert np.abs(out - dxu).max() > 1e-3  # the constraints did bind in this case


def test_uni_certificate_with_obstacle_points_equals_independent_solve():
    x, dxu, _ = scenario(11, 4)
    # (2, M) points 0.25 m ahead of robots 0 and 1 in their direction of travel, so that the
    # obstacle rows bind (without the obstacles this nominal is feasible and returned unchanged)
    travel = np.sign(dxu[0, :2]) * np.vstack((np.cos(x[2, :2]), np.sin(x[2, :2])))
    obstacles = x[:2, :2] + 0.25 * travel
    out = bc.create_uni_barrier_certificate_with_boundary()(dxu, x, obstacles=obstacles)
    ref = reference_uni(dxu, x, 0.12, 150.0, 0.03, 0.2, [-1.6, 1.6, -1.0, 1.0], obstacles)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    np.testing.assert_array_equal(bc.create_uni_barrier_certificate_with_boundary()(dxu, x), dxu)
    assert np.abs(out - dxu).max() > 1e-2  # the obstacle points did change the command
    empty = bc.create_uni_barrier_certificate_with_boundary()(dxu, x, obstacles=np.zeros((2, 0)))
    np.testing.assert_allclose(empty, bc.create_uni_barrier_certificate_with_boundary()(dxu, x))


def test_feasible_nominal_is_returned_unchanged():
    # Far apart, slow, away from the walls: every row is slack, so the minimiser is v̂ itself.
    x = np.array([[-1.0, 0.0, 1.0], [0.0, 0.5, 0.0], [0.0, 1.0, 2.0]])
    dxu = np.array([[0.05, -0.05, 0.1], [0.3, 0.0, -0.2]])
    np.testing.assert_allclose(
        bc.create_uni_barrier_certificate_with_boundary()(dxu, x), dxu, atol=1e-15
    )


@pytest.mark.parametrize(
    "factory",
    [
        bc.create_si_barrier_certificate,
        bc.create_si_barrier_certificate_with_boundary,
        bc.create_uni_barrier_certificate,
        bc.create_uni_barrier_certificate_with_boundary,
    ],
)
def test_fewer_than_two_robots_returns_the_input_object(factory):
    # rps returns the very input (no wall protection for one robot).
    command = np.array([[5.0], [9.0]])
    x = np.array([[1.59], [0.99], [0.0]])
    assert factory()(command, x) is command


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (
            bc.create_si_barrier_certificate,
            "create_si_barrier_certificate: QP failed. Commanding zero velocities.",
        ),
        (
            bc.create_si_barrier_certificate_with_boundary,
            "create_si_barrier_certificate_with_boundary: QP failed. Commanding zero velocities.",
        ),
        (
            bc.create_uni_barrier_certificate,
            "create_uni_barrier_certificate: Safety QP failed. Commanding zero velocities.",
        ),
        (
            bc.create_uni_barrier_certificate_with_boundary,
            "create_uni_barrier_certificate_with_boundary: Safety QP failed. "
            "Commanding zero velocities.",
        ),
    ],
)
def test_infeasible_qp_warns_and_commands_zero(factory, message):
    # Two coincident robots and a third one on top of them: h = −r² < 0 for every pair, so the
    # rows 0 ≤ γ h³ < 0 are contradictory (A has zero rows there).
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    command = np.array([[0.1, 0.0, -0.1], [0.0, 0.1, 0.0]])
    with pytest.warns(UserWarning, match=message.replace(".", r"\.")):
        out = factory()(command, x)
    np.testing.assert_array_equal(out, np.zeros((2, 3)))


def test_shape_preconditions_use_rps_messages():
    with pytest.raises(AssertionError, match=r"^dxu must be 2xN. Got 3x2.$"):
        bc.create_uni_barrier_certificate()(np.zeros((3, 2)), np.zeros((3, 2)))


def test_import_sets_rps_cvxopt_options():
    from cvxopt import solvers

    assert solvers.options["show_progress"] is False
    assert solvers.options["reltol"] == 1e-2 and solvers.options["feastol"] == 1e-2
    assert solvers.options["maxiters"] == 50


@pytest.mark.slow
def test_ten_robots_driven_at_each_other_never_collide():
    # 10 robots on a circle of radius 0.8 m, each driving to the antipodal point at full speed
    # with the hybrid pose controller; the certificate must keep all 45 pairs apart for 2000
    # steps (Robotarium collision rule, checked by the simulator itself).
    from rps_shim.utilities.controllers import create_pose_controller_hybrid

    n = 10
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ic = np.vstack((0.8 * np.cos(angles), 0.8 * np.sin(angles), angles + np.pi))
    goal = np.vstack((-ic[0], -ic[1], ic[2]))
    r = Robotarium(
        number_of_robots=n, initial_conditions=ic, sim_in_real_time=False, skip_initialization=True
    )
    controller = create_pose_controller_hybrid(velocity_magnitude_limit=0.2)
    certificate = bc.create_uni_barrier_certificate_with_boundary()
    closest = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a failed QP would be a test failure too
        for _ in range(2000):
            x = r.get_poses()
            centres = x[:2] + 0.025 * np.vstack((np.cos(x[2]), np.sin(x[2])))
            gaps = np.hypot(*(centres[:, :, None] - centres[:, None, :]))
            closest = min(closest, gaps[np.triu_indices(n, 1)].min())
            r.set_velocities(np.arange(n), certificate(controller(x, goal), x))
            r.step()
    assert r._errors.get("robots_too_close", 0) == 0
    assert r._errors.get("robots_outside_boundaries", 0) == 0
    assert closest > 0.135
    # and they actually crossed: most robots ended on the far side of the circle
    x = r.get_poses()
    assert np.mean(np.sum(x[:2] * ic[:2], axis=0) < 0) > 0.5


@given(
    seed=st.integers(0, 10_000),
    n=st.integers(2, 8),
    with_boundary=st.booleans(),
    speed=st.floats(0.01, 0.4),
)
def test_python_precheck_agrees_with_the_assembled_rows(seed, n, with_boundary, speed):
    # The few-robot shortcut (v̂ feasible ⇒ return v̂) must decide exactly as A v̂ ≤ b does.
    rng = np.random.default_rng(seed)
    px, py = rng.uniform(-1.5, 1.5, n), rng.uniform(-0.95, 0.95, n)
    vhat = rng.uniform(-speed, speed, 2 * n)
    solver = bc._SingleIntegratorQP(0.18, 150.0, 0.2, with_boundary)
    boundary = np.array([-1.6, 1.6, -1.0, 1.0])
    solver.solve(vhat, px, py, boundary)  # assembles A and b for these positions
    A, b = solver._template(n)[:2]
    margin = A @ vhat - b
    assume(np.abs(margin).min() > 1e-9)  # not on a constraint boundary (rounding decides there)
    quick = solver.nominal_is_feasible(
        vhat[0::2].tolist(), vhat[1::2].tolist(), px.tolist(), py.tolist(), boundary
    )
    assert quick == bool(np.all(margin <= 0))
