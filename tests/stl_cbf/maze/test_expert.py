"""The expert of Section V: rho(s, 0) >= 0 over 200 environments, hold when blocked, shape rules."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment, generate_environment
from stl_cbf.maze.expert import ExpertPlanner, headings
from stl_cbf.maze.grid import cell_center

from ._reference import case_split_robustness
from ._states import draw_state


@pytest.fixture(scope="module")
def queries():
    rng = np.random.default_rng(2024)
    out = []
    for seed in range(200):
        env = generate_environment(seed)
        planner = ExpertPlanner(env)
        # the start of the trial (obstacles at their start cells) and one later state
        x0 = np.array([*env.ego_start_center, 0.0])
        out.append((env, planner.query(x0, env.obstacle_start_centers, False)))
        x0, obs = draw_state(env, rng)
        out.append((env, planner.query(x0, obs, bool(rng.integers(2)))))
    return out


def test_rho_nonnegative_whenever_feasible_over_200_environments(queries):
    feasible = [q for _, q in queries if q.feasible]
    assert len(feasible) >= 0.9 * len(queries)
    for q in feasible:
        assert q.rho >= 0.0, (q.kind, q.x0, q.obstacles)
    # the others hold at x0: Delta P = 0 and OA(x0) >= 0 (draw_state's safe start), so rho = 0
    blocked = [q for _, q in queries if not q.feasible]
    assert blocked  # the hold branch is exercised (13 of the 400 queries with these seeds)
    for q in blocked:
        assert q.kind == "hold" and q.rho == 0.0, (q.x0, q.obstacles)
    # the start of every trial is feasible (condition (3) of E) with a useful tube radius
    for _, q in queries[::2]:
        assert q.feasible and q.rho > 0.0


def test_rho_is_the_case_split_and_the_planner_margin(queries):
    for env, q in queries:
        expected = case_split_robustness(env, q.values, q.dt, q.x0, q.obstacles, q.basing)
        assert q.rho == pytest.approx(expected, abs=1e-12)
        assert q.margin == pytest.approx(q.rho, abs=1e-12)


def test_signal_shape_start_speed_and_goal(queries):
    for _, q in queries:
        assert q.values.shape == (201, 3) and q.dt == 0.05
        np.testing.assert_array_equal(q.values[0, :2], q.x0[:2])  # s(0) = x0
        step = np.hypot(*np.diff(q.values[:, :2], axis=0).T)
        assert np.all(step <= 0.2 * 0.05 + 1e-12)  # speed <= 0.2 m/s
        assert q.goal_set == ("H" if q.basing else "G")
        if q.feasible:  # the expert heads for P_⊙'s goal: its end is not farther than x0
            assert q.path_distance.value(q.values[-1]) <= q.path_distance.p0


def test_hold_when_blocked_by_moving_obstacles():
    # ego in the dead end (0, 0)-(0, 1) of a corridor; an obstacle in (0, 2) closes it
    env = MazeEnvironment(
        static_cells=((1, 0), (1, 1), (1, 2)),
        obstacle_start_cells=((0, 2),),
        ego_start_cell=(0, 0),
        goal_cells=((5, 2),),
    )
    planner = ExpertPlanner(env)
    x0 = np.array([*cell_center((0, 0)), 0.7])
    q = planner.query(x0, np.array([cell_center((0, 2))]), False)
    assert not q.feasible and q.kind == "hold"
    np.testing.assert_array_equal(q.values, np.tile(x0, (201, 1)))  # heading held at x0's too
    assert q.rho == 0.0  # ΔP = 0 exactly, OA(x0) = 0.2 (static) > 0
    # the obstacle moves away: feasible again, positive robustness
    q = planner.query(x0, np.array([cell_center((4, 4))]), False)
    assert q.feasible and q.rho > 0.0 and q.kind.startswith("forward")


def test_detour_when_the_path_first_leads_away():
    # goal (0, 2) right above the ego at (0, 0) behind the wall (0, 1): the BFS path goes
    # (1,0) (2,0) (2,1) (2,2) (1,2) (0,2)... with a wall at (1,1): the first 2 m lead away in Euclid
    env = MazeEnvironment(
        static_cells=((0, 1), (1, 1), (2, 1), (3, 1), (4, 1)),
        obstacle_start_cells=(),
        ego_start_cell=(0, 0),
        goal_cells=((0, 2),),
    )
    planner = ExpertPlanner(env)
    x0 = np.array([*cell_center((0, 0)), 0.0])
    q = planner.query(x0, None, False)
    assert q.feasible and q.kind.startswith("detour") and q.rho > 0.0
    # the first 0.25 s still move along the path (+x), and the signal ends closer to the goal
    assert q.values[5, 0] > x0[0] + 0.04
    assert q.path_distance.value(q.values[-1]) < q.path_distance.p0


def test_headings_follow_motion_and_hold():
    w = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(headings(w, 0.3), [0.0, np.pi / 2, np.pi / 2, np.pi, np.pi, np.pi])
    still = np.zeros((4, 2))
    np.testing.assert_array_equal(headings(still, -1.0), [-1.0] * 4)
    late = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    np.testing.assert_allclose(headings(late, 2.0), [2.0, -np.pi / 2, -np.pi / 2])


def test_same_query_same_signal_and_bad_arguments():
    env = generate_environment(5)
    planner = ExpertPlanner(env)
    x0 = np.array([*env.ego_start_center, 0.0])
    a = planner.query(x0, env.obstacle_start_centers, False)
    b = planner.query(x0, env.obstacle_start_centers, False)
    np.testing.assert_array_equal(a.values, b.values)
    with pytest.raises(ScenarioError):
        ExpertPlanner(env, speed=0.3)
    with pytest.raises(ScenarioError, match="whole number"):
        ExpertPlanner(env, dt=0.033)
    with pytest.raises(ScenarioError):
        planner.query(x0, env.obstacle_start_centers.T[:, :3], False)
    with pytest.raises(ScenarioError):
        planner.query(np.array([np.nan, 0.0, 0.0]))


def test_planner_and_spec_pickle():
    # campaign workers may receive planners/specs by pickle: same answers after a round trip
    import pickle

    env = generate_environment(1)
    planner = ExpertPlanner(env)
    x0 = np.array([*env.ego_start_center, 0.0])
    q = planner.query(x0, env.obstacle_start_centers, False)
    again = pickle.loads(pickle.dumps(planner)).query(x0, env.obstacle_start_centers, False)
    assert again.rho == q.rho
    np.testing.assert_array_equal(again.values, q.values)
    assert pickle.loads(pickle.dumps(q.spec)).robustness(q.signal, 0) == q.rho
