"""The shim's hardware-like mode: off by default, each imperfection as its model says, seeded.

Reference values are computed by hand from the model in ``rps_shim/hardware_like.py``
(dt = 0.033 s, wheel radius r = 0.016 m, base length L = 0.11 m, rps 2.1.0's constants).
"""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import pytest

import rps_shim
from rps_shim import hardware_like as hl
from rps_shim import runner
from rps_shim.hardware_like import HardwareLikeParams
from rps_shim.robotarium import Robotarium

DT, R, L = 0.033, 0.016, 0.11
CASES = Path(__file__).parent / "deploy_cases"
QUIET = dict(
    position_noise=0.0,
    heading_noise=0.0,
    latency_steps=0,
    time_constant=0.0,
    dead_zone_v=0.0,
    dead_zone_omega=0.0,
)  # every imperfection off; each test turns on the one it checks


@pytest.fixture(autouse=True)
def _mode_off(monkeypatch):
    """No process-wide mode or environment variable leaks into or out of a test."""
    monkeypatch.delenv(hl.HARDWARE_LIKE_ENV, raising=False)
    hl.disable()
    yield
    hl.disable()


def _robotarium(params, n=1, poses=None, init=False) -> Robotarium:
    poses = np.zeros((3, n)) if poses is None else poses
    with hl.active(params):
        return Robotarium(
            number_of_robots=n,
            show_figure=False,
            sim_in_real_time=False,
            initial_conditions=poses,
            skip_initialization=not init,
        )


def _drive(r: Robotarium, commands) -> np.ndarray:
    """Step with each (2, N) command; returns the true poses (K + 1, 3, N) from the start."""
    out = [r._poses.copy()]
    for u in commands:
        r.get_poses()
        r.set_velocities(np.arange(r.number_of_robots), np.asarray(u, dtype=float))
        r.step()
        out.append(r._poses.copy())
    return np.array(out)


def _straight(v: float, k: int, n: int = 1) -> list[np.ndarray]:
    return [np.vstack([np.full(n, v), np.zeros(n)])] * k


# ---------------------------------------------------------------------------------------------
# off by default; ideal parameters reproduce the shim
# ---------------------------------------------------------------------------------------------


def _wavy_run(params) -> tuple[np.ndarray, dict, int]:
    rps_shim.seed(3)
    poses = np.array([[-0.5, 0.0, 0.5], [0.0, 0.5, -0.5], [0.0, 1.0, 2.0]])
    r = _robotarium(params, n=3, poses=poses, init=True)
    u = [np.vstack([np.full(3, 0.12), np.full(3, 2.0 * math.sin(0.05 * k))]) for k in range(150)]
    return _drive(r, u), dict(r._errors), r._iteration


def test_off_by_default_and_ideal_parameters_reproduce_the_shim() -> None:
    assert hl.current() is None
    r = _robotarium(None)
    assert r._hardware_like is None
    ideal, errors, iterations = _wavy_run(None)
    same, errors2, iterations2 = _wavy_run(HardwareLikeParams.ideal())
    # the model's own arithmetic (numpy, not the shim's fused float path): equal to rounding
    np.testing.assert_allclose(same, ideal, rtol=0, atol=1e-12)
    assert (errors2, iterations2) == (errors, iterations)  # initialization included
    again, _, _ = _wavy_run(None)
    assert np.array_equal(again, ideal)  # leaving active() restores the ideal shim bit for bit


def test_active_is_per_thread_and_nests() -> None:
    seen = {}
    with hl.active(HardwareLikeParams()):
        thread = threading.Thread(target=lambda: seen.setdefault("thread", hl.current()))
        thread.start()
        thread.join()
        with hl.active(None):
            assert hl.current() is None
        assert hl.current() == HardwareLikeParams()
    assert seen["thread"] is None  # a new thread starts outside the block
    hl.enable(HardwareLikeParams(latency_steps=3))
    assert hl.current().latency_steps == 3
    with hl.active(None):
        assert hl.current() is None  # the block wins over the process default


def test_environment_variable(monkeypatch) -> None:
    monkeypatch.setenv(hl.HARDWARE_LIKE_ENV, "1")
    assert hl.current() == HardwareLikeParams()
    monkeypatch.setenv(hl.HARDWARE_LIKE_ENV, '{"latency_steps": 2, "seed": 7}')
    assert hl.current() == HardwareLikeParams(latency_steps=2, seed=7)
    monkeypatch.setenv(hl.HARDWARE_LIKE_ENV, "0")
    assert hl.current() is None
    monkeypatch.setenv(hl.HARDWARE_LIKE_ENV, "fast")
    with pytest.raises(ValueError, match="RPS_SHIM_HARDWARE_LIKE='fast': use 1"):
        hl.current()


