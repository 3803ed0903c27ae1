"""The reachable hold (stl_cbf/maze/reachable_hold.py; docs/hardware_like.md Eq. (H1)-(H7)).

* the model's poses by hand (lag, latency) and against the shim's noiseless hardware-like mode
  (exact to 1e-12);
* the hold reference on hand-computed cases: the coast-down of 0.2 m/s straight at the goal
  (rho = D of Eq. (H2)), a creep from rest (rho = N dt v_c, N by hand), pending commands (the
  reference holds the states they force); rho > 0 is the formula's own robustness;
* Eq. (H4) as a property against the shim with pose noise: the true states stay within
  ||nu|| + |phi| D_j of the reference built from the measured pose;
* a small end-to-end trial: with the switch on, no step after a reachable hold query leaves h >= 0
  under the noiseless lag, where the point tube does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.latency import lag_blend
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.reachable_hold import (
    CREEP_SPEED,
    MAX_CREEP,
    coast_distance,
    hold_reference,
    open_loop_poses,
)

DT = 0.033
BETA = lag_blend(DT, 0.1)  # 1 - exp(-0.33) = 0.28107...


def test_open_loop_poses_by_hand():
    # dt = 0.1, beta = 0.5, from rest at the origin facing +x, v = 0.2 twice: the applied speed
    # is 0.1 then 0.15, so x = 0.01 then 0.025
    poses = open_loop_poses([0.0, 0.0, 0.0], [0.0, 0.0], [], [[0.2, 0.0], [0.2, 0.0]], 0.5, 0.1)
    assert np.allclose(poses[:, 0], [0.0, 0.01, 0.025], rtol=0, atol=1e-15)
    assert np.all(poses[:, 1:] == 0.0)
    # a pending command acts first (latency 1): (0.2, 0) pending, then 0 sent: 0.1, then 0.05
    poses = open_loop_poses([0.0, 0.0, 0.0], [0.0, 0.0], [(0.2, 0.0)], [[0.0, 0.0]], 0.5, 0.1)
    assert np.allclose(poses[:, 0], [0.0, 0.01, 0.015], rtol=0, atol=1e-15)


def test_coast_distance_is_the_limit_of_the_zero_command():
    # Eq. (H2): D = dt v (1 - beta) / beta = 0.033 * 0.2 * 0.71893 / 0.28107 = 16.88 mm
    d = coast_distance(0.2, BETA, DT)
    assert d == pytest.approx(0.033 * 0.2 * math.exp(-0.33) / -math.expm1(-0.33), rel=1e-12)
    assert 0.0168 < d < 0.0170
    poses = open_loop_poses([0.0, 0.0, 0.0], [0.2, 0.0], [], np.zeros((200, 2)), BETA, DT)
    assert poses[-1, 0] == pytest.approx(d, abs=1e-15)
    assert coast_distance(0.2, 1.0, DT) == 0.0  # no lag: the speed is gone in one step


@pytest.mark.parametrize(("latency", "tau"), [(0, 0.1), (1, 0.1), (2, 0.05), (3, 0.0)])
def test_open_loop_poses_equal_the_shims_noiseless_lagged_robot(latency, tau):
    """The reference is the state the lagged robot is in: exact against the shim's mode."""
    import rps_shim
    from rps_shim import hardware_like
    from rps_shim.robotarium import Robotarium

    params = hardware_like.HardwareLikeParams(
        position_noise=0.0, heading_noise=0.0, latency_steps=latency, time_constant=tau,
        dead_zone_v=0.0, dead_zone_omega=0.0,
    )  # fmt: skip
    rng = np.random.default_rng(7 + latency)
    history = [(rng.uniform(-0.15, 0.15), rng.uniform(-0.5, 0.5)) for _ in range(20)]
    plan = np.array([[CREEP_SPEED, 0.0]] * 6 + [[0.0, 0.0]] * 30)
    with rps_shim.headless(True), hardware_like.active(params):
        r = Robotarium(number_of_robots=1, show_figure=False, sim_in_real_time=False,
                       initial_conditions=np.array([[0.1], [-0.2], [0.4]]),
                       skip_initialization=True)  # fmt: skip
    from stl_cbf.maze.latency import LatencyPredictor

    predictor = LatencyPredictor(latency, tau, r.TIME_STEP)
    for u in history:  # some motion first, so the speed and the pending commands are not zero
        r.get_poses()
        predictor.sent(*u)
        r.set_velocities(np.arange(1), np.array(u).reshape(2, 1))
        r.step()
    pose = r.get_poses()[:, 0].tolist()
    want = open_loop_poses(pose, predictor.speed, list(predictor._pending), plan,
                           predictor.beta, r.TIME_STEP)  # fmt: skip
    got = [pose]
    for j, u in enumerate(plan):
        if j:
            got.append(r.get_poses()[:, 0].tolist())
        r.set_velocities(np.arange(1), np.array(u).reshape(2, 1))
        r.step()
    got.append(r.get_poses()[:, 0].tolist())
    n = len(plan) + 1  # the poses up to the last sent command's first step
    assert np.allclose(np.array(got)[:n, :2], want[:n, :2], rtol=0, atol=1e-12)


