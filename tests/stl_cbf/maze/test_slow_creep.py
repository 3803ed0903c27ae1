"""The slow creep and the turning hold (``slow_creep``, ``turning_hold``; stl_cbf/maze/
reachable_hold.py; docs/hardware_like.md Eq. (S1)-(S3), (T1)).

* the slow creep by hand: the same N (and rho) as the fast creep, sent as k N steps at v_c / k
  with k = floor((m - settle) / N) from the horizon's command count m and the lag's settle
  steps; the same end point; k times less progress spent per query period;
* the turning hold by hand: facing across the goal direction no creep along the heading
  reaches the target, a turn of pi/2 in M = round((pi/2) / (dt omega_max)) = 61 steps does, and
  the reference is still the model's own trajectory under the commands sent;
* off (the default) both leave the hold as it was, and the switches refuse to run without the
  reachable hold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.latency import lag_blend
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.reachable_hold import CREEP_SPEED, hold_reference, open_loop_poses

DT = 0.033
BETA = lag_blend(DT, 0.1)  # 1 - exp(-0.33)
OMEGA_MAX = math.pi / 4
# settle = ceil(ln(1e-12) / ln(1 - beta)) = ceil(27.631 / 0.33) = ceil(83.73) = 84 steps; the
# horizon: ceil(10 / 0.033) + 1 = 305 poses, so m = 304 commands without pending ones
SETTLE, M = 84, 304


def _query():
    """A real expert query of environment 3 from the ego's start cell (as test_reachable_hold)."""
    from stl_cbf.maze.environment import generate_environment
    from stl_cbf.maze.expert import ExpertPlanner

    env = generate_environment(3)
    poses = np.array(env.initial_poses(), dtype=float)
    return env, ExpertPlanner(env).query(poses[:, 0], poses[:2, 1:].T, False)


def _heading_to_goal(q):
    c, x0 = q.path_distance.center, q.x0
    return math.atan2(c[1] - x0[1], c[0] - x0[0])


def _hold(env, q, pose, **kw):
    return hold_reference(q, pose, [0.0, 0.0], [], beta=BETA, dt=DT, target=0.01,
                          static_centers=env.static_centers, samples=40, **kw)  # fmt: skip


def test_slow_creep_is_the_fast_creep_spread_over_the_horizon():
    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q)]
    fast = _hold(env, q, pose)
    slow = _hold(env, q, pose, spread=True)
    # the fast creep: N = ceil(0.01 / (0.033 * 0.05)) = 7 (test_reachable_hold); k by hand
    k = (M - SETTLE) // 7
    assert k == 31
    assert (fast.creep_steps, fast.spread) == (7, 1)
    assert (slow.creep_steps, slow.direction, slow.spread) == (7, 1, k)
    # the same distance, 7 dt v_c = 11.55 mm straight at the goal: the same rho (Eq. (S2))
    assert slow.rho == pytest.approx(fast.rho, abs=1e-9)
    assert slow.rho == pytest.approx(7 * DT * CREEP_SPEED, abs=1e-9)
    assert np.all(slow.commands == [CREEP_SPEED / k, 0.0])  # 40 samples < k N = 217 steps
    # the reference is the model's own states under the commands sent (h = rho^2 on it)
    cmd = np.zeros((M, 2))
    cmd[: 7 * k, 0] = CREEP_SPEED / k
    want = open_loop_poses(pose, [0.0, 0.0], [], cmd, BETA, DT)
    assert np.array_equal(slow.values, want[:40])
    end_fast = open_loop_poses(pose, [0.0, 0.0], [], np.vstack(
        [fast.commands, np.zeros((M - 40, 2))]), BETA, DT)[-1]  # fmt: skip
    assert np.allclose(want[-1, :2], end_fast[:2], rtol=0, atol=1e-12)
    # progress spent (Eq. (S3)): while both still creep (j <= N = 7) the model is linear in the
    # command, so the slow creep has moved exactly 1/k as far; over the 0.25 s query period
    # (8 steps) the fast one has moved ~ 9 mm, the slow one 0.3 mm
    for j in range(1, 8):
        moved_fast = math.dist(fast.values[j, :2], pose[:2])
        moved_slow = math.dist(slow.values[j, :2], pose[:2])
        assert moved_slow == pytest.approx(moved_fast / k, rel=1e-9)
    assert (
        math.dist(slow.values[8, :2], pose[:2])
        < 0.0004
        < 0.008
        < math.dist(fast.values[8, :2], pose[:2])
    )


def test_slow_creep_off_and_no_creep_leave_the_hold_as_it_was():
    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q)]
    a, b = _hold(env, q, pose), _hold(env, q, pose, spread=False, turn_rate=0.0)
    assert np.array_equal(a.values, b.values) and np.array_equal(a.commands, b.commands)
    assert (a.spread, a.turn_steps) == (1, 0)
    # the coast alone reaches a tiny target (N = 0): nothing to spread
    coast = hold_reference(q, pose, [0.2, 0.0], [], beta=BETA, dt=DT, target=1e-6,
                           static_centers=env.static_centers, samples=17,
                           spread=True)  # fmt: skip
    assert (coast.creep_steps, coast.spread) == (0, 1)


