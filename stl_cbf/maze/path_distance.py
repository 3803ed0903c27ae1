"""Breadth-first search over free cells and the path distance P_⊙ of Section V.

P_⊙ (Section V, Eq. (26)):

1. find the shortest feasible path (in number of cells, 4-connected, through free cells) from the
   cell of the reference start ``Π x0`` to a goal cell of the set ⊙ (G or H);
2. record the centre ``c`` of that goal; ``P_⊙(w) = ||w - c||`` (Euclidean, [m]);
3. ``ΔP_⊙(s, t) = P_⊙(Π x0) - P_⊙(Π s(t + 10))``.

Choices the paper leaves open (also in the README ``maze`` block):

* **Blocked cells** are the static obstacle cells plus the cells of the moving obstacles frozen at
  the query time (:func:`frozen_obstacle_mask`): an obstacle blocks the cell it is in and every cell
  whose square lies within ``clearance`` (default 0.03 m) of it, so a path never runs along the
  centre line of a cell that an obstacle straddles. The expert plans with the same mask, so the goal
  the expert heads for is the goal ``c`` of P_⊙. The start cell is never blocked.
* **Tie-break** between goals at the same number of cells: the smaller Euclidean distance
  ``||Π x0 - g||``, then the smaller flat cell index (:func:`stl_cbf.maze.grid.cell_index`).
  The BFS visits neighbours in the fixed order (+x, -x, +y, -y), so the path is deterministic.
* **No feasible goal** (all goals of ⊙ cut off by frozen moving obstacles): P_⊙ falls back to the
  nearest goal by a BFS over the static cells only, and ``feasible`` is False. (Environments from
  :func:`stl_cbf.maze.environment.generate_environment` have every free cell reachable from every
  other over static-free cells, so the fallback always exists there.)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.grid import (
    CELL_CENTERS,
    CELL_SIZE,
    COLUMNS,
    NEIGHBOR_INDICES,
    NUM_CELLS,
    ROWS,
    X_MIN,
    Y_MIN,
    cell_index,
    index_cell,
)

OBSTACLE_CELL_CLEARANCE = 0.03  # [m] a frozen obstacle this close to a cell's square blocks it too
_CENTERS_LIST = CELL_CENTERS.tolist()


def _bfs_lists(start: int, free: list) -> tuple[list, list]:
    dist = [-1] * NUM_CELLS
    parent = [-1] * NUM_CELLS
    dist[start] = 0
    queue = deque((start,))
    while queue:
        i = queue.popleft()
        d = dist[i] + 1
        for j in NEIGHBOR_INDICES[i]:
            if dist[j] < 0 and free[j]:
                dist[j] = d
                parent[j] = i
                queue.append(j)
    return dist, parent


def _cell_index_xy(x: float, y: float) -> int:
    """Flat index of the cell of (x, y); the same rule as grid.cell_indices_of, for one point."""
    column = min(max(math.floor((x - X_MIN) / CELL_SIZE + 1e-9), 0), COLUMNS - 1)
    row = min(max(math.floor((y - Y_MIN) / CELL_SIZE + 1e-9), 0), ROWS - 1)
    return column * ROWS + row


def _obstacle_points(obstacles) -> np.ndarray:
    """``obstacles`` as a finite (M, 2) float array: (M, 2), one (2,) point, or empty."""
    points = np.asarray(obstacles, dtype=float)
    if points.size == 0 or points.shape == (2,):
        points = points.reshape(-1, 2)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ScenarioError(
            f"obstacles of shape {points.shape}: expected (M, 2) positions [m] (x, y only)"
        )
    if not np.all(np.isfinite(points)):
        raise ScenarioError(f"obstacles {points.tolist()} are not finite; pass finite positions")
    return points


def _blocked_by(obstacles: np.ndarray, clearance: float) -> set:
    """Flat indices of the cells blocked by frozen obstacles (see frozen_obstacle_mask)."""
    out = set()
    half = CELL_SIZE / 2
    for x, y in obstacles.tolist():
        i = _cell_index_xy(x, y)
        out.add(i)
        if clearance <= 0:
            continue
        c, r = divmod(i, ROWS)
        # offset from the cell centre; a neighbour is blocked if its square is within clearance
        dx = x - (X_MIN + (c + 0.5) * CELL_SIZE)
        dy = y - (Y_MIN + (r + 0.5) * CELL_SIZE)
        for sc in (-1, 0, 1):
            gx = max(abs(dx - sc * CELL_SIZE) - half, 0.0)
            if gx > clearance or not 0 <= c + sc < COLUMNS:
                continue
            for sr in (-1, 0, 1):
                gy = max(abs(dy - sr * CELL_SIZE) - half, 0.0)
                if gy <= clearance and 0 <= r + sr < ROWS:
                    out.add((c + sc) * ROWS + r + sr)
    return out


def bfs(start: int, blocked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4-connected breadth-first search over the unblocked cells from one start cell.

    Args:
        start: flat index of the start cell (searched even if ``blocked[start]``).
        blocked: (40,) bool, True for cells that cannot be entered.

    Returns:
        ``(dist, parent)``: (40,) int arrays; ``dist[i]`` is the number of moves from ``start`` to
        cell ``i`` (-1 if unreachable), ``parent[i]`` the previous cell on one shortest path (-1 at
        the start and for unreachable cells).
    """
    blocked = np.asarray(blocked, dtype=bool)
    if blocked.shape != (NUM_CELLS,):
        raise ScenarioError(f"blocked mask of shape {blocked.shape}: expected ({NUM_CELLS},)")
    start = int(start)
    if not 0 <= start < NUM_CELLS:
        raise ScenarioError(f"start cell index {start} is outside 0..{NUM_CELLS - 1}")
    dist, parent = _bfs_lists(start, (~blocked).tolist())
    return np.array(dist), np.array(parent)


