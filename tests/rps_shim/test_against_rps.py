"""Cross-check against the real rps 2.1.0 (``RPS_PATH``; conftest.py says where it is looked for).

``DIR/rps`` must be rps 2.1.0's package (the unmodified source, robotarium_python_simulator
b23069e); it is put on ``sys.path`` for this module only and never installed. rps's QPs are solved
by cvxopt at 1e-2; for the comparisons that involve a barrier certificate its tolerances are
tightened (1e-10), so that both simulators solve the same QP to high accuracy.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

# Import every shim module first: importing barrier_certificates sets cvxopt's global options
# (as rps does), which must not undo the tightening below.
import rps_shim
import rps_shim.robotarium
import rps_shim.utilities.barrier_certificates
import rps_shim.utilities.controllers
import rps_shim.utilities.transformations


@pytest.fixture(scope="module")
def rps(rps_root: Path):
    sys.path.insert(0, str(rps_root))
    try:
        modules = {
            name: importlib.import_module(f"rps.{name}")
            for name in (
                "robotarium",
                "utilities.barrier_certificates",
                "utilities.controllers",
                "utilities.transformations",
                "utilities.misc",
                "utilities.sensors",
            )
        }
    finally:
        sys.path.pop(0)
    assert not modules["robotarium"].__name__.startswith("rps_shim")
    yield modules
    for name in [m for m in sys.modules if m == "rps" or m.startswith("rps.")]:
        del sys.modules[name]  # leave no real rps behind for the rest of the session


@pytest.fixture
def tight_cvxopt():
    from cvxopt import solvers

    saved = dict(solvers.options)
    solvers.options.update(reltol=1e-10, feastol=1e-10, abstol=1e-10, maxiters=200)
    yield
    solvers.options.clear()
    solvers.options.update(saved)


def shim(name):
    return importlib.import_module(f"rps_shim.{name}")


def random_case(rng, n):
    spread = np.array([[1.4], [0.85], [np.pi]])
    x = rng.uniform(-1, 1, (3, n)) * spread
    goal = rng.uniform(-1, 1, (3, n)) * spread
    dxu = rng.uniform(-1, 1, (2, n)) * [[0.3], [3.0]]
    dxi = rng.uniform(-0.3, 0.3, (2, n))
    return x, goal, dxu, dxi


def test_controllers_and_transformations_match_rps(rps):
    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(1, 16))  # beyond 8: the vectorised paths (controllers._SMALL)
        x, goal, _, dxi = random_case(rng, n)
        for module, factory, args in [
            ("controllers", "create_pose_controller_hybrid", (x, goal)),
            ("controllers", "create_pose_controller_clf", (x, goal)),
            ("controllers", "create_pose_parking_controller_hybrid", (x, goal)),
            ("controllers", "create_pose_parking_controller_clf", (x, goal)),
            ("controllers", "create_si_position_controller", (x[:2], goal[:2])),
            ("controllers", "create_uni_position_controller", (x, goal[:2])),
            ("transformations", "create_si_to_uni_dynamics", (dxi, x)),
            ("transformations", "create_si_to_uni_dynamics_with_backwards_motion", (dxi, x)),
        ]:
            ours = getattr(shim(f"utilities.{module}"), factory)()(*args)
            theirs = getattr(rps[f"utilities.{module}"], factory)()(*args)
            np.testing.assert_allclose(ours, theirs, atol=1e-12, err_msg=factory)


def test_barrier_certificates_match_rps_with_tight_tolerances(rps, tight_cvxopt):
    rng = np.random.default_rng(1)
    ours_bc, theirs_bc = (
        shim("utilities.barrier_certificates"),
        rps["utilities.barrier_certificates"],
    )
    compared = 0
    for _ in range(40):
        n = int(rng.integers(2, 7))
        x, _, dxu, dxi = random_case(rng, n)
        for factory, args in [
            ("create_si_barrier_certificate", (dxi, x)),
            ("create_si_barrier_certificate_with_boundary", (dxi, x)),
            ("create_uni_barrier_certificate", (dxu, x)),
            ("create_uni_barrier_certificate_with_boundary", (dxu, x)),
        ]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a failed solve is detected below
                theirs = getattr(theirs_bc, factory)()(*args)
                ours = getattr(ours_bc, factory)()(*args)
            if np.all(theirs == 0) != np.all(ours == 0):
                continue  # one solver declared failure (cvxopt at 1e-10 sometimes stalls)
            np.testing.assert_allclose(ours, theirs, atol=2e-5, err_msg=factory)
            compared += 1
    assert compared > 120


def test_robotarium_run_and_report_match_rps(rps):
    rng = np.random.default_rng(2)
    outputs = []
    for sim in (shim("robotarium"), rps["robotarium"]):
        ic = np.array([[0.0, 0.2, 1.55, -0.5], [0.0, 0.0, 0.0, 0.9], [0.0, np.pi, 0.3, 2.0]])
        commands = rng.uniform(-1, 1, (60, 2, 4)) * [[0.35], [4.0]]
        rng = np.random.default_rng(2)  # same commands for both
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            r = sim.Robotarium(
                number_of_robots=4,
                initial_conditions=ic,
                sim_in_real_time=False,
                skip_initialization=True,
            )
            poses = []
            for command in commands:
                poses.append(r.get_poses())
                r.set_velocities(np.arange(4), command)
                r.step()
            r.debug()
        outputs.append((np.array(poses), dict(r._errors), out.getvalue()))
    (ours, our_errors, our_text), (theirs, their_errors, their_text) = outputs
    np.testing.assert_allclose(ours, theirs, atol=1e-12)
    assert our_errors == their_errors and our_errors.get("exceeded_actuator_limits", 0) > 0
    assert our_text == their_text


def test_initialization_matches_rps_from_the_same_chargers(rps, tight_cvxopt, monkeypatch):
    chargers = np.array(
        [[-1.236, 0.309, 1.236], [-0.945, 0.945, -0.945], [np.pi / 2, -np.pi / 2, np.pi / 2]]
    )
    ic = np.array([[-0.6, 0.0, 0.7], [0.3, -0.2, 0.4], [0.0, 1.0, -2.0]])
    results = []
    for module in (shim("robotarium"), rps["robotarium"]):
        monkeypatch.setattr(module, "generate_initial_poses", lambda *a, **k: chargers.copy())
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            r = module.Robotarium(number_of_robots=3, initial_conditions=ic, sim_in_real_time=False)
        results.append((r._iteration, r.get_poses(), out.getvalue()))
    (our_steps, our_poses, our_text), (their_steps, their_poses, their_text) = results
    assert our_steps == their_steps
    np.testing.assert_allclose(our_poses, their_poses, atol=1e-6)
    assert our_text == their_text


def _run_commands(module, ic, commands, **kwargs):
    """Steps the given (K, 2, N) commands from ``ic`` (no initialization); the poses, the error
    counts and everything printed (construction and debug())."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NaN arithmetic; the shim's unknown-keyword warning
        r = module.Robotarium(
            number_of_robots=ic.shape[1],
            initial_conditions=ic.copy(),
            sim_in_real_time=False,
            skip_initialization=True,
            **kwargs,
        )
        poses = []
        for command in commands:
            poses.append(r.get_poses())
            r.set_velocities(np.arange(ic.shape[1]), command)
            r.step()
        r.debug()
    return np.array(poses), dict(r._errors), out.getvalue()


