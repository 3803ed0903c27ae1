"""The 8 x 5 grid of 0.4 m cells laid over the arena W = [-1.6, 1.6] x [-1, 1] (Section V).

A *cell* is a ``(column, row)`` tuple of ints: column 0 spans x in [-1.6, -1.2), row 0 spans
y in [-1.0, -0.6). Cells are also numbered by a flat *index* ``column * ROWS + row`` (0..39), which
the breadth-first searches use for speed; :func:`cell_index` and :func:`index_cell` convert.

The four corner cells are the home set H of Eq. (23); they are never obstacles.
"""

from __future__ import annotations

import numpy as np

from stl_cbf.errors import ScenarioError

CELL_SIZE = 0.4  # [m] side of one cell
COLUMNS = 8  # cells along x
ROWS = 5  # cells along y
NUM_CELLS = COLUMNS * ROWS  # 40
X_MIN, X_MAX = -1.6, 1.6  # [m] arena W along x
Y_MIN, Y_MAX = -1.0, 1.0  # [m] arena W along y

Cell = tuple  # a (column, row) tuple of ints

HOME_CELLS: tuple[tuple[int, int], ...] = (
    (0, 0),
    (COLUMNS - 1, 0),
    (0, ROWS - 1),
    (COLUMNS - 1, ROWS - 1),
)
"""The home set H: the four corner cells, in the order (SW, SE, NW, NE)."""


def _check_cell(cell: tuple[int, int]) -> tuple[int, int]:
    try:
        column, row = int(cell[0]), int(cell[1])
    except (TypeError, IndexError, ValueError) as exc:
        raise ScenarioError(f"cell {cell!r}: expected a (column, row) pair of ints") from exc
    if not (0 <= column < COLUMNS and 0 <= row < ROWS):
        raise ScenarioError(
            f"cell {cell!r} is outside the {COLUMNS} x {ROWS} grid: use 0 <= column < {COLUMNS}, "
            f"0 <= row < {ROWS}"
        )
    return column, row


def cell_index(cell: tuple[int, int]) -> int:
    """Flat index ``column * ROWS + row`` of a cell (0..39)."""
    column, row = _check_cell(cell)
    return column * ROWS + row


def index_cell(index: int) -> tuple[int, int]:
    """The ``(column, row)`` cell of a flat index (inverse of :func:`cell_index`)."""
    index = int(index)
    if not 0 <= index < NUM_CELLS:
        raise ScenarioError(f"cell index {index} is outside 0..{NUM_CELLS - 1}")
    return index // ROWS, index % ROWS


def cell_center(cell: tuple[int, int]) -> np.ndarray:
    """Centre of a cell.

    Args:
        cell: ``(column, row)``.

    Returns:
        (2,) array ``[x, y]`` [m].
    """
    column, row = _check_cell(cell)
    return np.array([X_MIN + (column + 0.5) * CELL_SIZE, Y_MIN + (row + 0.5) * CELL_SIZE])


# (40, 2) centres of every cell, row i = flat index i.
CELL_CENTERS = np.array(
    [
        [X_MIN + (i // ROWS + 0.5) * CELL_SIZE, Y_MIN + (i % ROWS + 0.5) * CELL_SIZE]
        for i in range(NUM_CELLS)
    ]
)
CELL_CENTERS.setflags(write=False)


def cell_indices_of(points: np.ndarray) -> np.ndarray:
    """Flat cell indices of points, vectorized.

    Points on a shared cell border belong to the cell with the larger column/row; points outside W
    are clamped to the nearest border cell (so robots slightly outside still map to a cell).

    Args:
        points: (..., 2) array of ``[x, y]`` [m].

    Returns:
        (...,) int array of flat indices.
    """
    points = np.asarray(points, dtype=float)
    if points.shape[-1] != 2:
        raise ScenarioError(f"points of shape {points.shape}: expected (..., 2) [x, y] coordinates")
    # + 1e-9: a point on a border (up to rounding, e.g. (0.2 + 1.0) / 0.4 = 2.9999...) goes up
    column = np.floor((points[..., 0] - X_MIN) / CELL_SIZE + 1e-9)
    row = np.floor((points[..., 1] - Y_MIN) / CELL_SIZE + 1e-9)
    column = np.clip(column, 0, COLUMNS - 1).astype(int)
    row = np.clip(row, 0, ROWS - 1).astype(int)
    return column * ROWS + row


def cell_of(point: np.ndarray) -> tuple[int, int]:
    """The ``(column, row)`` cell containing a point (see :func:`cell_indices_of` for borders).

    Args:
        point: (2,) ``[x, y]`` [m] (a pose ``[x, y, theta]`` is accepted; only x, y are read).
    """
    point = np.asarray(point, dtype=float).reshape(-1)
    if point.size < 2 or not np.all(np.isfinite(point[:2])):
        raise ScenarioError(f"point {point!r}: expected finite [x, y]")
    return index_cell(int(cell_indices_of(point[:2])))


def neighbors(cell: tuple[int, int]) -> list[tuple[int, int]]:
    """4-connected neighbours inside the grid, in the fixed order (+x, -x, +y, -y)."""
    column, row = _check_cell(cell)
    out = []
    for dc, dr in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        c, r = column + dc, row + dr
        if 0 <= c < COLUMNS and 0 <= r < ROWS:
            out.append((c, r))
    return out


# Neighbour lists by flat index, same (+x, -x, +y, -y) order; used by the BFS.
NEIGHBOR_INDICES: tuple[tuple[int, ...], ...] = tuple(
    tuple(cell_index(n) for n in neighbors(index_cell(i))) for i in range(NUM_CELLS)
)
HOME_INDICES: tuple[int, ...] = tuple(cell_index(c) for c in HOME_CELLS)