# ---------------------------------------------------------------------------------------------
# each imperfection
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("latency", [1, 2, 5])
def test_latency_delays_the_command_by_whole_steps(latency: int) -> None:
    r = _robotarium(HardwareLikeParams(**dict(QUIET, latency_steps=latency)))
    x = _drive(r, _straight(0.1, latency + 4))[:, 0, 0]
    assert np.all(x[: latency + 1] == 0.0)  # nothing moves for `latency` steps
    # then 0.1 m/s: 3.3 mm per step
    np.testing.assert_allclose(np.diff(x[latency:]), 0.1 * DT, rtol=1e-12)


@pytest.mark.parametrize("tau", [0.033, 0.1, 0.3])
def test_first_order_lag(tau: float) -> None:
    # wheels phi_j = phi* (1 - exp(-j dt / tau)) after step j; x_m = dt r phi* sum_j (...)
    r = _robotarium(HardwareLikeParams(**dict(QUIET, time_constant=tau)))
    m = 30
    x = _drive(r, _straight(0.1, m))[:, 0, 0]
    phi = 0.1 / R  # [rad/s] both wheels
    expected = [DT * R * phi * sum(1 - math.exp(-j * DT / tau) for j in range(1, k + 1))
                for k in range(m + 1)]  # fmt: skip
    np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-15)


def test_saturation_limits_each_wheel() -> None:
    r = _robotarium(HardwareLikeParams(**dict(QUIET, wheel_speed_limit=5.0)))
    x = _drive(r, _straight(0.2, 10))[:, 0, 0]  # 0.2 m/s asks 12.5 rad/s per wheel
    np.testing.assert_allclose(np.diff(x), 5.0 * R * DT, rtol=1e-12)  # 0.08 m/s
    assert r._errors == {}  # the raw command (12.5 rad/s) is within the Robotarium's limit


def test_actuator_warning_counts_the_raw_command_as_the_shim_does() -> None:
    r = _robotarium(HardwareLikeParams(**dict(QUIET, latency_steps=2)))
    _drive(r, _straight(0.3, 4))  # 18.75 rad/s per wheel > 12.5
    assert r._errors == {"exceeded_actuator_limits": 4}
    ideal = _robotarium(None)
    _drive(ideal, _straight(0.3, 4))
    assert ideal._errors == r._errors


def test_firmware_command_dead_zone() -> None:
    params = HardwareLikeParams(**dict(QUIET, dead_zone_v=1e-4, dead_zone_omega=0.01))
    r = _robotarium(params)
    x = _drive(r, [np.array([[5e-5], [0.005]])] * 5)
    assert np.all(x == 0.0)  # |v| < 1e-4 m/s and |omega| < 0.01 rad/s: motors off
    r = _robotarium(params)
    x = _drive(r, [np.array([[2e-4], [0.0]])] * 5)[:, 0, 0]
    np.testing.assert_allclose(x[-1], 5 * 2e-4 * DT, rtol=1e-9)  # above it: drives


def test_wheel_dead_zone() -> None:
    params = HardwareLikeParams(**dict(QUIET, wheel_dead_zone=1.0))
    r = _robotarium(params)
    assert np.all(_drive(r, _straight(0.5 * R, 5)) == 0.0)  # 0.5 rad/s per wheel: stuck
    r = _robotarium(params)
    x = _drive(r, _straight(2.0 * R, 5))[:, 0, 0]  # 2 rad/s per wheel: drives
    np.testing.assert_allclose(x[-1], 5 * 2.0 * R * DT, rtol=1e-12)


def test_wheel_radius_error_makes_a_straight_command_turn() -> None:
    params = HardwareLikeParams(**dict(QUIET, wheel_radius_error=0.02, seed=11))
    eps = 0.02 * np.random.default_rng(11).standard_normal((2, 3))  # the model's first draw
    r = _robotarium(params, n=3, poses=np.array([[-1.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0] * 3]))
    np.testing.assert_array_equal(r._hardware_like.radii, R * (1 + eps))
    poses = _drive(r, _straight(0.1, 1, n=3))
    phi = 0.1 / R
    omega = R * phi * (eps[1] - eps[0]) / L  # (r_R - r_L) phi / L
    np.testing.assert_allclose(poses[1, 2], omega * DT, rtol=1e-12)
    np.testing.assert_allclose(poses[1, 0] - poses[0, 0], DT * R * phi * (1 + eps.mean(axis=0)))