@pytest.mark.parametrize("n", [3, 10])  # the shim's float path (N <= 8) and numpy path
def test_nan_commands_are_counted_as_rps_counts_them(rps, n):
    # Robot 0 gets NaN commands at steps 0 and 5 (NaN pose from then on), the last robot sits
    # outside and spins beyond the wheel limit, robots 1 and 2 start too close: every check has
    # something to count next to a NaN robot, for 12 steps.
    rng = np.random.default_rng(5)
    ic = np.zeros((3, n))
    ic[0] = np.linspace(-1.2, 1.2, n)
    ic[0, 1], ic[0, 2] = 0.0, 0.05
    ic[0, -1] = 1.7
    commands = rng.uniform(-1, 1, (12, 2, n)) * [[0.05], [0.5]]
    commands[:, 1, -1] = 5.0
    commands[[0, 5], :, 0] = np.nan
    commands[3, 0, 1] = np.nan  # and a NaN speed of robot 1 once
    ours = _run_commands(shim("robotarium"), ic, commands)
    theirs = _run_commands(rps["robotarium"], ic, commands)
    np.testing.assert_allclose(ours[0], theirs[0], atol=1e-12)  # NaN where rps has NaN
    assert ours[1] == theirs[1] and ours[1]["robots_outside_boundaries"] == 12
    assert ours[2] == theirs[2] and "will NOT run" in ours[2]


_HEADINGS = np.linspace(-np.pi, np.pi, 73)