def test_turning_hold_turns_towards_the_goal_when_no_straight_creep_reaches_it():
    env, q = _query()
    th = _heading_to_goal(q) + math.pi / 2  # across the goal direction
    pose = [q.x0[0], q.x0[1], th]
    straight = _hold(env, q, pose)
    # along the heading the distance to c shrinks only to second order: not to 1 cm in 0.1 m
    assert straight is None or straight.rho < 0.01
    turned = _hold(env, q, pose, turn_rate=OMEGA_MAX)
    # Delta = -pi/2 (from rest the settled heading is th): M = ceil(1.5708 / 0.025918) = 61
    steps = math.ceil((math.pi / 2) / (DT * OMEGA_MAX))
    assert steps == 61 and turned.turn_steps == steps and turned.direction == 1
    rate = -(math.pi / 2) / (steps * DT)  # the turn to the right, |rate| <= omega_max
    assert abs(rate) <= OMEGA_MAX
    assert np.all(turned.commands == [0.0, rate])  # the 40 samples are all in the turn
    # facing the goal, the creep is the straight one from rest: N = 7, rho = 7 dt v_c = 11.55 mm
    # up to the turn's tail: the creep starts while the lag still turns (the applied rate
    # decays from |rate| (1 - beta)^j, in all dt |rate| (1 - beta) / beta = 0.0659 rad), so its
    # first steps point off by < 0.0659 rad: rho in [11.55 cos(0.066), 11.55] = [11.525, 11.55]
    assert turned.creep_steps == 7
    tail = DT * abs(rate) * (1 - BETA) / BETA
    assert 0.0658 < tail < 0.0659
    assert 7 * DT * CREEP_SPEED * math.cos(tail) <= turned.rho <= 7 * DT * CREEP_SPEED + 1e-12
    # the turn in place does not move the ego (from rest, v = 0): only the heading changes
    assert np.allclose(turned.values[: steps + 1, :2], pose[:2], rtol=0, atol=0)
    cmd = np.zeros((M, 2))
    cmd[:steps, 1], cmd[steps : steps + 7, 0] = rate, CREEP_SPEED
    full = open_loop_poses(pose, [0.0, 0.0], [], cmd, BETA, DT)
    assert np.array_equal(turned.values, full[:40])  # the model's own trajectory
    assert full[-1, 2] == pytest.approx(_heading_to_goal(q), abs=1e-9)  # the lag's unit gain


def test_the_turn_never_asks_for_more_than_omega_max():
    from stl_cbf.maze.reachable_hold import _turn_towards

    # 0.03 rad is 1.16 steps of omega_max: 2 steps of 0.03 / (2 * 0.033) = 0.4545 rad/s (one
    # step would need 0.909 > pi/4, which the filter's U would clip and the model not follow)
    steps, rate, sigma = _turn_towards([0.0, 0.0, 0.0], [0.0, 0.0], [], [1.0, math.tan(0.03)],
                                       BETA, DT, SETTLE, OMEGA_MAX)  # fmt: skip
    assert (steps, sigma) == (2, 1) and rate == pytest.approx(0.03 / (2 * DT), rel=1e-12)
    # behind the ego: back up (sigma = -1) with the smaller turn, pi - 2.5 = 0.6416 rad to the
    # right; 0.6416 / 0.025918 = 24.76 -> 25 steps
    centre = [math.cos(2.5), math.sin(2.5)]
    steps, rate, sigma = _turn_towards([0.0, 0.0, 0.0], [0.0, 0.0], [], centre, BETA, DT,
                                       SETTLE, OMEGA_MAX)  # fmt: skip
    assert (steps, sigma) == (25, -1) and rate == pytest.approx(-(math.pi - 2.5) / (25 * DT))
    assert abs(rate) <= OMEGA_MAX
    # under half a step of omega_max (0.013 rad): no turn
    tiny = [1.0, math.tan(0.01)]
    assert _turn_towards([0.0, 0.0, 0.0], [0.0, 0.0], [], tiny, BETA, DT, SETTLE, OMEGA_MAX) is None


def test_turning_hold_with_the_slow_creep():
    env, q = _query()
    pose = [q.x0[0], q.x0[1], _heading_to_goal(q) - math.pi / 2]
    ref = _hold(env, q, pose, spread=True, turn_rate=OMEGA_MAX)
    k = (M - SETTLE - 61) // 7  # the turn's steps come out of the horizon: 159 // 7 = 22
    assert (ref.turn_steps, ref.creep_steps, ref.spread) == (61, 7, k)
    assert 7 * DT * CREEP_SPEED * math.cos(0.067) <= ref.rho <= 7 * DT * CREEP_SPEED + 1e-12


def test_the_switches_need_the_reachable_hold():
    with pytest.raises(ScenarioError, match=r"slow_creep .* needs reachable_hold = true"):
        TrialParameters(slow_creep=True)
    with pytest.raises(ScenarioError, match=r"turning_hold .* needs reachable_hold = true"):
        TrialParameters(turning_hold=True)
    on = {"reachable_hold": True, "latency_predictor": True, "hold_radius": 0.01}
    assert TrialParameters(**on, slow_creep=True, turning_hold=True).turning_hold
    assert TrialParameters().slow_creep is False and TrialParameters().turning_hold is False
    assert not TrialParameters.paper_literal().slow_creep
    assert not TrialParameters.paper_literal().turning_hold
