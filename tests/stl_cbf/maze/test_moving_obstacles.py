"""Moving obstacles (Section V): rule 4 (stop within 0.2 m of the ego), targets, injected rps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import generate_environment
from stl_cbf.maze.grid import cell_index, cell_indices_of
from stl_cbf.maze.moving_obstacles import MovingObstacles


def si_to_uni(dxi, x):
    """A forward-only si-to-uni map in the documented rps form (gain 1, omega limit pi)."""
    c, s = np.cos(x[2]), np.sin(x[2])
    fwd = c * dxi[0] + s * dxi[1]
    side = -s * dxi[0] + c * dxi[1]
    return np.vstack([fwd, np.pi * np.arctan2(side, fwd) / (np.pi / 2)])


def step(poses, ids, dxu, dt=0.033):
    """Explicit Euler on the unicycle (the Robotarium's integration)."""
    for i, j in enumerate(ids):
        v, w = dxu[:, i]
        th = poses[2, j]
        poses[0, j] += dt * v * math.cos(th)
        poses[1, j] += dt * v * math.sin(th)
        poses[2, j] += dt * w


ENV = generate_environment(4)


def test_halts_within_stop_radius_and_resumes_past_the_hysteresis():
    mo = MovingObstacles(ENV, 0, lookahead=False)
    poses = ENV.initial_poses()
    o = poses[:2, 1].copy()
    for d, halted in [(0.5, False), (0.19, True), (0.22, True), (0.26, False), (0.21, False)]:
        poses[:2, 0] = o + np.array([d, 0.0])
        dxi = mo.nominal_velocities(poses)
        assert mo.halted[0] == halted, d
        if halted:
            np.testing.assert_array_equal(dxi[:, 0], 0.0)


def test_lookahead_halts_one_step_early():
    mo = MovingObstacles(ENV, 0, speed=0.1)
    poses = ENV.initial_poses()
    poses[:2, 0] = poses[:2, 1] + [0.2 + 0.1 * 0.033 - 1e-6, 0.0]  # inside 0.2 + v dt
    mo.nominal_velocities(poses)
    assert mo.halted[0]


def test_speed_limit_targets_are_free_cells_and_seeded():
    a = MovingObstacles(ENV, 11, speed=0.15)
    b = MovingObstacles(ENV, 11, speed=0.15)
    poses = ENV.initial_poses()
    poses[:2, 0] = [5.0, 5.0]  # ego far away: nobody halts
    dxi = a.nominal_velocities(poses)
    b.nominal_velocities(poses)
    np.testing.assert_array_equal(a.targets, b.targets)
    assert np.all(np.hypot(*dxi) <= 0.15 + 1e-12)
    assert not np.any(ENV.static_blocked[a.targets])
    assert len(set(a.targets.tolist())) == 4  # distinct targets
    for i in range(4):  # BFS waypoints never enter a static cell
        assert not np.any(ENV.static_blocked[cell_indices_of(a.waypoints(i))])


def test_obstacles_never_drive_within_stop_radius_of_a_still_ego():
    # 60 s with the ego parked at a cell centre the obstacles pass through
    mo = MovingObstacles(ENV, 3, speed=0.2)
    poses = ENV.initial_poses()
    min_d = math.inf
    visits = set()
    for _ in range(1800):
        step(poses, mo.ids, mo.commands(poses, None, si_to_uni))
        d = np.hypot(*(poses[:2, 1:] - poses[:2, :1]))
        min_d = min(min_d, float(d.min()))
        visits.update(cell_indices_of(poses[:2, 1:].T).tolist())
    assert min_d >= 0.2 - 1e-9
    assert len(visits) >= 10  # they do move around the maze
    assert not any(ENV.static_blocked[c] for c in visits if c != cell_index(ENV.ego_start_cell))


def test_retreat_breaks_a_standoff_without_approaching_the_ego():
    mo = MovingObstacles(ENV, 1, replan_after=1.0)
    poses = ENV.initial_poses()
    poses[:2, 0] = poses[:2, 1] + [0.15, 0.0]
    d0 = 0.15
    moved = False
    for _ in range(200):  # ~6.6 s: the ego never moves
        dxu = mo.commands(poses, None, si_to_uni)
        step(poses, mo.ids, dxu)
        d = float(np.hypot(*(poses[:2, 1] - poses[:2, 0])))
        assert d >= d0 - 1e-12  # a halted obstacle never closes in
        moved |= d > d0 + 1e-3
        d0 = d
    assert moved


def test_injected_barrier_gets_the_ego_as_an_obstacle_point():
    seen = {}

    def barrier(dxu, x, obstacles=None):
        seen["x"], seen["obstacles"] = x.copy(), obstacles.copy()
        return dxu * 0.5

    mo = MovingObstacles(ENV, 0)
    poses = ENV.initial_poses()
    out = mo.commands(poses, barrier, si_to_uni)
    assert out.shape == (2, 4)
    np.testing.assert_array_equal(seen["x"], poses[:, 1:])
    np.testing.assert_array_equal(seen["obstacles"], poses[:2, :1])
    plain = MovingObstacles(ENV, 0).commands(
        poses, lambda u, x: u * 0.5, si_to_uni, ego_as_obstacle=False
    )
    np.testing.assert_allclose(out, plain)


def test_rps_shim_barrier_keeps_obstacles_apart():
    bc = pytest.importorskip("rps_shim.utilities.barrier_certificates")
    tr = pytest.importorskip("rps_shim.utilities.transformations")
    barrier = bc.create_uni_barrier_certificate_with_boundary()
    s2u = tr.create_si_to_uni_dynamics()
    mo = MovingObstacles(ENV, 7, speed=0.2)
    poses = ENV.initial_poses()
    for _ in range(600):
        step(poses, mo.ids, mo.commands(poses, barrier, s2u))
        p = poses[:2, 1:]
        pair = np.hypot(p[0][:, None] - p[0], p[1][:, None] - p[1]) + 9 * np.eye(4)
        assert pair.min() > 0.135  # the Robotarium's collision distance
        assert np.all(np.abs(poses[0]) <= 1.6) and np.all(np.abs(poses[1]) <= 1.0)
        assert np.hypot(*(p - poses[:2, :1])).min() >= 0.2 - 1e-9


def test_bad_arguments():
    with pytest.raises(ScenarioError):
        MovingObstacles(ENV, 0, speed=0.5)
    with pytest.raises(ScenarioError):
        MovingObstacles(ENV, 0, resume_radius=0.1)
    with pytest.raises(ScenarioError):
        MovingObstacles(ENV, "seed")
    with pytest.raises(ScenarioError, match="si_to_uni"):
        MovingObstacles(ENV, 0).commands(ENV.initial_poses())
    # positions without headings: the retreat rule reads theta, so (2, N) is an error up front
    with pytest.raises(ScenarioError, match=r"poses of shape \(2, 5\)"):
        MovingObstacles(ENV, 0).nominal_velocities(ENV.initial_poses()[:2])
    with pytest.raises(ScenarioError, match="not finite"):
        poses = ENV.initial_poses().copy()
        poses[0, 2] = np.nan
        MovingObstacles(ENV, 0).nominal_velocities(poses)


def test_a_jammed_obstacle_replans_away_from_occupied_cells():
    # a barrier that freezes obstacle 1 (robot id 1) completely: after replan_after = 1 s without
    # motion it draws a new target whose path does not start into another robot's cell
    def jam(dxu, x, obstacles=None):
        out = dxu.copy()
        out[:, 0] = 0.0
        return out

    mo = MovingObstacles(ENV, 5, replan_after=1.0)
    poses = ENV.initial_poses()
    poses[:2, 0] = [5.0, 5.0]  # ego far away: rule 4 plays no part
    mo.commands(poses, jam, si_to_uni)
    first_target = int(mo.targets[0])
    changes = 0
    for _ in range(int(1.0 / 0.033) + 2):
        step(poses, mo.ids, mo.commands(poses, jam, si_to_uni))
        changes += int(mo.targets[0]) != first_target
        first_target = int(mo.targets[0])
    assert changes == 1 and not mo.halted[0]
    others = set(cell_indices_of(poses[:2, [0, 2, 3, 4]].T).tolist())
    assert int(cell_indices_of(mo.waypoints(0)[0])) not in others