def test_zero_commands_and_goals_match_rps(rps):
    n = _HEADINGS.size
    x = np.vstack((np.linspace(-1, 1, n), np.linspace(-0.5, 0.5, n), _HEADINGS))
    for zero in (0.0, -0.0):
        z = np.full((2, n), zero)
        for module, factory, args in [
            ("transformations", "create_si_to_uni_dynamics", (z, x)),
            ("transformations", "create_si_to_uni_dynamics_with_backwards_motion", (z, x)),
            ("controllers", "create_pose_controller_clf", (x, x.copy())),
            ("controllers", "create_pose_controller_hybrid", (x, x.copy())),
            ("controllers", "create_pose_parking_controller_clf", (x, x.copy())),
            ("controllers", "create_pose_parking_controller_hybrid", (x, x.copy())),
            ("controllers", "create_uni_position_controller", (x, x[:2].copy())),
            ("controllers", "create_si_position_controller", (x[:2], x[:2].copy())),
        ]:
            ours = getattr(shim(f"utilities.{module}"), factory)()(*args)
            theirs = getattr(rps[f"utilities.{module}"], factory)()(*args)
            np.testing.assert_allclose(ours, theirs, atol=1e-12, err_msg=factory)
            assert np.abs(theirs).max() < 0.03, factory  # rps: (near) zero, never a spin


def test_a_hold_position_loop_matches_rps(rps):
    # Robots told to hold still through si_to_uni (the maze obstacles' driver) in every heading
    # quadrant: no turn, no actuator warning, in both simulators.
    n = 8
    ic = np.vstack((np.linspace(-1.2, 1.2, n), np.zeros(n), np.linspace(-3.0, 3.0, n)))
    runs = []
    for sim, tr in (
        (shim("robotarium"), shim("utilities.transformations")),
        (rps["robotarium"], rps["utilities.transformations"]),
    ):
        si_to_uni = tr.create_si_to_uni_dynamics()
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            r = sim.Robotarium(
                number_of_robots=n,
                initial_conditions=ic.copy(),
                sim_in_real_time=False,
                skip_initialization=True,
            )
            for _ in range(30):
                x = r.get_poses()
                r.set_velocities(np.arange(n), si_to_uni(np.zeros((2, n)), x))
                r.step()
            r.debug()
        runs.append((r._poses.copy(), out.getvalue()))
    for poses, _ in runs:  # nobody moved (the heading wrap atan2(sin, cos) may move 1 ulp)
        np.testing.assert_allclose(poses, ic, rtol=0, atol=1e-15)
    assert runs[0][1] == runs[1][1] and "No errors or warnings" in runs[0][1]


def _sensor_case(rng, n, m):
    poses = np.vstack(
        (rng.uniform(-1.4, 1.4, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-np.pi, np.pi, n))
    )
    obstacles = rng.uniform(-1.6, 1.6, (m, 2, 2)) * [1, 0.65]
    return poses, obstacles


def test_distance_sensor_geometry_matches_rps(rps):
    # Without noise (error, dropout and outlier probabilities 0) both return the true readings.
    rng = np.random.default_rng(11)
    orientation = shim("robotarium").Robotarium.DISTANCE_SENSORS_ORIENTATION
    ours_mod, theirs_mod = shim("utilities.sensors"), rps["utilities.sensors"]
    seen = 0
    for _ in range(30):
        poses, obstacles = _sensor_case(rng, int(rng.integers(1, 7)), int(rng.integers(0, 6)))
        for obs in (obstacles, None):
            args = (poses, obs, orientation, 0.11, 0.01, 1.2, 0.0, 0.0, 0.0)
            ours = ours_mod.simulate_distance_sensors(*args)
            theirs = theirs_mod.simulate_distance_sensors(*args)
            np.testing.assert_allclose(ours, theirs, atol=1e-12)
            args = (poses, obs, orientation, 1.2, 0.0, 0.0, 0.0)
            np.testing.assert_allclose(
                ours_mod.simulate_distance_sensors_without_robots(*args),
                theirs_mod.simulate_distance_sensors_without_robots(*args),
                atol=1e-12,
            )
            seen += int((theirs >= 0).sum())
    assert seen > 200  # enough rays hit something