def reconstruct_path(parent: np.ndarray, goal: int) -> list[int]:
    """Flat cell indices from the BFS start to ``goal`` (inclusive) by following ``parent``."""
    path = [int(goal)]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    path.reverse()
    return path


def static_mask(static_cells) -> np.ndarray:
    """(40,) bool mask of the given ``(column, row)`` cells."""
    mask = np.zeros(NUM_CELLS, dtype=bool)
    for cell in static_cells:
        mask[cell_index(cell)] = True
    return mask


def frozen_obstacle_mask(
    obstacles: np.ndarray | None, clearance: float = OBSTACLE_CELL_CLEARANCE
) -> np.ndarray:
    """Cells blocked by moving obstacles frozen at their current positions.

    Each obstacle blocks the cell containing it and every cell whose closed square is within
    ``clearance`` of it (Chebyshev distance; at most 4 cells when it sits on a cell corner).

    Args:
        obstacles: (M, 2) positions [m] (or None / empty for no moving obstacles).
        clearance: [m] >= 0.

    Returns:
        (40,) bool mask.

    Raises:
        ScenarioError: if ``obstacles`` is not (M, 2) (or one (2,) point) or not finite.
    """
    mask = np.zeros(NUM_CELLS, dtype=bool)
    if obstacles is None:
        return mask
    obstacles = _obstacle_points(obstacles)
    if obstacles.shape[0] == 0:
        return mask
    mask[sorted(_blocked_by(obstacles, float(clearance)))] = True
    return mask


@dataclass(frozen=True)
class PathDistance:
    """The path distance P_⊙ for one reference start ``x0`` and goal set ⊙ (Section V).

    Attributes:
        goal_cell: ``(column, row)`` of the selected goal.
        center: (2,) its centre ``c`` [m].
        cells: number of moves of the shortest path (0 if ``x0`` is in the goal cell).
        path: flat cell indices from the start cell to the goal cell (inclusive).
        p0: ``P_⊙(Π x0) = ||Π x0 - c||`` [m].
        feasible: True if the goal is reachable with the frozen moving obstacles' cells blocked;
            False if it comes from the static-only fallback.
    """

    goal_cell: tuple[int, int]
    center: np.ndarray
    cells: int
    path: tuple[int, ...]
    p0: float
    feasible: bool

    def value(self, w: np.ndarray) -> np.ndarray:
        """``P_⊙(w) = ||w - c||`` for (..., 2) points ``w`` [m]; returns (...)."""
        w = np.asarray(w, dtype=float)
        dx = w[..., 0] - self.center[0]
        dy = w[..., 1] - self.center[1]
        return np.sqrt(dx * dx + dy * dy)  # the same expression as the spec's predicate

    def difference(self, w_end: np.ndarray) -> np.ndarray:
        """``ΔP_⊙ = P_⊙(Π x0) - P_⊙(w_end)`` (Eq. (26)), (..., 2) ``w_end``."""
        return self.p0 - self.value(w_end)


