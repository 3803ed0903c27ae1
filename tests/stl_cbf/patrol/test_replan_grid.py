"""Re-planning on the space-time grid (``gridtime.GridReplanner``): contract, hand-built cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf.patrol.gridtime import HOLD_LAYERS, GridReplanner, visited_a
from stl_cbf.patrol.instance import PatrolInstance
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.spacetime import replan_spacetime

# the controller's re-planning parameters: separation = robot_distance + 0.05 = 0.25 m
PARAMS = PatrolParameters(coordination="grid", separation=0.25)
TAU = 12  # samples per layer (test_gridtime: 0.04 m sqrt 2 / 0.15 m/s / 0.033 s, rounded up)
K_NOW = 25 * TAU + 5  # 10.1 s: a re-plan between two layers
N_SAMPLES = round(40.0 / 0.033) + 1


def corridor() -> PatrolInstance:
    """Robot 0 has visited A (left) and heads right to B along y = 0; robot 1 is elsewhere."""
    return PatrolInstance.from_dict(
        {
            "keep_out": [[0.0, -0.75, 0.1]],
            "robots": [
                {"start": [-1.2, 0.0, 0.0], "A": [-0.9, 0.0, 0.12], "B": [1.0, 0.0, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
                {"start": [1.2, 0.6, math.pi], "A": [0.6, 0.6, 0.12], "B": [0.3, 0.6, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
        }
    )  # fmt: skip


def past_of_robot0() -> np.ndarray:
    """(K_NOW, 3) executed poses: start, into A's centre by 5 s, then rests there."""
    k = np.arange(K_NOW)
    x = np.interp(k, [0, 150], [-1.2, -0.9])
    return np.c_[x, np.zeros(K_NOW), np.zeros(K_NOW)]


def parked(x: float, y: float) -> np.ndarray:
    """(N_SAMPLES, 3): a demonstration parked at (x, y) throughout."""
    return np.tile([x, y, 0.0], (N_SAMPLES, 1))


def parked_on_the_line(at: float = 0.1) -> np.ndarray:
    """Robot 1's demonstration, parked on robot 0's straight path to B at (at, 0)."""
    return parked(at, 0.0)