def test_rps_streams_draw_rps_numbers_in_rps_order(rps):
    # rps_shim.seed_like_rps(n) against rps after np.random.seed(n) / random.seed(n): the same
    # charger poses, the same noisy readings with dropouts and outliers at high rates (30 scenes),
    # the same robot's encoder and IMU noise over a 40-step run, and afterwards both streams at
    # the same place (the next draws are equal: nothing was consumed out of order).
    import random

    orientation = shim("robotarium").Robotarium.DISTANCE_SENSORS_ORIENTATION
    cases = np.random.default_rng(12)
    rps_shim.seed_like_rps(7)
    random.seed(7)
    np.random.seed(7)
    for n in (1, 5, 22):
        np.testing.assert_array_equal(
            shim("utilities.misc").generate_initial_poses(n, 3.09, 1.89),
            rps["utilities.misc"].generate_initial_poses(n, 3.09, 1.89),
        )
    for _ in range(30):
        poses, obstacles = _sensor_case(cases, int(cases.integers(1, 7)), int(cases.integers(0, 6)))
        args = (poses, obstacles, orientation, 0.11, 0.01, 1.2, 0.03, 0.2, 0.2)
        ours = shim("utilities.sensors").simulate_distance_sensors(*args)
        theirs = rps["utilities.sensors"].simulate_distance_sensors(*args)
        np.testing.assert_allclose(ours, theirs, atol=1e-12)

    ic = np.array([[-0.5, 0.5], [0.0, 0.2], [0.0, 1.0]])
    kwargs = dict(
        number_of_robots=2,
        initial_conditions=ic,
        sim_in_real_time=False,
        skip_initialization=True,
        use_distance_sensors=True,
        obstacles=np.array([[[-1.6, -1.0], [1.6, -1.0]], [[1.6, -1.0], [1.6, 1.0]]]),
    )
    rps_shim.seed_like_rps(3)
    ours = shim("robotarium").Robotarium(**kwargs)
    np.random.seed(3)
    random.seed(3)
    theirs = rps["robotarium"].Robotarium(**kwargs)
    for k in range(40):
        for r in (ours, theirs):
            r.get_poses()
            r.set_velocities(np.arange(2), np.array([[0.1, 0.05], [0.5, -0.3 + 0.01 * k]]))
            r.step()
        np.testing.assert_allclose(ours.get_distances(), theirs.get_distances(), atol=1e-12)
        for getter in ("get_accelerations", "get_gyros", "get_magnetic_fields", "get_orientations"):
            np.testing.assert_allclose(
                getattr(ours, getter)(), getattr(theirs, getter)(), atol=1e-9, err_msg=getter
            )
    np.testing.assert_array_equal(ours.get_encoders(), theirs.get_encoders())
    assert rps_shim.get_rng().rand() == np.random.rand()
    assert rps_shim.get_rng().stdlib.random() == random.random()


def test_distance_sensor_noise_statistics_match_rps(rps):
    # One robot 0.44 m from a wall (sensor 3): 4000 readings from each simulator. Dropout 3.5 %,
    # outliers 1.4 % of the rest, Gaussian sigma 3 % of 0.44 m: the fractions and moments agree
    # within sampling error (binomial sd of 0.035 over 4000 draws: 0.003).
    poses = np.array([[0.0], [0.0], [0.0]])
    walls = np.array([[[0.5, -1.0], [0.5, 1.0]]])
    orientation = shim("robotarium").Robotarium.DISTANCE_SENSORS_ORIENTATION
    args = (poses, walls, orientation, 0.11, 0.01, 1.2, 0.03, 0.035, 0.014)
    np.random.seed(0)
    samples = {
        "shim": np.array(
            [shim("utilities.sensors").simulate_distance_sensors(*args)[3, 0] for _ in range(4000)]
        ),
        "rps": np.array(
            [rps["utilities.sensors"].simulate_distance_sensors(*args)[3, 0] for _ in range(4000)]
        ),
    }
    stats = {}
    for name, d in samples.items():
        near = np.abs(d - 0.44) < 5 * 0.03 * 0.44
        stats[name] = ((d == -1).mean(), (~near & (d != -1)).mean(), d[near].mean(), d[near].std())
    (a_drop, a_out, a_mean, a_std), (b_drop, b_out, b_mean, b_std) = stats["shim"], stats["rps"]
    assert a_drop == pytest.approx(b_drop, abs=0.012)
    assert a_out == pytest.approx(b_out, abs=0.008)
    assert a_mean == pytest.approx(b_mean, abs=0.002)
    assert a_std == pytest.approx(b_std, rel=0.1)