def test_pose_noise_is_on_the_measurement_only() -> None:
    noisy = HardwareLikeParams(**dict(QUIET, position_noise=0.002, heading_noise=0.02, seed=5))
    r = _robotarium(noisy, n=4, poses=np.array([[-1.0, -0.3, 0.3, 1.0], [0.0] * 4, [3.1] * 4]))
    ideal = _robotarium(None, n=4, poses=r._poses.copy())
    errors = []
    for k in range(500):
        u = np.vstack([np.full(4, 0.05), np.full(4, math.cos(0.02 * k))])
        for robot in (r, ideal):
            measured = robot.get_poses()
            if robot is r:
                errors.append(measured - r._poses)
            robot.set_velocities(np.arange(4), u)
            robot.step()
        np.testing.assert_allclose(r._poses, ideal._poses, rtol=0, atol=1e-12)  # open loop
    errors = np.array(errors)  # (500, 3, 4)
    heading = np.arctan2(np.sin(errors[:, 2]), np.cos(errors[:, 2]))  # across the +-pi wrap
    # 2000 draws each: the sample sigma is within 6 % of sigma (> 4 standard errors)
    assert np.std(errors[:, :2]) == pytest.approx(0.002, rel=0.06)
    assert np.std(heading) == pytest.approx(0.02, rel=0.06)
    assert np.all(np.abs(r.get_poses()[2]) <= math.pi)


# ---------------------------------------------------------------------------------------------
# reproducibility
# ---------------------------------------------------------------------------------------------


def _default_run(seed: int | None, shim_seed: int = 0) -> np.ndarray:
    rps_shim.seed(shim_seed)
    r = _robotarium(
        HardwareLikeParams(seed=seed), n=2, poses=np.array([[-0.5, 0.5], [0, 0], [0, 3]])
    )
    measured = []
    for k in range(100):
        measured.append(r.get_poses())
        r.set_velocities(np.arange(2), np.array([[0.1, 0.1], [math.sin(0.1 * k)] * 2]))
        r.step()
    return np.array(measured)


def test_reproducible_from_its_seed_or_the_shim_seed() -> None:
    assert np.array_equal(_default_run(4), _default_run(4))
    assert not np.array_equal(_default_run(4), _default_run(5))
    assert np.array_equal(_default_run(None, 8), _default_run(None, 8))  # from rps_shim.seed(8)
    assert not np.array_equal(_default_run(None, 8), _default_run(None, 9))


def test_the_shim_generator_is_not_advanced() -> None:
    rps_shim.seed(1)
    r = _robotarium(None, n=2, poses=np.zeros((3, 2)))  # (construction draws charger poses)
    before = rps_shim.get_rng().bit_generator.state
    assert hl.attach(r) is None  # mode off: nothing drawn
    with hl.active(HardwareLikeParams(wheel_radius_error=0.01)):
        model = hl.attach(r)  # its own child generator draws the radii
    assert model is not None
    assert rps_shim.get_rng().bit_generator.state == before


# ---------------------------------------------------------------------------------------------
# parameters and the command line
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"position_noise": -0.001}, ValueError, "position_noise = -0.001: must be finite"),
        ({"heading_noise": math.nan}, ValueError, "heading_noise = nan"),
        ({"time_constant": "fast"}, TypeError, "time_constant must be a number"),
        ({"latency_steps": 1.0}, TypeError, "latency_steps must be an int"),
        ({"latency_steps": 31}, ValueError, r"latency_steps = 31: must be in \[0, 30\]"),
        ({"wheel_speed_limit": 0.0}, ValueError, "wheel_speed_limit = 0.0: must be > 0"),
        ({"wheel_radius_error": 0.6}, ValueError, "wheel_radius_error = 0.6"),
        # the Robotarium clips each wheel at 12.5 rad/s first: more has no effect
        ({"wheel_speed_limit": 13.0}, ValueError, r"wheel_speed_limit = 13.0: must be <= 12.5"),
        ({"wheel_speed_limit": math.inf}, ValueError, r"wheel_speed_limit = inf: must be <= 12.5"),
        # a wheel dead zone at or above the saturation zeroes every wheel command
        ({"wheel_dead_zone": 20.0}, ValueError, r"wheel_dead_zone = 20.0: must be < wheel_speed"),
        (
            {"wheel_dead_zone": 5.0, "wheel_speed_limit": 5.0},
            ValueError,
            r"wheel_dead_zone = 5.0: must be < wheel_speed_limit = 5.0",
        ),
        # bounds from rps's initialization: 0.8 * 0.03 m * cos(1.5 * 0.3) = 0.0216 m/s > 0.02,
        # and 2 * 0.2 rad = 0.4 rad/s > 0.3 (hardware_like.MAX_DEAD_ZONE_*)
        ({"dead_zone_v": 0.05}, ValueError, r"dead_zone_v = 0.05: must be <= 0.02"),
        ({"dead_zone_omega": 0.5}, ValueError, r"dead_zone_omega = 0.5: must be <= 0.3"),
        ({"seed": -1}, ValueError, "seed must be a non-negative int"),
    ],
)
def test_bad_parameters_name_the_value(kwargs, error, match) -> None:
    with pytest.raises(error, match=match):
        HardwareLikeParams(**kwargs)


