"""BFS over free cells and the path distance P_⊙ (Section V) on hand-made mazes."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.grid import cell_center, cell_index, index_cell
from stl_cbf.maze.path_distance import (
    bfs,
    frozen_obstacle_mask,
    path_distance,
    path_distances,
    static_mask,
)

# A serpentine maze: column 1 is a wall except (1, 4), column 3 is a wall except (3, 0).
WALLS = ((1, 0), (1, 1), (1, 2), (1, 3), (3, 1), (3, 2), (3, 3), (3, 4))


@pytest.mark.parametrize(
    ("start", "goal", "moves"),
    [
        ((0, 0), (0, 0), 0),
        ((0, 0), (0, 4), 4),  # straight up column 0
        ((0, 0), (2, 4), 6),  # up 4, right 2 through the gap at (1, 4)
        ((0, 0), (2, 0), 10),  # up 4, right 2, down 4
        ((0, 0), (4, 0), 12),  # ... then right 2 through the gap at (3, 0)
        ((0, 0), (7, 4), 19),  # ... then 3 right and 4 up: 12 + 3 + 4
    ],
)
def test_bfs_distances_in_a_serpentine(start, goal, moves):
    dist, _ = bfs(cell_index(start), static_mask(WALLS))
    assert dist[cell_index(goal)] == moves
    for w in WALLS:
        assert dist[cell_index(w)] == -1


def test_bfs_open_grid_is_manhattan():
    dist, _ = bfs(cell_index((2, 1)), np.zeros(40, dtype=bool))
    for i in range(40):
        c, r = index_cell(i)
        assert dist[i] == abs(c - 2) + abs(r - 1)


def test_path_distance_selects_fewest_cells_not_nearest_euclid():
    # goal (2, 0) is 0.8 m away in a straight line but 10 moves; (0, 4) is 1.6 m and 4 moves
    x0 = cell_center((0, 0))
    pd = path_distance(x0, [(2, 0), (0, 4)], WALLS)
    assert pd.goal_cell == (0, 4) and pd.cells == 4 and pd.feasible
    assert pd.p0 == pytest.approx(1.6)
    # P(w) = ||w - c||: at the goal centre 0, at (0, 1)'s centre 1.2 m
    assert pd.value(cell_center((0, 4))) == 0.0
    assert pd.value(cell_center((0, 1))) == pytest.approx(1.2)
    assert pd.difference(cell_center((0, 1))) == pytest.approx(0.4)  # Eq. (26)
    assert [index_cell(i) for i in pd.path] == [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4)]


def test_tie_break_by_euclidean_distance_then_index():
    # from (3, 2) in an open grid, (5, 2) and (3, 4) are both 2 moves and 0.8 m: index decides
    x0 = cell_center((3, 2))
    pd = path_distance(x0, [(5, 2), (3, 4)], ())
    assert pd.goal_cell == (3, 4)  # index 3*5+4 = 19 < 5*5+2 = 27
    # an off-centre x0 closer to (5, 2) wins on Euclidean distance
    pd = path_distance(x0 + np.array([0.15, 0.0]), [(5, 2), (3, 4)], ())
    assert pd.goal_cell == (5, 2)


def test_frozen_obstacles_block_cells_and_fallback_is_infeasible():
    x0 = cell_center((0, 0))
    # an obstacle in (0, 2) cuts column 0, the only way out of the serpentine's first corridor
    obstacles = np.array(cell_center((0, 2)))[None, :]
    pd = path_distance(x0, [(2, 4)], WALLS, obstacles)
    assert not pd.feasible
    assert pd.goal_cell == (2, 4) and pd.cells == 6  # static-only fallback
    # in the open grid the same obstacle only lengthens nothing: (0,0)->(2,4) has other routes
    pd = path_distance(x0, [(2, 4)], (), obstacles)
    assert pd.feasible and pd.cells == 6 and cell_index((0, 2)) not in pd.path


def test_frozen_mask_clearance():
    centre = cell_center((3, 2))
    assert np.flatnonzero(frozen_obstacle_mask(centre[None, :])).tolist() == [cell_index((3, 2))]
    # 0.02 m from the border with (4, 2): within the 0.03 m clearance, both cells blocked
    near = centre + np.array([0.18, 0.0])
    blocked = np.flatnonzero(frozen_obstacle_mask(near[None, :])).tolist()
    assert blocked == sorted([cell_index((3, 2)), cell_index((4, 2))])
    assert np.flatnonzero(frozen_obstacle_mask(near[None, :], clearance=0.0)).tolist() == [
        cell_index((3, 2))
    ]
    # at a corner: four cells
    corner = centre + np.array([0.2, 0.2])
    assert np.count_nonzero(frozen_obstacle_mask(corner[None, :])) == 4
    assert not frozen_obstacle_mask(None).any()


def test_start_cell_is_never_blocked_and_one_bfs_serves_both_sets():
    x0 = cell_center((4, 2))
    obstacles = np.array([x0 + np.array([0.05, 0.0])])  # an obstacle in the ego's own cell
    pd_g, pd_h = path_distances(x0, ([(6, 2)], [(7, 4), (0, 0)]), (), obstacles)
    assert pd_g.feasible and pd_g.cells == 2
    assert pd_h.goal_cell == (7, 4) and pd_h.cells == 5


def test_disconnected_goal_raises():
    box = ((1, 0), (0, 1), (1, 1))  # (0, 0) walled in
    with pytest.raises(ScenarioError, match="disconnected"):
        path_distance(cell_center((0, 0)), [(5, 2)], box)


def test_frozen_mask_matches_the_chebyshev_definition():
    # brute force: cell blocked iff the obstacle is in it or its square is within clearance
    from stl_cbf.maze.grid import CELL_CENTERS

    rng = np.random.default_rng(1)
    for _ in range(300):
        obs = rng.uniform([-1.7, -1.1], [1.7, 1.1], size=(rng.integers(1, 5), 2))
        clearance = float(rng.choice([0.0, 0.03, 0.1]))
        gap = np.abs(obs[:, None, :] - CELL_CENTERS[None]) - 0.2
        cheb = np.max(np.maximum(gap, 0.0), axis=-1)
        own = np.zeros(40, dtype=bool)
        for o in obs:
            own[cell_index(cell_of_clamped(o))] = True
        expected = own | np.any(cheb <= clearance, axis=0) if clearance > 0 else own
        np.testing.assert_array_equal(frozen_obstacle_mask(obs, clearance), expected)


def cell_of_clamped(p):
    from stl_cbf.maze.grid import cell_of

    return cell_of(p)


def test_equal_length_paths_are_broken_by_the_neighbour_order():
    # The module's rule: BFS visits neighbours in the order (+x, -x, +y, -y), FIFO. From (0, 0)
    # to (2, 2) in an open grid (6 shortest paths), by hand: (1, 0) is dequeued before (0, 1),
    # so (2, 0) and (1, 1) get parent (1, 0); (2, 1) is reached first from (2, 0); (2, 2) first
    # from (2, 1): the path goes along x first, then y.
    pd = path_distance(cell_center((0, 0)), [(2, 2)], ())
    assert [index_cell(i) for i in pd.path] == [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)]
    # and from (2, 2) back to (0, 0): -x before -y, so x first again
    pd = path_distance(cell_center((2, 2)), [(0, 0)], ())
    assert [index_cell(i) for i in pd.path] == [(2, 2), (1, 2), (0, 2), (0, 1), (0, 0)]


@pytest.mark.parametrize(
    ("obstacles", "match"),
    [
        (np.zeros((2, 3)), r"obstacles of shape \(2, 3\)"),  # poses instead of points
        (np.zeros(4), r"obstacles of shape \(4,\)"),  # flattened: was re-cut into 2 points
        (np.array([[0.1, np.nan]]), r"not finite"),  # was a bare 'cannot convert float NaN'
    ],
)
def test_bad_obstacle_arrays_raise(obstacles, match):
    x0 = cell_center((0, 0))
    with pytest.raises(ScenarioError, match=match):
        frozen_obstacle_mask(obstacles)
    with pytest.raises(ScenarioError, match=match):
        path_distance(x0, [(5, 2)], (), obstacles)