def _query(heading_at_goal: bool = True):
    """A real expert query of environment 3 from the ego's start cell (its spec, P, OA)."""
    from stl_cbf.maze.environment import generate_environment
    from stl_cbf.maze.expert import ExpertPlanner

    env = generate_environment(3)
    planner = ExpertPlanner(env)
    poses = np.array(env.initial_poses(), dtype=float)
    q = planner.query(poses[:, 0], poses[:2, 1:].T, False)
    return env, q


def _heading_to_goal(q):
    c, x0 = q.path_distance.center, q.x0
    return math.atan2(c[1] - x0[1], c[0] - x0[0])


def test_coast_straight_at_the_goal_gives_rho_equal_to_the_coast_distance():
    env, q = _query()
    th = _heading_to_goal(q)
    pose = [q.x0[0], q.x0[1], th]
    ref = hold_reference(q, pose, [0.2, 0.0], [], beta=BETA, dt=DT, target=1e-6,
                         static_centers=env.static_centers, samples=17)  # fmt: skip
    d = coast_distance(0.2, BETA, DT)
    assert ref is not None and ref.creep_steps == 0  # the coast alone reaches the target
    # Delta P = P(x0) - ||x0 + D u - c|| = D (straight at c); OA(x0) > D here, so rho = D
    assert float(np.min(env_oa(env, q, ref.values))) > d
    assert ref.rho == pytest.approx(d, abs=1e-9)
    # the reference is the coast-down itself, by hand: dist_j = dt v (1 - b)(1 - (1 - b)^j) / b
    j = np.arange(17)
    dist = DT * 0.2 * (1 - BETA) * (1 - (1 - BETA) ** j) / BETA
    assert np.allclose(ref.values[:, 0], q.x0[0] + dist * math.cos(th), rtol=0, atol=1e-14)
    assert np.allclose(ref.values[:, 1], q.x0[1] + dist * math.sin(th), rtol=0, atol=1e-14)
    assert np.all(ref.commands == 0.0)


def env_oa(env, q, points):
    from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance

    return obstacle_avoidance(points, env.static_centers, q.obstacles)


def test_creep_from_rest_reaches_the_target_with_the_fewest_steps():
    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q)]
    # from rest the lag passes the creep's whole distance: N dt v_c (unity gain of the lag);
    # N = ceil(0.01 / (0.033 * 0.05)) = ceil(6.06) = 7, rho = 7 * 1.65 mm = 11.55 mm
    ref = hold_reference(q, pose, [0.0, 0.0], [], beta=BETA, dt=DT, target=0.01,
                         static_centers=env.static_centers, samples=40)  # fmt: skip
    assert ref is not None and (ref.creep_steps, ref.direction) == (7, 1)
    assert ref.rho == pytest.approx(7 * DT * CREEP_SPEED, abs=1e-9)
    assert np.all(ref.commands[:7] == [CREEP_SPEED, 0.0]) and np.all(ref.commands[7:] == 0.0)
    # the centre of the tube is the model's state under the commands at every step: h = rho^2
    want = open_loop_poses(pose, [0.0, 0.0], [], ref.commands, BETA, DT)
    assert np.array_equal(ref.values, want[: len(ref.values)])