def distances(demo_values: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Distances from K_NOW on (the past is not re-planned)."""
    return np.hypot(*(demo_values[K_NOW:, :2] - other[K_NOW:, :2]).T)


def test_it_side_steps_a_robot_parked_on_its_straight_path():
    instance = corridor()
    spec = instance.specs()[0]
    past = past_of_robot0()
    pose = past[-1]
    other = parked_on_the_line()
    # the straight-path re-planner times its straight path against the parked robot: none
    straight = replan_spacetime(
        0, instance, PARAMS, spec, pose, [other[K_NOW:, :2]], K_NOW, past, path_obstacles=()
    )
    assert straight is None
    planner = GridReplanner(instance, PARAMS)
    demo = planner.replan(0, spec, pose, {1: other}, {1: other[0, :2]}, K_NOW, past)
    assert demo is not None
    assert demo.values.shape == (N_SAMPLES, 3)
    # the past is the executed samples, bit for bit; the future starts where the robot is
    assert np.array_equal(demo.values[:K_NOW], past)
    assert np.array_equal(demo.values[K_NOW, :2], pose[:2])
    # rho of the whole demonstration, checked against the spec again here
    rho = float(spec.robustness(demo.signal, 0))
    assert rho == demo.rho and rho > 0
    # it reaches B (1, 0) past the robot parked at (0.1, 0) and keeps the separation from it
    # at every sample (the robot starts 1.0 m from it: the hold layers too)
    assert distances(demo.values, other).min() >= PARAMS.separation
    assert np.hypot(*(demo.values[-1, :2] - [1.0, 0.0])) <= 0.12
    # robot 1's table is stamped once and kept while its demonstration is the same array
    again = planner.replan(0, spec, pose, {1: other}, {1: other[0, :2]}, K_NOW, past)
    assert again is not None and np.array_equal(again.values, demo.values)
    assert planner._tables[1][0] is other


def test_it_keeps_away_from_where_the_others_are_now():
    instance = corridor()
    spec = instance.specs()[0]
    past = past_of_robot0()
    # robot 1's demonstration says it is far away, but it is 0.3 m ahead of robot 0 now
    away = parked(1.2, 0.6)
    planner = GridReplanner(instance, PARAMS)
    demo = planner.replan(0, spec, past[-1], {1: away}, {1: np.array([-0.6, 0.0])}, K_NOW, past)
    assert demo is not None
    t0 = -(-K_NOW // TAU)
    hold = (t0 + HOLD_LAYERS) * TAU - K_NOW
    # for the hold layers it keeps the barrier's distance (0.2 m) from that position, up to
    # how far a sample is off its walk's cells (half a diagonal, 0.028 m)
    d = np.hypot(*(demo.values[K_NOW : K_NOW + hold, :2] - [-0.6, 0.0]).T)
    assert d.min() >= 0.2 - 0.03


def test_boxed_in_it_finds_nothing():
    instance = corridor()
    spec = instance.specs()[0]
    past = past_of_robot0()
    pose = past[-1]
    # six robots parked on a ring of 0.35 m around it, 60 degrees apart: neighbours 0.35 m
    # apart, so every cell of the ring is within 0.25 m of one of them and it cannot leave
    ring = {
        j + 1: parked(-0.9 + 0.35 * math.cos(a), 0.35 * math.sin(a))
        for j, a in enumerate(np.arange(6) * math.pi / 3)
    }
    planner = GridReplanner(instance, PARAMS)
    now = {j: r[0, :2] for j, r in ring.items()}
    assert planner.replan(0, spec, pose, ring, now, K_NOW, past) is None


def test_a_robot_that_has_not_visited_a_is_planned_through_it():
    instance = corridor()
    spec = instance.specs()[0]
    past = np.tile([-1.2, 0.0, 0.0], (K_NOW, 1))  # it waited at its start
    task = instance.robots[0]
    assert not visited_a(task, past) and visited_a(task, past_of_robot0())
    planner = GridReplanner(instance, PARAMS)
    far = parked(1.2, 0.6)
    demo = planner.replan(0, spec, past[-1], {1: far}, {1: far[0, :2]}, K_NOW, past)
    assert demo is not None and demo.rho > 0
    k = np.arange(N_SAMPLES) * 0.033
    in_a = np.hypot(*(demo.values[:, :2] - task.region_a.center).T) <= 0.12
    assert np.any(in_a & (k >= K_NOW * 0.033) & (k <= 20.0))


@pytest.mark.parametrize(
    ("k_now", "n_past", "match"),
    [(0, 0, "k_now = 0"), (N_SAMPLES, N_SAMPLES, f"k_now = {N_SAMPLES}"), (50, 10, "got 10")],
)
def test_bad_input_is_refused(k_now, n_past, match):
    instance = corridor()
    planner = GridReplanner(instance, PARAMS)
    past = np.zeros((n_past, 3))
    with pytest.raises(ValueError, match=match):
        planner.replan(0, instance.specs()[0], np.zeros(3), {}, {}, k_now, past)


def test_a_remaining_demonstration_is_refused():
    instance = corridor()
    planner = GridReplanner(instance, PARAMS)
    past = past_of_robot0()
    short = parked(1.2, 0.6)[K_NOW:]
    with pytest.raises(ValueError, match=rf"others\[1\] has shape \({N_SAMPLES - K_NOW}, 3\)"):
        planner.replan(0, instance.specs()[0], past[-1], {1: short}, {}, K_NOW, past)


def test_plan_refuses_a_bad_stage_or_start_sample():
    instance = corridor()
    grid = GridReplanner(instance, PARAMS).grid
    spec = instance.specs()[0]
    with pytest.raises(ValueError, match="stage0 = 2"):
        grid.plan(0, spec, np.zeros(3), stage0=2)
    with pytest.raises(ValueError, match="k0 = 10"):
        grid.plan(0, spec, np.zeros(3), k0=10)  # no prefix


def test_a_robot_in_the_strip_between_a_disc_and_the_box_edge_is_re_planned():
    # (-0.05, -0.85) lies between the disc (0, -0.75, r 0.1) and the box edge y = -0.88: its
    # nearest free cell (0.12 m clearance from both) is (-0.24, -0.76), 0.21 m off (sqrt(0.19^2
    # + 0.09^2)), 7.4 half diagonals (0.028 m); taking that out over the first 3 moves moved a
    # sample 0.022 m in the smoothing, more than smooth_bound 0.0203 m, and raised
    from stl_cbf.patrol.controller import PatrolController

    instance = corridor()
    controller = PatrolController(instance, PatrolParameters(coordination="grid", replan_grid=True))
    x = controller.initial_poses()
    controller.step(x, 0.0)
    x = x.copy()
    x[:2, 0] = (-0.05, -0.85)
    k = 300
    controller.record.poses[:k] = controller.record.poses[0]
    assert controller._replan(0, x, k)  # no exception; and a walk exists on the grid:
    others = {1: controller.demos[1].values}
    demo = controller._grid.replan(
        0, instance.specs()[0], x[:, 0], others, {1: x[:2, 1]}, k, controller.record.poses[:k, :, 0]
    )
    assert demo is not None
    values = demo.values
    assert np.allclose(values[k, :2], x[:2, 0], atol=1e-12)
    grid = controller._grid.grid
    # it takes the offset out over 23 moves (ceil(3 * 0.21 / 0.028)): slower than a diagonal
    # move plus a third of half a diagonal a layer, 0.15 m/s * (1 + 1/6) = 0.175 m/s
    speed = np.hypot(*np.diff(values[k:, :2], axis=0).T) / TIME_STEP
    assert speed.max() <= 0.175 + 1e-9
    assert grid.smooth_bound == pytest.approx(0.0203, abs=1e-4)


def test_robots_in_conflict_now_are_kept_apart_from_after_the_hold():
    # /tmp review case "boxed": six robots parked for good on a ring of 0.35 m round robot 0's
    # start, 60 degrees apart (neighbours 0.35 m apart: a way out passes within 0.175 m of one,
    # closer than robot_distance 0.2 m); robot 0 turned in place and drove 0.16 m towards A_i,
    # so robots 3 (-0.175, 0.303) and 4 (-0.35, 0) are within separation 0.25 m of it now and
    # the conflict pass drops them; that pass led it 0.147 m past robot 3's demonstration
    ring = [(0.35 * math.cos(a), 0.35 * math.sin(a)) for a in np.arange(6) * math.pi / 3]
    window = {"window_A": [0.0, 20.0], "window_B": [20.0, 40.0]}
    robots = [{"start": [0.0, 0.0, 0.0], "A": [-1.0, 0.5, 0.12], "B": [1.0, -0.5, 0.12], **window}]
    robots += [
        {"start": [x, y, 0.0], "A": [x, y, 0.12], "B": [x, y, 0.12], **window} for x, y in ring
    ]
    instance = PatrolInstance.from_dict({"keep_out": [], "robots": robots})
    k_now, heading = 149, math.atan2(0.07, -0.14)
    k = np.arange(k_now)
    past = np.c_[
        np.interp(k, [85, k_now], [0.0, -0.14]),
        np.interp(k, [85, k_now], [0.0, 0.07]),
        np.interp(k, [0, 85], [0.0, heading]),
    ]
    pose = np.array([-0.14, 0.07, heading])
    others = {j + 1: parked(x, y) for j, (x, y) in enumerate(ring)}
    now = {j: o[0, :2] for j, o in others.items()}
    assert {j for j, p in now.items() if np.hypot(*(p - pose[:2])) < 0.25} == {3, 4}
    planner = GridReplanner(instance, PARAMS)
    assert planner.replan(0, instance.specs()[0], pose, others, now, k_now, past) is None
