"""Prioritized space-time planning: profiles by hand, crossings and corridors, properties."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf.patrol.instance import generate
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import PlanningError, plan_all
from stl_cbf.patrol.spacetime import nominal_profile, time_profile

PARAMS = PatrolParameters()
DT = TIME_STEP


def straight(p, q, heading=None):
    """The nominal samples of one straight leg p -> q (heading: the segment's, no turn)."""
    p, q = np.array(p, float), np.array(q, float)
    h = math.atan2(*(q - p)[::-1]) if heading is None else heading
    return nominal_profile([[p, q]], h, PARAMS)


def test_nominal_profile_by_hand():
    # from (0, 0) heading pi/2 to (0.3, 0): the turn of pi/2 at 1 rad/s rests
    # ceil(1.5708 / 0.033) = 48 samples (heading already 0), then 0.3 m at 0.15 m/s is
    # ceil(2 / 0.033) = 61 samples; sample 0 is the start: 1 + 48 + 61 = 110 samples
    nominal, marks = nominal_profile([[np.zeros(2), np.array([0.3, 0.0])]], math.pi / 2, PARAMS)
    assert nominal.shape == (110, 3) and marks == [109]
    assert np.all(nominal[:49, :2] == 0.0) and nominal[0, 2] == math.pi / 2
    assert np.all(nominal[1:, 2] == 0.0)
    assert nominal[-1, :2] == pytest.approx([0.3, 0.0])
    steps = np.hypot(*np.diff(nominal[:, :2], axis=0).T)
    assert steps.max() == pytest.approx(0.3 / 61) and steps.max() <= PARAMS.plan_speed * DT


def test_alone_the_profile_is_the_nominal_one():
    nominal, marks = straight([-0.6, 0.0], [0.6, 0.0])
    sigma = time_profile(nominal, [(marks[0], 0.0, 20.0)], [], 0.3, 0, 700)
    assert sigma.shape == (700,)
    n = len(nominal)
    assert np.array_equal(sigma[:n], np.arange(n)) and np.all(sigma[n:] == n - 1)


def test_two_robots_crossing_are_separated_in_time():
    # robot 0 drives (-0.6, 0) -> (0.6, 0) at 0.15 m/s from t = 0: at the origin at t = 4 s,
    # at x = 0.3 at t = 6 s. Robot 1's nominal (0, -0.6) -> (0, 0.6) is at the origin at 4 s
    # too. With 0.3 m of separation robot 1 cannot be at the origin before robot 0 is 0.3 m
    # past it (t >= 6 s), and it cannot get there before robot 0 arrives (4 s at the
    # earliest): it must wait, and arrive at (0, 0.6) after 6 + 4 = 10 s.
    n = 1213
    nom0, _ = straight([-0.6, 0.0], [0.6, 0.0])
    other = nom0[np.minimum(np.arange(n), len(nom0) - 1), :2]
    nom1, marks = straight([0.0, -0.6], [0.0, 0.6])
    assert np.min(np.hypot(*(nom1[:, :2] - other[: len(nom1)]).T)) < 0.01  # they would meet
    sigma = time_profile(nom1, [(marks[0], 0.0, 40.0)], [other], 0.3, 0, n)
    path = nom1[sigma, :2]
    assert np.min(np.hypot(*(path - other).T)) >= 0.3 - 1e-12  # at every sample
    at_origin = int(np.argmax(path[:, 1] >= 0.0))
    assert at_origin * DT >= 6.0
    arrival = int(np.argmax(sigma == len(nom1) - 1))
    assert arrival * DT >= 10.0
    assert np.all(np.diff(sigma) >= 0) and np.all(np.diff(sigma) <= 1)  # waits or drives


def test_a_corridor_is_entered_after_the_robot_in_it_has_left():
    # another robot rests in a corridor at (0, 0) until t = 10 s, then leaves along +y at
    # 0.15 m/s (at y = 0.3 at t = 12 s). A robot driving (-1, 0) -> (1, 0) through it keeps
    # 0.3 m only if it is at x = 0 after 12 s: it waits before the corridor and then drives.
    n = 1213
    t = DT * np.arange(n)
    other = np.c_[np.zeros(n), np.clip(0.15 * (t - 10.0), 0.0, 0.9)]
    nominal, marks = straight([-1.0, 0.0], [1.0, 0.0])
    sigma = time_profile(nominal, [(marks[0], 0.0, 40.0)], [other], 0.3, 0, n)
    path = nominal[sigma, :2]
    assert np.min(np.hypot(*(path - other).T)) >= 0.3 - 1e-12
    assert int(np.argmax(path[:, 0] >= 0.0)) * DT >= 12.0
    # it waits as late as it can: it leaves its start at once and stops before the corridor
    assert sigma[1] == 1
    stop = path[int(np.argmax(np.diff(sigma) == 0))]
    assert -0.31 <= stop[0] <= -0.29 + 1e-9  # 0.3 m before the resting robot


def test_a_window_that_the_blocker_closes_has_no_profile():
    # the goal is occupied until t = 30 s by another robot, the goal's window ends at 20 s
    n = 1213
    t = DT * np.arange(n)
    other = np.c_[np.full(n, 0.6), np.where(t < 30.0, 0.0, 0.8)]
    nominal, marks = straight([-0.6, 0.0], [0.6, 0.0])
    assert time_profile(nominal, [(marks[0], 0.0, 20.0)], [other], 0.3, 0, n) is None
    late = time_profile(nominal, [(marks[0], 0.0, 40.0)], [other], 0.3, 0, n)
    assert late is not None and int(np.argmax(late == len(nominal) - 1)) * DT >= 30.0


def test_a_region_window_is_met_by_resting_in_it():
    # leg end m must be held at some sample in [a, b] = [5, 6] s although the robot could be
    # there at 4 s: it rests at m from its arrival until 5 s at least (window start)
    nominal, marks = nominal_profile(
        [[np.array([-0.6, 0.0]), np.zeros(2)], [np.zeros(2), np.array([0.0, 0.6])]], 0.0, PARAMS
    )
    m = marks[0]
    sigma = time_profile(nominal, [(m, 5.0, 6.0), (marks[1], 6.0, 20.0)], [], 0.3, 0, 700)
    at_m = np.flatnonzero(sigma == m) * DT
    assert at_m.min() <= 6.0 and at_m.max() >= 5.0


def realisable(values: np.ndarray, params: PatrolParameters) -> bool:
    """Speed <= plan_speed per sample; every heading change followed by a rest of its turn."""
    steps = np.hypot(*np.diff(values[:, :2], axis=0).T)
    if steps.max(initial=0.0) > params.plan_speed * DT + 1e-9:
        return False
    turns = np.flatnonzero(np.abs(np.diff(values[:, 2])) > 1e-9) + 1
    for k in turns:
        turn = abs((values[k, 2] - values[k - 1, 2] + math.pi) % (2 * math.pi) - math.pi)
        rest = math.ceil(turn / params.turn_rate / DT - 1e-9)
        if np.any(steps[k - 1 : k - 1 + rest] > 0) and k > 1:
            return False
    return True


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6))
def test_every_planned_pair_keeps_separation_at_every_sample(seed, n):
    params = PatrolParameters(instance_seed=seed, n_robots=n, n_discs=2)
    try:
        instance = generate(params)
        demos = plan_all(instance, params, instance.specs(), instance.initial_poses())
    except PlanningError:
        return  # an infeasible draw raises, it is never returned as a plan
    for i, demo in enumerate(demos):
        assert demo.rho >= 0.02
        assert demo.rho == instance.spec(i).robustness(demo.signal, 0)  # recomputed
        assert np.allclose(demo.values[0, :2], instance.robots[i].start[:2])
        assert demo.values.shape[0] == instance.horizon_samples + 1
        assert realisable(demo.values, params)
    for a, b in itertools.combinations(demos, 2):
        assert np.min(np.hypot(*(a.values[:, :2] - b.values[:, :2]).T)) >= params.separation - 1e-9


def test_the_delay_planner_is_still_a_switch():
    params = PatrolParameters(instance_seed=4, n_robots=3, coordination="delays")
    instance = generate(params)
    demos = plan_all(instance, params, instance.specs(), instance.initial_poses(), strict=False)
    assert len(demos) == 3 and all(d.rho > 0 for d in demos)
    with pytest.raises(Exception, match="coordination"):
        PatrolParameters(coordination="joint")
