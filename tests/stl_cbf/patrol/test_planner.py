"""The demonstration planner: timing by hand, clearance geometry, its guarantees as properties."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf.patrol.instance import PatrolInstance, generate
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import (
    LEAD_IN_SLOPE,
    Demonstration,
    GridPlanner,
    PlanningError,
    closest_pair,
    gap,
    lead_in,
    plan_all,
    plan_from_requested,
    timed_signal,
)

PARAMS = PatrolParameters()


def test_timing_of_one_leg_by_hand():
    # from (0, 0) heading pi/2 to (0.3, 0): turn pi/2 at 1 rad/s = 1.5708 s resting, then
    # 0.3 m at 0.15 m/s = 2 s; then rest until 5 s + 1 s of extra delay, then stay
    legs = [([np.zeros(2), np.array([0.3, 0.0])], 5.0, 1.0)]
    values = timed_signal(legs, 0.0, math.pi / 2, 300, PARAMS)
    t = TIME_STEP * np.arange(300)
    assert values.shape == (300, 3)
    assert np.all(values[t <= math.pi / 2, 0] == 0.0)  # still turning
    moving = (t > math.pi / 2) & (t < math.pi / 2 + 2.0)
    expected = 0.15 * (t[moving] - math.pi / 2)
    assert np.allclose(values[moving, 0], expected)
    assert np.all(values[t >= math.pi / 2 + 2.0, 0] == pytest.approx(0.3))
    assert np.all(values[:, 2] == 0.0)  # the heading column is the segment's from the start


def test_segment_clearance_is_exact():
    instance = PatrolInstance.from_dict(
        {
            "keep_out": [[0.0, 0.0, 0.2]],
            "robots": [
                {
                    "start": [-1, 0, 0],
                    "A": [0, 0.5, 0.1],
                    "B": [1, 0, 0.1],
                    "window_A": [0, 10],
                    "window_B": [10, 20],
                }
            ],
        }
    )
    planner = GridPlanner(instance, PARAMS)  # disc radius 0.2 + clearance 0.12 = 0.32
    assert planner.segment_clear(np.array([-1.0, 0.33]), np.array([1.0, 0.33]))
    assert not planner.segment_clear(np.array([-1.0, 0.31]), np.array([1.0, 0.31]))
    path = planner.path(np.array([-1.0, 0.0]), np.array([1.0, 0.0]))  # around the disc
    for p, q in itertools.pairwise(path):
        assert planner.segment_clear(p, q, slack=1e-6)
    length = sum(np.hypot(*(q - p)) for p, q in itertools.pairwise(path))
    assert 2.0 < length < 2.6  # around, not through, and not far


@settings(max_examples=12)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4))
def test_demonstrations_satisfy_their_specs_and_keep_apart(seed, n):
    params = PatrolParameters(instance_seed=seed, n_robots=n)
    try:
        instance = generate(params)
        demos = plan_all(instance, params, instance.specs(), instance.initial_poses())
    except PlanningError:
        return  # an infeasible draw is reported, never returned as a plan
    for i, demo in enumerate(demos):
        rho = instance.spec(i).robustness(demo.signal, 0)
        assert rho == demo.rho and rho >= 0.02  # the planner's acceptance, recomputed
        assert np.allclose(demo.values[0, :2], instance.robots[i].start[:2])  # starts at the robot
        others = [d.values for j, d in enumerate(demos) if j < i]
        assert gap(demo.values, others) >= params.separation


def test_infeasible_instance_is_one_line():
    raw = {
        "robots": [
            {
                "start": [-1.3, 0, 0],
                "A": [1.3, 0, 0.1],
                "B": [1.3, 0.5, 0.1],
                "window_A": [0, 2],
                "window_B": [2, 4],
            }
        ]
    }
    instance = PatrolInstance.from_dict(raw)
    with pytest.raises(PlanningError) as info:  # 2.6 m in 2 s is 1.3 m/s
        plan_all(instance, PARAMS, instance.specs(), instance.initial_poses())
    assert "robot 0: no demonstration" in str(info.value) and "\n" not in str(info.value)


def test_a_window_outside_its_spec_interval_is_named_when_planning_fails():
    # the spec wants A within [0, 2] s, 1.3 m away (0.65 m/s > 0.2 m/s): no demonstration;
    # window_A = [0, 20] is where the planner looks, wider than the spec's interval
    raw = {
        "robots": [
            {
                "start": [-1.3, 0, 0],
                "A": [0.0, 0, 0.1],
                "B": [1.0, 0.5, 0.1],
                "window_A": [0, 20],
                "window_B": [20, 35],
                "spec": "F[0,2](in_A) & F[20,35](in_B)",
            }
        ]
    }
    instance = PatrolInstance.from_dict(raw)
    with pytest.raises(PlanningError) as info:
        plan_all(instance, PARAMS, instance.specs(), instance.initial_poses())
    assert str(info.value).endswith(
        "(window_A = [0.0, 20.0], window_B = [20.0, 35.0]: the planner visits A_i and B_i "
        "within them, so they must lie inside the intervals of its spec "
        "'F[0,2](in_A) & F[20,35](in_B)')"
    )


@pytest.mark.parametrize("coordination", ["delays", "grid"])
def test_a_start_too_close_to_the_arena_edge_is_named_as_the_cause(coordination):
    # the arena box is [-1.48, 1.48] x [-0.88, 0.88] (1.6 x 1.0 shrunk by 0.12): a start at
    # x = 1.47 is 0.01 m inside, so rho(s, 0) <= 0.01 m < 0.02 m for every demonstration
    instance = PatrolInstance.from_dict(
        {
            "robots": [
                {"start": [1.47, 0.0, math.pi], "A": [0.5, 0.5, 0.12], "B": [-0.5, -0.5, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
        }
    )  # fmt: skip
    params = PatrolParameters(n_robots=1, coordination=coordination, strict_separation=False)
    with pytest.raises(PlanningError) as info:
        plan_all(instance, params, instance.specs(), instance.initial_poses(), strict=False)
    message = str(info.value)
    assert "robot 0" in message and "its start (1.47, 0) is the cause" in message
    assert "0.01 m from the arena box edge" in message and "G[0,40](arena)" in message
    assert f"({coordination} planning, then delays" in message or coordination == "delays"


def test_the_cause_names_the_whole_always_part_of_a_spec_with_discs():
    # with keep-out discs the default always part is G[0,40](!keep_out & arena): its own " & "
    # must not cut it (the same start as above, 0.01 m inside the arena box)
    instance = PatrolInstance.from_dict(
        {
            "robots": [
                {"start": [1.47, 0.0, math.pi], "A": [0.5, 0.5, 0.12], "B": [-0.5, -0.5, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
            "keep_out": [[-0.6, 0.4, 0.1]],
        }
    )  # fmt: skip
    params = PatrolParameters(n_robots=1, coordination="delays", strict_separation=False)
    with pytest.raises(PlanningError) as info:
        plan_all(instance, params, instance.specs(), instance.initial_poses(), strict=False)
    assert "its spec's G[0,40](!keep_out & arena) gives rho(s, 0) <= 0.01 m" in str(info.value)


def one_robot(start=(-1.0, 0.0, 0.0)) -> PatrolInstance:
    return PatrolInstance.from_dict(
        {
            "robots": [
                {"start": list(start), "A": [0.0, 0.0, 0.12], "B": [0.0, 0.6, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
        }
    )  # fmt: skip


def resting_then_moving(rest: int, n: int = 200) -> Demonstration:
    """At (-1, 0) up to sample ``rest`` (it leaves at rest + 1), then along +x at 0.15 m/s."""
    k = np.arange(n)
    x = -1.0 + 0.15 * TIME_STEP * np.maximum(k - rest, 0)
    values = np.c_[x, np.zeros(n), np.full(n, math.pi / 2)]
    return Demonstration(values, TIME_STEP, 0.1, (0.0, 0.0))


@pytest.mark.parametrize("rest", [0, 10, 40])
def test_lead_in_by_hand(rest):
    # offset o = (0.01, -0.02), |o| = 0.0223607 m: taken out over D = |o| / 0.1 = 0.223607 m
    # of the path, which moves 0.15 m/s * 0.033 s = 0.00495 m a sample from sample rest + 1:
    # D is reached after 45.17 samples, so s' = s from sample rest + 46 on
    demo = resting_then_moving(rest)
    spec = one_robot().spec(0)
    pose = np.array([-0.99, -0.02, 0.3])
    led = lead_in(demo, pose, spec)
    k = np.arange(len(demo.values))
    moved = 0.00495 * np.maximum(k - rest, 0)
    weight = np.clip(1.0 - moved / 0.2236068, 0.0, 1.0)
    expected = demo.values[:, :2] + weight[:, None] * np.array([0.01, -0.02])
    assert led.values[:, :2] == pytest.approx(expected, abs=1e-7)
    assert np.all(led.values[: rest + 1, :2] == pose[:2])  # rests at the robot while s rests
    assert not np.array_equal(led.values[rest + 45], demo.values[rest + 45])
    assert np.array_equal(led.values[rest + 46 :], demo.values[rest + 46 :])  # the plan from D
    assert np.array_equal(led.values[:, 2], demo.values[:, 2])  # the heading column is kept
    assert led.rho == spec.robustness(led.signal, 0) and led.delays == demo.delays
    assert lead_in(demo, demo.values[0], spec) is demo  # no offset: the demonstration itself


def test_lead_in_over_a_short_path_ends_where_the_demonstration_ends():
    # the path is 10 samples * 0.00495 m = 0.0495 m < D = 0.2236 m: over the whole path
    demo = resting_then_moving(20, n=31)
    led = lead_in(demo, np.array([-0.99, -0.02, 0.0]), one_robot().spec(0))
    assert np.array_equal(led.values[-1], demo.values[-1])
    assert led.values[:21, :2] == pytest.approx(np.tile([-0.99, -0.02], (21, 1)))
    resting = resting_then_moving(40, n=41)  # never moves: rests at the pose
    still = lead_in(resting, np.array([-0.99, -0.02, 0.0]), one_robot().spec(0))
    assert np.all(still.values[:, :2] == [-0.99, -0.02])


@settings(max_examples=30)
@given(
    rest=st.integers(0, 80),
    dx=st.floats(-0.03, 0.03),
    dy=st.floats(-0.03, 0.03),
)
def test_lead_in_steps_are_at_most_ten_percent_longer_and_turned_by_asin(rest, dx, dy):
    # D = |o| / 0.1 <= 0.42 m, shorter than the >= 0.59 m the demonstration moves
    demo = resting_then_moving(rest)
    pose = demo.values[0] + np.array([dx, dy, 0.0])
    led = lead_in(demo, pose, one_robot().spec(0))
    step = np.diff(led.values[:, :2], axis=0)
    planned = np.diff(demo.values[:, :2], axis=0)
    length, planned_length = np.hypot(*step.T), np.hypot(*planned.T)
    assert np.all(length <= (1.0 + LEAD_IN_SLOPE) * planned_length + 1e-12)
    moving = planned_length > 0
    cos = np.sum(step[moving] * planned[moving], axis=1) / (length[moving] * planned_length[moving])
    assert np.all(cos >= math.cos(math.asin(LEAD_IN_SLOPE)) - 1e-9)
    assert np.allclose(led.values[0, :2], pose[:2], atol=1e-15)


def test_closest_pair_by_hand():
    # two robots resting 0.5 m apart, a third passing 0.2 m from the second at sample 1
    values = [np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))]
    values[1][:, 0] = 0.5
    values[2][:, :2] = [[0.5, 1.0], [0.5, 0.2], [0.5, -1.0]]
    demos = [Demonstration(v, TIME_STEP, 0.1, (0.0, 0.0)) for v in values]
    assert closest_pair(demos) == pytest.approx(0.2)
    assert closest_pair(demos[:2]) == pytest.approx(0.5)
    assert closest_pair(demos[:1]) == math.inf


def test_plan_from_requested_is_the_requested_plan_led_in():
    # one robot 2 cm off its requested start: the plan at the requested start, led in
    instance = one_robot()
    spec = instance.specs()
    planned = plan_all(instance, PARAMS, spec, instance.initial_poses())
    pose = np.array([[-0.98], [0.01], [0.1]])
    (led,), led_in = plan_from_requested(instance, PARAMS, spec, pose)
    assert led_in  # one robot: no pair, so nothing to fall back from
    expected = lead_in(planned[0], pose[:, 0], spec[0])
    assert np.array_equal(led.values, expected.values) and led.rho == expected.rho


@settings(max_examples=8, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    offsets=st.lists(st.tuples(st.floats(-0.035, 0.035), st.floats(-0.035, 0.035)), min_size=3,
                     max_size=3),
)  # fmt: skip
def test_plan_from_requested_keeps_separation_or_beats_the_plan_at_the_poses(seed, offsets):
    # the rule of plan_from_requested: its closest pair is >= separation, or >= the closest
    # pair of the plan made at the poses (then it is the farther of the two)
    params = PatrolParameters(instance_seed=seed, n_robots=3, coordination="grid")
    try:
        instance = generate(params)
        specs = instance.specs()
        requested = plan_all(instance, params, specs, instance.initial_poses())
    except PlanningError:
        return  # the generator would redraw
    poses = instance.initial_poses()
    poses[:2] += np.array(offsets).T
    demos, led_in = plan_from_requested(instance, params, specs, poses)
    assert all(np.allclose(d.values[0, :2], poses[:2, i]) for i, d in enumerate(demos))
    led = [lead_in(d, poses[:, i], specs[i]) for i, d in enumerate(requested)]
    closest = closest_pair(demos)
    if led_in:
        assert all(np.array_equal(d.values, e.values) for d, e in zip(demos, led, strict=True))
    else:  # the led-in plan came closer than separation, the plan at the poses less so
        at_poses = plan_all(instance, params, specs, poses, strict=False)
        assert all(np.array_equal(d.values, e.values) for d, e in zip(demos, at_poses, strict=True))
        assert closest_pair(led) < params.separation and closest > closest_pair(led)
    if closest < params.separation:  # then no plan at the poses is farther apart
        assert closest >= closest_pair(plan_all(instance, params, specs, poses, strict=False))
    # a led-in pair keeps its planned distance minus both offsets (triangle inequality)
    norms = np.hypot(*np.array(offsets).T)
    for i, j in itertools.combinations(range(3), 2):
        bound = closest_pair([requested[i], requested[j]]) - norms[i] - norms[j]
        assert closest_pair([led[i], led[j]]) >= bound - 1e-12


def test_plan_from_requested_keeps_the_led_in_plan_when_the_poses_give_none(monkeypatch):
    # a led-in plan closer than separation is compared with the plan at the poses; when the
    # poses give no plan (PlanningError), the led-in plan is kept, not the error raised
    from stl_cbf.patrol import planner

    instance = one_robot()
    spec = instance.specs()
    pose = np.array([[-0.98], [0.01], [0.1]])
    real = planner.plan_all
    calls = []

    def plan_all_then_fail(*args, **kwargs):
        calls.append(args[3])
        if len(calls) > 1:
            raise PlanningError("no plan at the poses")
        return real(*args, **kwargs)

    monkeypatch.setattr(planner, "plan_all", plan_all_then_fail)
    monkeypatch.setattr(planner, "closest_pair", lambda demos: 0.0)  # "closer than separation"
    (led,), led_in = plan_from_requested(instance, PARAMS, spec, pose)
    assert led_in and len(calls) == 2  # the poses were tried, and failed
    assert np.allclose(led.values[0, :2], pose[:2, 0])
