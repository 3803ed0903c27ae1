"""Space-time grid planning: layer time and shifts by hand, crossings, parking, properties."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from stl_cbf.patrol.gridtime import SpaceTimeGrid, _shift, layer_samples, plan_grid
from stl_cbf.patrol.instance import PatrolInstance, generate
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import gap, plan_all

PARAMS = PatrolParameters(coordination="grid")
DT = TIME_STEP
# a diagonal move of the 0.04 m grid, sqrt(2) * 0.04 = 0.0566 m, at 0.15 m/s takes 0.377 s =
# 11.4 samples of 0.033 s: tau = 12, so a diagonal runs at 0.0566 / (12 * 0.033) = 0.1429 m/s
TAU = 12
V_DIAGONAL = 0.04 * math.sqrt(2.0) / (TAU * DT)


def crossing() -> PatrolInstance:
    """Two robots whose straight paths cross head-on near the middle of the arena."""
    return PatrolInstance.from_dict(
        {
            "keep_out": [[0.0, -0.6, 0.1]],
            "robots": [
                {"start": [-1.0, 0.0, 0.0], "A": [0.0, 0.0, 0.12], "B": [1.0, 0.0, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
                {"start": [1.0, 0.4, math.pi], "A": [-0.2, 0.1, 0.12], "B": [-1.0, 0.4, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
        }
    )  # fmt: skip


def speeds(values: np.ndarray) -> np.ndarray:
    return np.hypot(*np.diff(values[:, :2], axis=0).T) / DT


def test_layer_samples_by_hand():
    assert layer_samples(PARAMS) == TAU
    assert abs(V_DIAGONAL - 0.1429) < 1e-4
    assert PARAMS.plan_speed >= V_DIAGONAL


def test_shift_by_hand():
    a = np.zeros((3, 3), dtype=bool)
    a[1, 1] = True
    for di, dj in itertools.product((-1, 0, 1), repeat=2):
        out = _shift(a, di, dj)
        assert out.sum() == 1 and out[1 + di, 1 + dj]
    corner = np.zeros((3, 3), dtype=bool)
    corner[2, 2] = True
    assert not _shift(corner, 1, 0).any()  # shifted out of the grid: nothing comes back


def test_crossing_robots_keep_separation_on_the_guaranteed_table():
    instance = crossing()
    specs = instance.specs()
    poses = instance.initial_poses()
    grid = SpaceTimeGrid(instance, PARAMS)  # the radius with every margin: no exact check
    first = grid.plan(0, specs[0], poses[:, 0])
    assert first is not None
    grid.reserve(first.values)
    second = grid.plan(1, specs[1], poses[:, 1])
    assert second is not None
    assert gap(second.values, [first.values]) >= PARAMS.separation
    for demo in (first, second):
        assert demo.values.shape == (instance.horizon_samples + 1, 3)
        assert demo.rho >= 0.02
        assert np.allclose(demo.values[0, :2], poses[:2, 0 if demo is first else 1])
        # smoothing averages the walk's moves: never faster than its diagonal (+ the start's
        # offset from its cell, at most half a diagonal over 3 moves)
        assert speeds(demo.values).max() <= V_DIAGONAL * (1 + 0.5 / 3) + 1e-9


def test_a_finished_robot_parks_off_the_path_it_is_told_to_avoid():
    instance = crossing()
    spec = instance.specs()[0]
    grid = SpaceTimeGrid(instance, PARAMS)
    line = [np.array([1.0, -0.8]), np.array([1.0, 0.8])]  # through B_0's centre (1, 0)
    demo = grid.plan(0, spec, instance.initial_poses()[:, 0], avoid=[line])
    assert demo is not None
    end = demo.values[-1, :2]
    # parked at least separation + 0.1 = 0.4 m from the line (less one cell of the grid)
    assert abs(end[0] - 1.0) >= 0.4 - 0.04
    # and B_0 was visited in its window [20, 40] s: within the goal tolerance of its centre
    k20 = math.ceil(20.0 / DT)
    assert np.hypot(*(demo.values[k20:, :2] - [1.0, 0.0]).T).min() <= grid.goal_tolerance + 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_instances_keep_separation_and_their_specs(seed):
    params = PatrolParameters(instance_seed=seed, n_robots=4, coordination="grid")
    instance = generate(params)
    specs = instance.specs()
    poses = instance.initial_poses()
    demos, order = plan_grid(instance, params, specs, poses)
    assert sorted(order) == list(range(4)) and all(d is not None for d in demos)
    for i, j in itertools.combinations(range(4), 2):
        assert gap(demos[i].values, [demos[j].values]) >= params.separation
    for i, demo in enumerate(demos):
        assert demo.rho >= 0.02
        assert float(specs[i].robustness(demo.signal, 0)) == pytest.approx(demo.rho)
    # plan_all with coordination "grid" gives the same demonstrations
    again = plan_all(instance, params, specs, poses)
    assert all(np.array_equal(a.values, b.values) for a, b in zip(demos, again, strict=True))


def test_a_start_in_the_strip_between_a_disc_and_the_box_edge_falls_back_to_the_delays():
    # (-0.08, -0.85, heading pi): 0.028 m from the disc (0, -0.75, r 0.1) (sqrt(0.08^2 + 0.1^2)
    # - 0.1) and 0.03 m from the box edge y = -0.88, so rho(s, 0) >= 0.02 m is possible; its
    # nearest free cell (0.12 m clearance) is > 0.1 m off: taking that out over 3 moves made the
    # smoothing move a sample 0.021 m > smooth_bound 0.0203 m, which raised. Over more moves the
    # walk from the strip to its cells passes too close to the disc (rho 0.004 m): no grid walk,
    # and plan_all takes the delay planner's straight path, as for any robot the grid leaves
    instance = PatrolInstance.from_dict(
        {
            "keep_out": [[0.0, -0.75, 0.1]],
            "robots": [
                {"start": [-0.08, -0.85, math.pi], "A": [0.5, -0.5, 0.12], "B": [1.0, 0.0, 0.12],
                 "window_A": [0.0, 20.0], "window_B": [20.0, 40.0]},
            ],
        }
    )  # fmt: skip
    params = PatrolParameters(n_robots=1, coordination="grid")
    poses = instance.initial_poses()
    demos, _ = plan_grid(instance, params, instance.specs(), poses)
    assert demos[0] is None
    (demo,) = plan_all(instance, params, instance.specs(), poses, strict=False)
    assert demo.rho >= 0.02 and np.array_equal(demo.values[0, :2], poses[:2, 0])
