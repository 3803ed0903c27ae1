"""Random maze environments E(seed) of Section V.

The paper's set E of environments (Section V): on the 8 x 5 grid over W = [-1.6, 1.6] x [-1, 1],
(1) 8 static obstacle cells; (2) the 4 moving obstacles and the ego start in different cells, none
in a static cell; (3) 3 goal cells with at least one feasible path to a goal at initialization;
the 4 corner cells are the home set H and are never obstacles.

Choices where the paper is silent (also in the README ``maze`` block):

* static cells, obstacle starts, the ego start and the goals are 16 *distinct non-home* cells: the
  corners stay clear at the start, goals differ from home cells, nothing starts on a goal;
* the 32 static-free cells form ONE 4-connected region (so every goal and every home cell is
  reachable from everywhere once the moving obstacles move away, and no obstacle is walled in);
* at initialization at least one goal is reachable from the ego start with the obstacle start
  cells also blocked (the paper's condition (3));
* invalid draws are redrawn from the same ``np.random.default_rng(seed)`` stream, so the same seed
  always gives the same environment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.grid import (
    CELL_CENTERS,
    HOME_CELLS,
    HOME_INDICES,
    NUM_CELLS,
    cell_center,
    cell_index,
    index_cell,
)
from stl_cbf.maze.path_distance import bfs

NUM_STATIC = 8
NUM_MOVING = 4
NUM_GOALS = 3
MAX_DRAWS = 10_000  # redraws before generate_environment gives up (never reached in practice)


def _cells(value, name: str) -> tuple[tuple[int, int], ...]:
    try:
        cells = tuple((int(c[0]), int(c[1])) for c in value)
    except (TypeError, IndexError, ValueError) as exc:
        raise ScenarioError(
            f"{name}={value!r}: expected a sequence of (column, row) cells"
        ) from exc
    for c in cells:
        cell_index(c)  # range check
    return cells


@dataclass(frozen=True)
class MazeEnvironment:
    """One environment E of Section V (cells are ``(column, row)``; see stl_cbf.maze.grid).

    Attributes:
        static_cells: the static obstacle cells (8 in E); their centres are ``SO``.
        obstacle_start_cells: start cell of moving obstacle i+1 (robot id i+1) at position i.
        ego_start_cell: start cell of the ego (robot id 0).
        goal_cells: the goal set G (3 in E), sorted.
        home_cells: the home set H (the 4 corners).
        seed: the seed it was generated from (None if built by hand).
        draws: how many draws generate_environment needed (1 if built by hand).

    Derived arrays (read-only): ``static_blocked`` (40,) bool, ``static_centers`` (S, 2),
    ``goal_centers`` (3, 2), ``home_centers`` (4, 2), ``obstacle_start_centers`` (4, 2),
    ``ego_start_center`` (2,).

    Construction checks that cells are on the grid, distinct, and that no home/start/goal cell is
    a static cell; :func:`check_environment` checks the full set E (counts, connectivity,
    feasibility).
    """

    static_cells: tuple[tuple[int, int], ...]
    obstacle_start_cells: tuple[tuple[int, int], ...]
    ego_start_cell: tuple[int, int]
    goal_cells: tuple[tuple[int, int], ...]
    home_cells: tuple[tuple[int, int], ...] = HOME_CELLS
    seed: int | None = None
    draws: int = 1
    static_blocked: np.ndarray = field(init=False, repr=False, compare=False)
    static_centers: np.ndarray = field(init=False, repr=False, compare=False)
    goal_centers: np.ndarray = field(init=False, repr=False, compare=False)
    home_centers: np.ndarray = field(init=False, repr=False, compare=False)
    obstacle_start_centers: np.ndarray = field(init=False, repr=False, compare=False)
    ego_start_center: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        static = _cells(self.static_cells, "static_cells")
        starts = _cells(self.obstacle_start_cells, "obstacle_start_cells")
        (ego,) = _cells((self.ego_start_cell,), "ego_start_cell")
        goals = _cells(self.goal_cells, "goal_cells")
        homes = _cells(self.home_cells, "home_cells")
        if not goals:
            raise ScenarioError("goal_cells is empty: give at least one goal cell")
        if not homes:
            raise ScenarioError("home_cells is empty: give at least one home cell")
        occupied = [*starts, ego]
        if len(set(occupied)) != len(occupied):
            raise ScenarioError(
                f"obstacle starts {starts} and ego start {ego} must be distinct cells"
            )
        for name, cells in (
            ("obstacle start", starts),
            ("ego start", (ego,)),
            ("goal", goals),
            ("home", homes),
        ):
            bad = sorted(set(cells) & set(static))
            if bad:
                raise ScenarioError(f"{name} cells {bad} are static obstacle cells: move them")
        for name, value in (("static_cells", static), ("goal_cells", goals), ("home_cells", homes)):
            if len(set(value)) != len(value):
                raise ScenarioError(f"{name}={value}: cells must be distinct")
        object.__setattr__(self, "static_cells", static)
        object.__setattr__(self, "obstacle_start_cells", starts)
        object.__setattr__(self, "ego_start_cell", ego)
        object.__setattr__(self, "goal_cells", goals)
        object.__setattr__(self, "home_cells", homes)
        blocked = np.zeros(NUM_CELLS, dtype=bool)
        for c in static:
            blocked[cell_index(c)] = True
        arrays = {
            "static_blocked": blocked,
            "static_centers": _centers(static),
            "goal_centers": _centers(goals),
            "home_centers": _centers(homes),
            "obstacle_start_centers": _centers(starts),
            "ego_start_center": cell_center(ego),
        }
        for name, array in arrays.items():
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def free_cells(self) -> tuple[tuple[int, int], ...]:
        """All cells that are not static obstacles, by flat index."""
        return tuple(index_cell(i) for i in range(NUM_CELLS) if not self.static_blocked[i])

    def goal_set(self, basing: bool) -> tuple[tuple[int, int], ...]:
        """The active goal set: H if the basing signal B is true, else G (Eq. (23))."""
        return self.home_cells if basing else self.goal_cells

    def initial_poses(self, headings: np.ndarray | None = None) -> np.ndarray:
        """(3, 1 + M) initial poses at the cell centres: column 0 the ego, then the obstacles.

        Args:
            headings: (1 + M,) headings [rad]; default 0 (facing +x) for every robot.
        """
        xy = np.vstack([self.ego_start_center[None, :], self.obstacle_start_centers]).T
        n = xy.shape[1]
        th = np.zeros(n) if headings is None else np.asarray(headings, dtype=float).reshape(-1)
        if th.shape != (n,):
            raise ScenarioError(f"headings of shape {th.shape}: expected ({n},)")
        return np.vstack([xy, th[None, :]])


def _centers(cells) -> np.ndarray:
    if not cells:
        return np.zeros((0, 2))
    return CELL_CENTERS[[cell_index(c) for c in cells]].copy()


def check_environment(env: MazeEnvironment) -> list[str]:
    """Problems that keep ``env`` out of the paper's set E (an empty list means valid).

    Checks the counts (8 static, 4 moving, 3 goals, the 4 corner homes), that the 16 cells are
    distinct and not home cells, that the static-free cells are one 4-connected region, and that a
    goal is reachable from the ego start with the obstacle start cells blocked.
    """
    problems = []
    if len(env.static_cells) != NUM_STATIC:
        problems.append(f"{len(env.static_cells)} static cells, expected {NUM_STATIC}")
    if len(env.obstacle_start_cells) != NUM_MOVING:
        problems.append(f"{len(env.obstacle_start_cells)} moving obstacles, expected {NUM_MOVING}")
    if len(env.goal_cells) != NUM_GOALS:
        problems.append(f"{len(env.goal_cells)} goal cells, expected {NUM_GOALS}")
    if set(env.home_cells) != set(HOME_CELLS):
        problems.append(f"home cells {env.home_cells} are not the 4 corners {HOME_CELLS}")
    cells = [*env.static_cells, *env.obstacle_start_cells, env.ego_start_cell, *env.goal_cells]
    if len(set(cells)) != len(cells):
        problems.append("static, obstacle start, ego start and goal cells are not all distinct")
    on_home = sorted(set(cells) & set(HOME_CELLS))
    if on_home:
        problems.append(f"cells {on_home} are home (corner) cells")
    start = cell_index(env.ego_start_cell)
    dist, _ = bfs(start, env.static_blocked)
    unreachable = [
        index_cell(i) for i in range(NUM_CELLS) if dist[i] < 0 and not env.static_blocked[i]
    ]
    if unreachable:
        problems.append(f"free cells {unreachable} are not connected to the ego start")
    blocked = env.static_blocked.copy()
    for c in env.obstacle_start_cells:
        blocked[cell_index(c)] = True
    dist, _ = bfs(start, blocked)
    if all(dist[cell_index(g)] < 0 for g in env.goal_cells):
        problems.append("no goal is reachable from the ego start past the moving obstacles")
    return problems


_NON_HOME = np.array([i for i in range(NUM_CELLS) if i not in HOME_INDICES])


def _valid_draw(static: np.ndarray, starts: np.ndarray, ego: int, goals: np.ndarray) -> bool:
    blocked = np.zeros(NUM_CELLS, dtype=bool)
    blocked[static] = True
    dist, _ = bfs(ego, blocked)
    if np.count_nonzero(dist >= 0) != NUM_CELLS - NUM_STATIC:
        return False  # static cells split the free cells into several regions
    blocked[starts] = True
    dist, _ = bfs(ego, blocked)
    return bool(np.any(dist[goals] >= 0))


def generate_environment(seed: int) -> MazeEnvironment:
    """Draw the environment E(seed) of Section V (see the module docstring for the rules).

    Each draw is one permutation of the 36 non-home cells from ``np.random.default_rng(seed)``:
    the first 8 are static, the next 4 the obstacle starts (robot ids 1..4), then the ego start,
    then 3 goals. Invalid draws are redrawn from the same stream.

    Args:
        seed: a non-negative int.

    Returns:
        The :class:`MazeEnvironment`; the same seed always gives an equal environment.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ScenarioError(f"seed={seed!r}: expected a non-negative int")
    rng = np.random.default_rng(int(seed))
    for draw in range(1, MAX_DRAWS + 1):
        perm = rng.permutation(_NON_HOME)
        static, starts, ego, goals = perm[:8], perm[8:12], int(perm[12]), perm[13:16]
        if _valid_draw(static, starts, ego, goals):
            return MazeEnvironment(
                static_cells=tuple(index_cell(i) for i in sorted(static)),
                obstacle_start_cells=tuple(index_cell(i) for i in starts),
                ego_start_cell=index_cell(ego),
                goal_cells=tuple(index_cell(i) for i in sorted(goals)),
                seed=int(seed),
                draws=draw,
            )
    raise ScenarioError(
        f"seed={seed}: no valid environment in {MAX_DRAWS} draws"
    )  # pragma: no cover