def select_goal(dist: np.ndarray, goal_indices, x0: np.ndarray) -> int | None:
    """The goal with the fewest cells; ties by ``||Π x0 - g||`` then by flat index.

    Args:
        dist: (40,) BFS distances from :func:`bfs` (-1 = unreachable).
        goal_indices: flat indices of the goal cells of ⊙.
        x0: (2,) or (3,) reference start (only x, y are read).

    Returns:
        The flat index of the selected goal, or None if none is reachable.
    """
    x, y = (float(v) for v in np.asarray(x0, dtype=float).reshape(-1)[:2])
    best = None
    best_key = None
    for g in goal_indices:
        d = int(dist[g])
        if d < 0:
            continue
        cx, cy = _CENTERS_LIST[g]
        key = (d, math.hypot(x - cx, y - cy), int(g))
        if best_key is None or key < best_key:
            best, best_key = int(g), key
    return best


def path_distances(
    x0: np.ndarray,
    goal_sets,
    static_cells=None,
    obstacles: np.ndarray | None = None,
    *,
    blocked_static: np.ndarray | None = None,
    clearance: float = OBSTACLE_CELL_CLEARANCE,
) -> list[PathDistance]:
    """Build P_⊙ for several goal sets ⊙ from one reference start (one BFS serves them all).

    Args:
        x0: (2,) or (3,) reference start ``x0`` (pose; only ``Π x0`` is used) [m].
        goal_sets: sequence of goal sets, each a sequence of ``(column, row)`` cells (e.g. (G, H)).
        static_cells: static obstacle cells (or give ``blocked_static`` directly).
        obstacles: (M, 2) moving-obstacle positions frozen at the query time, or None.
        blocked_static: (40,) bool static mask (overrides ``static_cells``).
        clearance: see :func:`frozen_obstacle_mask`.

    Returns:
        One :class:`PathDistance` per goal set, in order.

    Raises:
        ScenarioError: a goal set is empty, none of its goals is reachable even over
            static-free cells, or ``x0``/``obstacles`` have a wrong shape or are not finite.
    """
    if blocked_static is None:
        blocked_static = static_mask(static_cells or ())
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size < 2 or not np.all(np.isfinite(x0[:2])):
        raise ScenarioError(f"x0={x0!r}: expected a finite (2,) position or (3,) pose")
    start = _cell_index_xy(float(x0[0]), float(x0[1]))
    free = (~np.asarray(blocked_static, dtype=bool)).tolist()
    if obstacles is not None:
        obstacles = _obstacle_points(obstacles)
        for i in _blocked_by(obstacles, float(clearance)):
            free[i] = False
    free[start] = True
    dist, parent = _bfs_lists(start, free)
    fallback = None
    out = []
    for goal_cells in goal_sets:
        goal_indices = [cell_index(g) for g in goal_cells]
        if not goal_indices:
            raise ScenarioError("a goal set is empty: P_⊙ needs at least one goal cell")
        goal = select_goal(dist, goal_indices, x0)
        feasible = goal is not None
        d, par = dist, parent
        if not feasible:
            if fallback is None:
                free_static = (~np.asarray(blocked_static, dtype=bool)).tolist()
                free_static[start] = True
                fallback = _bfs_lists(start, free_static)
            d, par = fallback
            goal = select_goal(d, goal_indices, x0)
            if goal is None:
                raise ScenarioError(
                    f"no goal of {list(goal_cells)} is reachable from cell {index_cell(start)} "
                    "even ignoring moving obstacles: the environment is disconnected"
                )
        center = CELL_CENTERS[goal].copy()
        center.setflags(write=False)
        out.append(
            PathDistance(
                goal_cell=index_cell(goal),
                center=center,
                cells=int(d[goal]),
                path=tuple(reconstruct_path(par, goal)),
                p0=float(np.sqrt((x0[0] - center[0]) ** 2 + (x0[1] - center[1]) ** 2)),
                feasible=feasible,
            )
        )
    return out


def path_distance(
    x0: np.ndarray,
    goal_cells,
    static_cells=None,
    obstacles: np.ndarray | None = None,
    *,
    blocked_static: np.ndarray | None = None,
    clearance: float = OBSTACLE_CELL_CLEARANCE,
) -> PathDistance:
    """Build P_⊙ for the reference start ``x0`` and one goal set (Section V, steps 1-2).

    Same arguments as :func:`path_distances` with a single goal set ``goal_cells``.
    """
    return path_distances(
        x0,
        (goal_cells,),
        static_cells,
        obstacles,
        blocked_static=blocked_static,
        clearance=clearance,
    )[0]