def test_dead_zone_bounds_are_accepted_and_initialization_converges() -> None:
    params = HardwareLikeParams(dead_zone_v=0.02, dead_zone_omega=0.3, seed=0)
    rps_shim.seed(0)
    goal = np.array([[-0.5, 0.5], [0.3, -0.3], [1.0, -2.0]])
    r = _robotarium(params, n=2, poses=goal, init=True)
    err = np.arctan2(np.sin(r._poses[2] - goal[2]), np.cos(r._poses[2] - goal[2]))
    # converged by rps's test (on the pose before the last step): within ~5 cm / 0.2 rad
    assert np.all(np.hypot(*(r._poses[:2] - goal[:2])) < 0.06) and np.all(np.abs(err) < 0.25)


def test_a_stalled_initialization_ends_with_a_message(monkeypatch) -> None:
    # a wheel dead zone of 5 rad/s (allowed: < 12.5) zeroes every command near the goal
    # (2 * 0.2 rad/s * 0.055 m / 0.016 m = 1.4 rad/s for the smallest turn), so rps's loop never
    # ends; the hardware-like path caps it (a smaller cap keeps the test short; without the dead
    # zone the same start converges within it)
    monkeypatch.setattr(hl, "MAX_INITIALIZATION_STEPS", 800)
    goal = np.array([[-0.5, 0.5], [0.3, -0.3], [1.0, -2.0]])
    rps_shim.seed(0)
    _robotarium(HardwareLikeParams(seed=0), n=2, poses=goal, init=True)
    rps_shim.seed(0)
    params = HardwareLikeParams(wheel_dead_zone=5.0, seed=0)
    with pytest.raises(RuntimeError, match=r"did not converge in 800 steps.*robot\(s\) \[0, 1\]"):
        _robotarium(params, n=2, poses=goal, init=True)


def test_the_ideal_initialization_has_no_cap(monkeypatch) -> None:
    monkeypatch.setattr(hl, "MAX_INITIALIZATION_STEPS", 0)  # read only by the hardware-like path
    rps_shim.seed(0)
    goal = np.array([[-0.5, 0.5], [0.3, -0.3], [1.0, -2.0]])
    r = _robotarium(None, n=2, poses=goal, init=True)
    assert r._iteration > 0


def test_infinite_hw_value_gets_the_parameter_wording(capsys) -> None:
    script = str(CASES / "good.py")
    assert runner.main([script, "--hw", "position_noise=inf"]) == 2
    err = capsys.readouterr().err
    assert "position_noise = inf: must be finite and >= 0 (0 turns it off)" in err
    assert "not a number" not in err


def test_from_mapping_rejects_unknown_keys() -> None:
    assert HardwareLikeParams.from_mapping({"latency_steps": 2}).latency_steps == 2
    with pytest.raises(ValueError, match=r"unknown hardware-like parameter\(s\) \['lag'\]"):
        HardwareLikeParams.from_mapping({"lag": 0.1})
    assert HardwareLikeParams.from_mapping(HardwareLikeParams().as_dict()) == HardwareLikeParams()


def test_runner_flag(capsys) -> None:
    # good.py is headless itself; without --headless the runner leaves RPS_SHIM_HEADLESS alone
    script = str(CASES / "good.py")
    assert runner.main([script, "--seed", "1", "--hardware-like"]) == 0
    assert hl.current() == HardwareLikeParams()
    hl.disable()
    assert runner.main([script, "--hw", "latency_steps=2", "--hw", "seed=3"]) == 0
    assert hl.current() == HardwareLikeParams(latency_steps=2, seed=3)
    hl.disable()
    assert runner.main([script, "--hw", "lag=2"]) == 2
    assert "unknown hardware-like parameter(s) ['lag']" in capsys.readouterr().err
    assert runner.main([script, "--hw", "latency_steps"]) == 2
    assert "expected KEY=VALUE" in capsys.readouterr().err