def test_robotarium_distance_readings_match_rps_without_noise(rps, monkeypatch):
    # The distance-sensor example's setting (5 robots, arena walls as obstacles): same poses and,
    # with the noise switched off in both, the same readings and endpoints at every step.
    ic = np.array(
        [[-1.2, -0.6, 0.0, 0.0, 0.6], [0.0, 0.0, 0.6, -0.6, 0.0], [0.0, 0.5, 1.0, 2.0, 3.0]]
    )
    walls = np.array(
        [
            [[-1.6, -1.0], [1.6, -1.0]],
            [[-1.6, 1.0], [1.6, 1.0]],
            [[-1.6, -1.0], [-1.6, 1.0]],
            [[1.6, -1.0], [1.6, 1.0]],
        ]
    )
    runs = []
    for sim in (shim("robotarium"), rps["robotarium"]):
        for name in (
            "DISTANCE_SENSOR_ERROR",
            "DISTANCE_SENSOR_DROPOUT_PROB",
            "DISTANCE_SENSOR_OUTLIER_PROB",
        ):
            monkeypatch.setattr(sim.Robotarium, name, 0.0)
        r = sim.Robotarium(
            number_of_robots=5,
            initial_conditions=ic.copy(),
            obstacles=walls,
            use_distance_sensors=True,
            sim_in_real_time=False,
            skip_initialization=True,
        )
        readings = []
        for k in range(20):
            r.get_poses()
            r.set_velocities(np.arange(5), np.tile([[0.1], [0.8 if k % 2 else -0.4]], (1, 5)))
            r.step()
            readings.append((r.get_distances(), r.get_distance_endpoints()))
        runs.append(readings)
    for (d_ours, e_ours), (d_theirs, e_theirs) in zip(*runs, strict=True):
        np.testing.assert_allclose(d_ours, d_theirs, atol=1e-12)
        np.testing.assert_allclose(e_ours, e_theirs, atol=1e-12)


def test_obstacles_given_as_points_fail_in_both(rps):
    # rps keeps the (M, 2) array and fails with IndexError where it first indexes it as (M, 2, 2):
    # drawing (show_figure=True) or the distance sensors' first step. The shim fails at once.
    points = np.array([[0.5, 0.5], [-0.5, 0.2]])
    ic = np.zeros((3, 1))
    with pytest.raises(IndexError):
        rps["robotarium"].Robotarium(
            number_of_robots=1,
            initial_conditions=ic,
            obstacles=points,
            show_figure=True,
            skip_initialization=True,
        )
    r = rps["robotarium"].Robotarium(
        number_of_robots=1,
        initial_conditions=ic,
        obstacles=points,
        use_distance_sensors=True,
        skip_initialization=True,
        sim_in_real_time=False,
    )
    r.get_poses()
    with pytest.raises(IndexError):
        r.step()
    with pytest.raises(ValueError, match=r"\(M, 2, 2\).*got shape \(2, 2\)"):
        shim("robotarium").Robotarium(
            number_of_robots=1, initial_conditions=ic, obstacles=points, skip_initialization=True
        )


def test_unknown_keywords_are_ignored_by_both(rps):
    rng = np.random.default_rng(4)
    ic = np.array([[0.0, 0.6], [0.0, 0.2], [0.0, 1.0]])
    commands = rng.uniform(-1, 1, (20, 2, 2)) * [[0.2], [2.0]]
    with pytest.warns(UserWarning, match="'show_figures'"):
        shim("robotarium").Robotarium(
            number_of_robots=2, show_figures=True, skip_initialization=True
        )
    ours = _run_commands(shim("robotarium"), ic, commands, show_figures=True, speed=3)
    theirs = _run_commands(rps["robotarium"], ic, commands, show_figures=True, speed=3)
    np.testing.assert_allclose(ours[0], theirs[0], atol=1e-12)
    assert ours[1:] == theirs[1:]


@pytest.mark.parametrize("tight", [False, True])
def test_private_solve_qp_matches_rps(rps, tight, request):
    # The QP helper the distance-sensor example imports: min ||v - vhat||^2 s.t. A v <= b, by
    # cvxopt with the global options, as rps: the same answer (also its inexact one at rps's
    # 1e-2 tolerances) and None where rps gets None.
    if tight:
        request.getfixturevalue("tight_cvxopt")
    rng = np.random.default_rng(9)
    ours_qp = shim("utilities.barrier_certificates")._solve_qp
    theirs_qp = rps["utilities.barrier_certificates"]._solve_qp
    solved = 0
    for _ in range(40):
        n = int(rng.integers(1, 4))
        vhat = rng.uniform(-0.3, 0.3, (2, n))
        A = rng.normal(size=(int(rng.integers(1, 10)), 2 * n))
        b = rng.uniform(-0.05, 0.2, A.shape[0])
        theirs = theirs_qp(n, vhat, A, b)
        ours = ours_qp(n, vhat, A, b)
        assert (ours is None) == (theirs is None)
        if theirs is not None:
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
            solved += 1
    assert solved > 20
    infeasible = (np.zeros(2), np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([-1.0, -1.0]))
    assert ours_qp(1, *infeasible) is None and theirs_qp(1, *infeasible) is None