def test_facing_away_the_creep_backs_towards_the_goal():
    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q) + math.pi]
    ref = hold_reference(q, pose, [0.0, 0.0], [], beta=BETA, dt=DT, target=0.01,
                         static_centers=env.static_centers, samples=40)  # fmt: skip
    assert ref is not None and (ref.creep_steps, ref.direction) == (7, -1)
    assert ref.rho == pytest.approx(7 * DT * CREEP_SPEED, abs=1e-9)


def test_pending_commands_are_in_the_reference_and_rho_is_the_formulas():
    from stl_cbf.signal import Signal

    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q) + 0.3]
    pending = [(0.15, 0.2), (0.1, -0.1)]  # latency 2: these act at k and k + 1
    ref = hold_reference(q, pose, [0.18, 0.1], pending, beta=BETA, dt=DT, target=0.008,
                         static_centers=env.static_centers, samples=17)  # fmt: skip
    assert ref is not None and ref.rho > 0.0
    # x_{k+1}, x_{k+2} are forced: forward Euler of the lagged speeds by hand
    x, y, th = pose
    wv, ww = 0.18, 0.1
    for j, (uv, uw) in enumerate(pending, 1):
        wv, ww = wv + BETA * (uv - wv), ww + BETA * (uw - ww)
        x, y, th = x + DT * wv * math.cos(th), y + DT * wv * math.sin(th), th + DT * ww
        assert np.allclose(ref.values[j], [x, y, th], rtol=0, atol=1e-15)
    # rho <= the formula's robustness of the reference resampled at the expert's 0.05 s
    t = np.arange(q.values.shape[0]) * q.dt
    full = open_loop_poses(pose, [0.18, 0.1], pending, np.vstack(
        [ref.commands, np.zeros((400, 2))])[: 305 - 2], BETA, DT)  # fmt: skip
    grid = np.arange(full.shape[0]) * DT
    res = np.column_stack([np.interp(t, grid, full[:, i]) for i in range(3)])
    rho_spec = q.spec.robustness(Signal(res, q.dt, exogenous=q.signal.exogenous), 0)
    assert 0.0 < ref.rho <= rho_spec + 1e-12
    assert ref.rho >= 0.008 or ref.creep_steps == math.ceil(0.1 / (DT * CREEP_SPEED))


def test_no_reference_when_no_candidate_has_positive_rho():
    env, q = _query()
    # put the ego on a static obstacle's margin: OA(x0) < 0 bounds every signal's rho below 0
    centre = env.static_centers[0]
    pose = [float(centre[0]) + 0.1, float(centre[1]), 0.0]
    assert hold_reference(q, pose, [0.0, 0.0], [], beta=BETA, dt=DT, target=0.01,
                          static_centers=env.static_centers, samples=17) is None  # fmt: skip


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    v=st.floats(-0.2, 0.2),
    w=st.floats(-0.7, 0.7),
    th=st.floats(-math.pi, math.pi),
    nu=st.tuples(st.floats(-0.005, 0.005), st.floats(-0.005, 0.005)),
    phi=st.floats(-0.05, 0.05),
    creep=st.integers(0, 20),
    sign=st.sampled_from([1.0, -1.0]),
    pending=st.lists(st.tuples(st.floats(-0.2, 0.2), st.floats(-0.7, 0.7)), max_size=3),
)
def test_true_states_stay_within_the_measurement_error_bound_H4(
    v, w, th, nu, phi, creep, sign, pending
):
    """Eq. (H4): built from a measured pose off by (nu, phi), the reference stays within
    ||nu|| + |phi| D_j of the true states (D_j: the reference's path length up to j)."""
    cmd = np.zeros((40, 2))
    cmd[:creep, 0] = sign * CREEP_SPEED
    true = open_loop_poses([0.3, -0.1, th], [v, w], pending, cmd, BETA, DT)
    ref = open_loop_poses([0.3 + nu[0], -0.1 + nu[1], th + phi], [v, w], pending, cmd, BETA, DT)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])
    err = np.hypot(*(true[:, :2] - ref[:, :2]).T)
    assert np.all(err <= math.hypot(*nu) + abs(phi) * length + 1e-12)


