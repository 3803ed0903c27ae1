"""Trackability (docs/guarantee.md §2): hand values; the invariant over simulated hold sequences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf import BoxInputSet, ExpertTube, FilterError, WheelSpeedLimit
from stl_cbf.held_step import HeldStep, HeldStepCBF, HeldStepStatus
from stl_cbf.trackability import (
    hold_steps,
    is_trackable,
    speed_range,
    trackability_bound,
    turn_then_track,
)

DT = 0.033  # rps TIME_STEP
U = BoxInputSet.paper() & WheelSpeedLimit(max_wheel_speed=12.5 * 0.99)  # the maze's U
SIGMA = 0.2  # the expert's speed [m/s] (Section V)
CBF = HeldStepCBF(U, alpha=2.0)
STEP = HeldStep()


def test_hold_steps_and_speed_range_by_hand():
    assert hold_steps(0.25, DT) == 8  # 7 * 0.033 = 0.231 < 0.25 <= 8 * 0.033
    assert hold_steps(8 * DT, DT) == 8  # an exact multiple stays 8 despite rounding
    assert hold_steps(0.01, DT) == 1
    assert speed_range(U, 0.0) == pytest.approx(0.198)  # 0.016 * 12.5 * 0.99
    assert speed_range(U, math.pi / 4) == pytest.approx(0.198 - 0.055 * math.pi / 4)
    assert speed_range(U, 1.0) == 0.0  # beyond the box's pi/4


def test_aligned_robot_only_falls_behind_by_the_speed_deficit():
    # delta = 0: per step the centre advances 0.2 dt, the robot 0.198 dt: g = 0.002 * 0.033.
    b = trackability_bound(0.01, 0.0, input_set=U)
    assert b.steps == 8
    g = 0.002 * DT
    np.testing.assert_allclose(np.diff(b.distances), g)
    assert b.bound == pytest.approx(8 * g)  # 0.528 mm
    # D_k = k g: the condition g^2 ((k + 1)^2 - (1 - alpha dt) k^2) <= alpha dt rho^2 binds at
    # the last step, k = 7: rho_min = g sqrt((64 - 0.934 * 49) / 0.066) = 16.62 g = 1.10 mm
    assert b.binding_step == 7
    assert b.min_radius == pytest.approx(g * math.sqrt((64 - 0.934 * 49) / 0.066))
    assert b.trackable and not is_trackable(0.001, 0.0, input_set=U)


def test_perpendicular_robot_without_turning_stands_still():
    # delta = pi/2, no turn: driving is worse than standing (2 sin(pi/4) > 1): g = 0.2 dt.
    b = trackability_bound(0.1, math.pi / 2, input_set=U, turn_rate=0.0)
    assert b.bound == pytest.approx(8 * SIGMA * DT)  # 5.28 cm
    g = SIGMA * DT  # as above with g = 6.6 mm: rho_min = 10.97 cm
    assert b.min_radius == pytest.approx(g * math.sqrt((64 - 0.934 * 49) / 0.066))
    np.testing.assert_allclose(b.headings, math.pi / 2)


def test_a_hold_covering_the_period_makes_any_tube_trackable():
    # turn_first's re-timed expert holds x0 while the robot turns: nothing moves for 0.3 s.
    b = trackability_bound(1e-4, 2.0, input_set=U, hold=0.3)
    assert b.bound == 0.0 and b.trackable
    # the headings fall by dt * pi / 4 per step at the best turn rate, U's largest
    assert b.turn_rate == pytest.approx(math.pi / 4)
    assert b.headings[1] == pytest.approx(2.0 - DT * math.pi / 4)


def test_reversing_is_counted_for_a_centre_behind_the_robot():
    # delta = pi (the centre leaves backwards), no turn: the robot reverses at 0.198 m/s.
    b = trackability_bound(0.01, math.pi, input_set=U, turn_rate=0.0)
    assert b.bound == pytest.approx(8 * 0.002 * DT)


def test_bad_arguments_name_the_fix():
    with pytest.raises(FilterError, match="rho"):
        trackability_bound(-0.1, 0.0, input_set=U)
    with pytest.raises(FilterError, match="heading"):
        trackability_bound(0.1, 0.0, input_set=U, Q=[1.0, 1.0, 0.5])
    with pytest.raises(FilterError, match="turn_rate"):
        trackability_bound(0.1, 0.0, input_set=U, turn_rate=2.0)
    with pytest.raises(FilterError, match="alpha dt"):
        trackability_bound(0.1, 0.0, input_set=U, alpha=100.0)


SAMPLE_DT = DT / 3  # expert knots fall inside the held steps
SAMPLES = 40  # 0.44 s of expert, beyond the 8 held steps (0.264 s)


@given(
    theta0=st.floats(-math.pi, math.pi),
    delta0=st.floats(-math.pi, math.pi),
    hold_samples=st.integers(0, 30),
    bend=st.sampled_from([0.0, 0.05, 0.3]),
    speeds=st.lists(st.floats(0.0, 1.0), min_size=SAMPLES, max_size=SAMPLES),
    turns=st.lists(st.floats(-1.0, 1.0), min_size=SAMPLES, max_size=SAMPLES),
    factor=st.floats(1.0, 3.0),
)
def test_trackable_tubes_keep_the_held_step_set_non_empty_until_the_next_query(
    theta0, delta0, hold_samples, bend, speeds, turns, factor
):
    # (A1): the centre holds for hold_samples knots, then moves at <= 0.2 m/s within `bend` of
    # psi = theta0 + delta0. The tube's radius is factor * rho_min, so the bound says trackable.
    psi = theta0 + delta0
    points = [np.zeros(2)]
    for k in range(1, SAMPLES):
        if k <= hold_samples:
            points.append(points[-1])
            continue
        direction = psi + bend * turns[k]
        step = SIGMA * speeds[k] * SAMPLE_DT
        points.append(points[-1] + step * np.array([math.cos(direction), math.sin(direction)]))
    values = np.column_stack([np.array(points), np.zeros(SAMPLES)])
    hold = hold_samples * SAMPLE_DT
    bound = trackability_bound(1.0, delta0, input_set=U, hold=hold, bend=bend)
    rho = max(bound.min_radius * factor, 1e-4)
    assert trackability_bound(rho, delta0, input_set=U, hold=hold, bend=bend).trackable
    tube = ExpertTube(values, SAMPLE_DT, rho=rho, lipschitz=1.0, Q=[1.0, 1.0, 0.0])
    pose = np.array([0.0, 0.0, theta0])
    for k in range(bound.steps):  # every held step until the next query, the last one included
        S = CBF.admissible_set(tube, pose, k * DT)
        assert not S.is_empty
        s_next = tube.reference((k + 1) * DT)[0]
        u = turn_then_track(pose, s_next, psi, bound.turn_rate, U)
        result = S.project(u)
        assert result.status is HeldStepStatus.OK  # the policy's command is in the set
        pose = STEP.next_pose(pose, result.u)
        # the invariant of the proof: d_{k+1} <= D_{k+1}, and the condition at the level
        assert math.hypot(*(pose[:2] - s_next[:2])) <= bound.distances[k + 1] + 1e-12
        assert tube.value(pose, (k + 1) * DT) >= S.level - 1e-15
        assert tube.value(pose, (k + 1) * DT) >= 0.0


def test_expert_motion_reads_hold_direction_bend_and_speed():
    from stl_cbf.trackability import expert_motion

    dt = 0.05
    # holds 2 samples, then 1 cm east, then 1 cm north (an L at 0.2 m/s)
    values = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.01, 0, 0], [0.01, 0.01, 0]])
    m = expert_motion(values, dt, duration=1.0)
    assert m.hold == pytest.approx(0.1)
    assert m.direction == pytest.approx(math.pi / 4)  # the middle of east and north
    assert m.bend == pytest.approx(math.pi / 4)
    assert m.speed == pytest.approx(0.2)
    # only the segments that start before `duration` count: the east leg alone
    m = expert_motion(values, dt, duration=0.15)
    assert (m.direction, m.bend) == (0.0, 0.0)
    assert expert_motion(values, dt, duration=0.1).direction is None  # still holding


def _expert(start, psi, hold_samples, bend, speeds, turns):
    """Samples (SAMPLES, 3) of an (A1) expert from ``start``: hold, then <= 0.2 m/s near psi."""
    points = [np.array(start, dtype=float)]
    for k in range(1, SAMPLES):
        if k <= hold_samples:
            points.append(points[-1])
            continue
        direction = psi + bend * turns[k % len(turns)]
        step = SIGMA * speeds[k % len(speeds)] * SAMPLE_DT
        points.append(points[-1] + step * np.array([math.cos(direction), math.sin(direction)]))
    return np.column_stack([np.array(points), np.zeros(SAMPLES)])


query = st.tuples(
    st.floats(-math.pi, math.pi),  # the expert's direction psi
    st.integers(0, 30),  # hold samples
    st.sampled_from([0.0, 0.1, 0.3]),  # bend
    st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),  # speed profile (cycled)
    st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),  # direction profile (cycled)
    st.floats(0.001, 0.15),  # the expert's rho
)


@given(st.floats(-math.pi, math.pi), st.lists(query, min_size=4, max_size=4))
def test_the_switching_rule_keeps_every_held_step_feasible_across_queries(theta0, queries):
    # docs/guarantee.md §2.5: at each query the new tube if trackable, else the held tube at x0
    # (rho = 0, always trackable); the induction over queries then covers every held step.
    pose = np.array([0.1, -0.2, theta0])
    for psi, hold_samples, bend, speeds, turns, rho in queries:
        delta = psi - pose[2]
        hold = hold_samples * SAMPLE_DT
        bound = trackability_bound(rho, delta, input_set=U, hold=hold, bend=bend)
        if bound.trackable:
            values = _expert(pose[:2], psi, hold_samples, bend, speeds, turns)
            tube = ExpertTube(values, SAMPLE_DT, rho=rho, lipschitz=1.0, Q=[1.0, 1.0, 0.0])
            rate = bound.turn_rate
        else:  # the held tube: s = x0, rho = min(Delta P = 0, OA(x0)) = 0
            values = np.repeat([[pose[0], pose[1], 0.0]], 2, axis=0)
            tube = ExpertTube(values, SAMPLE_DT, rho=0.0, lipschitz=1.0, Q=[1.0, 1.0, 0.0])
            rate = math.pi / 4
        for k in range(hold_steps(0.25, DT)):
            S = CBF.admissible_set(tube, pose, k * DT)
            assert not S.is_empty
            u = turn_then_track(pose, tube.reference((k + 1) * DT)[0], psi, rate, U)
            result = S.project(u)
            assert result.status is HeldStepStatus.OK
            pose = STEP.next_pose(pose, result.u)
            assert tube.value(pose, (k + 1) * DT) >= max(S.level, 0.0) - 1e-15


def test_alpha_zero_certifies_a_held_centre_and_no_moving_one():
    # alpha = 0: h_{k+1} >= h_k. The condition need_k <= alpha dt rho^2 becomes need_k <= 0 for
    # every rho (module docstring). A centre that holds all period with the robot on it: D = 0,
    # g = 0, need = 0 at every step, so rho_min = 0 (even a point tube, rho = 0, is certified).
    held = trackability_bound(0.0, 0.3, input_set=U, alpha=0.0, hold=1.0)
    assert held.trackable and held.min_radius == 0.0 and held.bound == 0.0
    # a centre that moves: g_0 = 0.002 dt > 0 even for an aligned robot, so need_0 > 0 = alpha dt
    # rho^2 for every rho: rho_min = inf (docs: the robot would have to land on s(t_1) exactly)
    moving = trackability_bound(10.0, 0.0, input_set=U, alpha=0.0)
    assert not moving.trackable and moving.min_radius == math.inf
    # the held-step set agrees: with alpha = 0 and the robot on the centre, level = h_0 = rho^2
    # asks for the next pose exactly on s(t_1), which moves 0.2 dt along y, perpendicular to the
    # heading theta = 0: the budget is -b^2 = -(0.2 dt)^2 < 0, the set is empty
    tube = ExpertTube(np.array([[0.0, 0.0, 0.0], [0.0, SIGMA * DT, 0.0]]), DT, rho=0.05,
                      lipschitz=1.0, Q=(1.0, 1.0, 0.0))  # fmt: skip
    stage = HeldStepCBF(U, alpha=0.0)
    assert stage.level(0.0025) == 0.0025
    assert stage.admissible_set(tube, [0.0, 0.0, 0.0], 0.0).is_empty
    # ... and on a held centre the standing command keeps h: the set is not empty
    still = ExpertTube(np.zeros((2, 3)), DT, rho=0.05, lipschitz=1.0, Q=(1.0, 1.0, 0.0))
    result = stage.filter(still, [0.0, 0.0, 0.4], 0.0, [0.1, 0.2])
    assert result.status is HeldStepStatus.PROJECTED and result.u[0] == pytest.approx(0.0)
    assert result.h_next >= result.level == 0.05 * 0.05  # h(x_0) = rho^2


def test_alpha_outside_its_range_names_the_value_and_the_fix():
    with pytest.raises(FilterError, match=r"alpha dt = 40.0 \* 0.033 > 1.*0 <= alpha <= 1 / dt"):
        HeldStepCBF(U, alpha=40.0)
    with pytest.raises(FilterError, match=r"alpha = -1\.0"):
        HeldStepCBF(U, alpha=-1.0)
    with pytest.raises(FilterError, match=r"alpha dt = 40 \* 0.033 = 1.32: expected 0 <="):
        trackability_bound(0.1, 0.0, input_set=U, alpha=40)
    with pytest.raises(FilterError, match="alpha = -1"):
        trackability_bound(0.1, 0.0, input_set=U, alpha=-1.0)
