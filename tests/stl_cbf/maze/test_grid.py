"""The 8 x 5 grid of 0.4 m cells over W = [-1.6, 1.6] x [-1, 1] (Section V)."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.grid import (
    CELL_CENTERS,
    CELL_SIZE,
    COLUMNS,
    HOME_CELLS,
    ROWS,
    cell_center,
    cell_index,
    cell_indices_of,
    cell_of,
    index_cell,
    neighbors,
)


@pytest.mark.parametrize(
    ("cell", "center"),
    [
        ((0, 0), (-1.4, -0.8)),  # -1.6 + 0.2, -1.0 + 0.2
        ((7, 4), (1.4, 0.8)),  # -1.6 + 7.5 * 0.4, -1.0 + 4.5 * 0.4
        ((3, 2), (-0.2, 0.0)),  # -1.6 + 3.5 * 0.4, -1.0 + 2.5 * 0.4
    ],
)
def test_cell_center_by_hand(cell, center):
    np.testing.assert_allclose(cell_center(cell), center, atol=1e-12)


def test_constants_match_section_v():
    assert (CELL_SIZE, COLUMNS, ROWS) == (0.4, 8, 5)
    assert set(HOME_CELLS) == {(0, 0), (7, 0), (0, 4), (7, 4)}


def test_cell_of_inverts_cell_center_and_index_round_trips():
    for i in range(COLUMNS * ROWS):
        cell = index_cell(i)
        assert cell_index(cell) == i
        assert cell_of(cell_center(cell)) == cell
        np.testing.assert_array_equal(CELL_CENTERS[i], cell_center(cell))


@pytest.mark.parametrize(
    ("point", "cell"),
    [
        ((-1.2, -1.0), (1, 0)),  # on the border x = -1.2: the larger column
        ((0.0, 0.2), (4, 3)),  # a cell corner: larger column and row
        ((1.6, 1.0), (7, 4)),  # the arena's corner clamps into the grid
        ((-2.0, 5.0), (0, 4)),  # outside W: clamped
        ((0.1, -0.1, 3.0), (4, 2)),  # a pose: the heading is ignored
    ],
)
def test_cell_of_borders_and_clamping(point, cell):
    assert cell_of(np.array(point)) == cell


def test_cell_indices_of_is_vectorized():
    pts = np.array([[[-1.5, -0.9], [1.5, 0.9]], [[0.0, 0.0], [-0.1, 0.1]]])
    np.testing.assert_array_equal(
        cell_indices_of(pts), [[0, 7 * ROWS + 4], [4 * ROWS + 2, 3 * ROWS + 2]]
    )


def test_neighbors_order_and_edges():
    assert neighbors((3, 2)) == [(4, 2), (2, 2), (3, 3), (3, 1)]
    assert neighbors((0, 0)) == [(1, 0), (0, 1)]
    assert neighbors((7, 4)) == [(6, 4), (7, 3)]


@pytest.mark.parametrize("bad", [(8, 0), (0, 5), (-1, 0), "ab", None])
def test_bad_cells_raise(bad):
    with pytest.raises(ScenarioError):
        cell_index(bad)