def test_bad_switch_values_name_the_field():
    with pytest.raises(ScenarioError, match="needs latency_predictor = true"):
        TrialParameters(reachable_hold=True, hold_radius=0.01)
    with pytest.raises(ScenarioError, match="needs hold_radius > 0"):
        TrialParameters(reachable_hold=True, latency_predictor=True)
    with pytest.raises(ScenarioError, match=r"hold_radius = 0\.01 is used only by reachable_hold"):
        TrialParameters(hold_radius=0.01)
    with pytest.raises(ScenarioError, match="hold_radius must be finite"):
        TrialParameters(reachable_hold=True, latency_predictor=True, hold_radius=-1.0)
    assert TrialParameters().reachable_hold is False
    assert TrialParameters.paper_literal().reachable_hold is False


@pytest.mark.parametrize("name", ["hold_radius", "clearance_radius"])
def test_a_radius_the_creep_cannot_reach_is_refused(name):
    # the creep is at most MAX_CREEP = 0.1 m long, so a hold's rho stays below 0.1 m: a larger
    # radius could never be reached and would silently fall back to the point tube every time
    on = {"reachable_hold": True, "latency_predictor": True, "hold_radius": 0.01}
    if name == "clearance_radius":
        on["clearance_tubes"] = True
    TrialParameters(**{**on, name: MAX_CREEP})  # the largest reachable radius is accepted
    with pytest.raises(ScenarioError, match=rf"{name} = 5\.0 m is more than the reachable hold"):
        TrialParameters(**{**on, name: 5.0})


def _lagged_trial(**changes):
    """Trial 4 of the development seed (campaign seed 1), its first 10 s, under the noiseless
    lag tau = 0.1 s (no latency, the firmware's dead zone), as the sweep's level 0 mm / 0 steps."""
    import rps_shim
    from experiments.runner import trial_seeds
    from experiments.worker import robotarium_bindings
    from rps_shim import hardware_like
    from stl_cbf.maze.trial import run_trial

    env_seed, sim_seed = trial_seeds(1, 4)
    params = TrialParameters(env_seed=env_seed, duration=10.0, skip_initialization=True,
                             latency_predictor=True, actuation_time_constant=0.1,
                             **changes)  # fmt: skip
    hw = hardware_like.HardwareLikeParams(position_noise=0.0, heading_noise=0.0,
                                          latency_steps=0, time_constant=0.1)  # fmt: skip
    with rps_shim.headless(True), rps_shim.rng_scope(sim_seed), hardware_like.active(hw):
        return run_trial(params, robotarium_bindings())


def test_end_to_end_the_reachable_hold_keeps_h_where_the_point_tube_breaks():
    # this trial's expert holds at 6.7 s while the ego moves (found on the development seed)
    point = _lagged_trial()
    reach = _lagged_trial(reachable_hold=True, hold_radius=0.01)
    assert point.metadata["counts"]["hold_queries"] >= 1
    assert reach.metadata["counts"]["reachable_hold"] >= 1
    assert np.nanmin(point.h_post) < 0.0  # the lag breaks the point tube
    assert np.nanmin(reach.h_post) >= 0.0  # the reachable hold keeps h >= 0 at every step
