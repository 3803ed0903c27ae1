"""Environments E(seed) of Section V: validity over 1000 seeds, determinism, hand-made checks."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment, check_environment, generate_environment
from stl_cbf.maze.grid import HOME_CELLS, cell_index
from stl_cbf.maze.path_distance import bfs

SEEDS = range(1000)


@pytest.fixture(scope="module")
def environments():
    return [generate_environment(s) for s in SEEDS]


def test_every_seed_gives_a_valid_environment(environments):
    for env in environments:
        assert check_environment(env) == [], env.seed
        assert len(env.static_cells) == 8
        assert len(env.obstacle_start_cells) == 4
        assert len(env.goal_cells) == 3
        assert set(env.home_cells) == set(HOME_CELLS)
        assert not set(env.static_cells) & set(HOME_CELLS)  # homes are never obstacles
        cells = [*env.static_cells, *env.obstacle_start_cells, env.ego_start_cell, *env.goal_cells]
        assert len(set(cells)) == 16
        assert not set(cells) & set(HOME_CELLS)  # corners clear at the start, goals are not homes
        # the 32 static-free cells are one 4-connected region (checked here by BFS, independently
        # of check_environment): every free cell is reachable from the ego start
        dist, _ = bfs(cell_index(env.ego_start_cell), env.static_blocked)
        assert np.count_nonzero(dist >= 0) == 40 - 8, env.seed


def test_a_goal_and_every_home_cell_are_reachable_at_initialization(environments):
    for env in environments:
        start = cell_index(env.ego_start_cell)
        dist, _ = bfs(start, env.static_blocked)
        assert all(dist[cell_index(h)] >= 0 for h in env.home_cells)
        blocked = env.static_blocked.copy()
        for c in env.obstacle_start_cells:
            blocked[cell_index(c)] = True
        dist, _ = bfs(start, blocked)
        assert any(dist[cell_index(g)] > 0 for g in env.goal_cells)


def test_same_seed_same_environment_and_seeds_differ(environments):
    for s in (0, 17, 999):
        again = generate_environment(s)
        assert again == environments[s]
        np.testing.assert_array_equal(again.static_centers, environments[s].static_centers)
    distinct = {(e.static_cells, e.goal_cells, e.ego_start_cell) for e in environments}
    assert len(distinct) > 990  # 36!/(8!...) draws: collisions would mean a broken stream


def test_redraws_happen_and_are_recorded(environments):
    draws = [e.draws for e in environments]
    assert min(draws) == 1 and max(draws) > 1  # some first draws are disconnected mazes


def test_derived_arrays_are_read_only_centres():
    env = generate_environment(3)
    assert env.static_centers.shape == (8, 2) and env.goal_centers.shape == (3, 2)
    assert not env.static_centers.flags.writeable
    poses = env.initial_poses()
    assert poses.shape == (3, 5)
    np.testing.assert_array_equal(poses[:2, 0], env.ego_start_center)
    np.testing.assert_array_equal(poses[:2, 1:].T, env.obstacle_start_centers)
    assert env.goal_set(True) == env.home_cells and env.goal_set(False) == env.goal_cells


def _hand_made(**kw):
    base = dict(
        static_cells=((1, 0), (1, 1), (1, 2), (1, 3), (3, 1), (3, 2), (3, 3), (3, 4)),
        obstacle_start_cells=((2, 0), (4, 0), (5, 0), (6, 0)),
        ego_start_cell=(0, 1),
        goal_cells=((2, 2), (5, 2), (6, 3)),
    )
    base.update(kw)
    return MazeEnvironment(**base)


def test_check_environment_accepts_a_hand_made_maze():
    # a serpentine: column 1 open only at row 4, column 3 open only at row 0
    assert check_environment(_hand_made()) == []


def test_check_environment_reports_problems():
    # goals only behind the obstacle at (2, 0)?  Not here: (2, 2) is reachable via (1, 4).
    walled = _hand_made(
        static_cells=((1, 0), (1, 1), (1, 2), (1, 3), (1, 4), (3, 2), (3, 3), (3, 4))
    )
    assert any("not connected" in p for p in check_environment(walled))
    few = _hand_made(goal_cells=((2, 2),))
    assert any("goal cells" in p for p in check_environment(few))
    on_home = _hand_made(ego_start_cell=(0, 0))
    assert any("home" in p for p in check_environment(on_home))


def test_construction_rejects_inconsistent_cells():
    with pytest.raises(ScenarioError, match="static"):
        _hand_made(goal_cells=((1, 0),))
    with pytest.raises(ScenarioError, match="distinct"):
        _hand_made(ego_start_cell=(2, 0))
    with pytest.raises(ScenarioError):
        _hand_made(goal_cells=((9, 9),))
    with pytest.raises(ScenarioError, match="seed"):
        generate_environment(-1)
