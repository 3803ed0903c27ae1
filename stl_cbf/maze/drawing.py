"""MazeArtist: the maze, goals, obstacles, expert signal, tube and ego path on a matplotlib axes.

Used on the Robotarium figure (``r._axes_handle``, projected onto the testbed floor) by
``MazeController.draw_on`` when ``show_figure=True``, and by the experiments' figures and
animations on any axes.
This module imports matplotlib; ``import stl_cbf`` / ``import stl_cbf.maze`` never import it.

Colours: static obstacle cells dark grey, goal cells G green, home cells H blue (the active goal
set drawn solid, the other hatched/faint), moving obstacles red discs of radius 0.18 m (their OA
margin, Eq. (25)), expert waypoint signal orange, tube (disc of radius
rho(s, 0) around s(t)) translucent orange, ego path black.
"""

from __future__ import annotations

from typing import Any

import matplotlib.patches as mpatches
import numpy as np

from stl_cbf.maze.grid import CELL_SIZE, COLUMNS, ROWS, X_MAX, X_MIN, Y_MAX, Y_MIN, cell_center

OBSTACLE_MARGIN = 0.18  # [m] OA's moving-obstacle clearance, Eq. (25)
STATIC_COLOR = "0.25"
GOAL_COLOR = "tab:green"
HOME_COLOR = "tab:blue"
MOVING_COLOR = "tab:red"
EXPERT_COLOR = "tab:orange"
PATH_COLOR = "black"


def _cells(env: Any, name: str) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in c) for c in getattr(env, name, ())]


class MazeArtist:
    """Draws one maze environment and updates the moving parts per frame.

    Args:
        ax: a matplotlib Axes in arena coordinates [m] (e.g. the Robotarium's ``r._axes_handle``).
        env: a MazeEnvironment (``static_cells``, ``goal_cells``, ``home_cells``).
        zorder: base z-order; the Robotarium draws robots at z-order ~2-3, so the maze goes below.
        n_obstacles: number of moving obstacles drawn (4 in Section V).
    """

    def __init__(self, ax: Any, env: Any, zorder: float = 0.5, n_obstacles: int = 4) -> None:
        self.ax = ax
        self.env = env
        z = zorder
        half = CELL_SIZE / 2
        self.grid_lines = []
        for i in range(1, COLUMNS):
            x = X_MIN + i * CELL_SIZE
            (ln,) = ax.plot([x, x], [Y_MIN, Y_MAX], color="0.8", lw=0.5, zorder=z)
            self.grid_lines.append(ln)
        for j in range(1, ROWS):
            y = Y_MIN + j * CELL_SIZE
            (ln,) = ax.plot([X_MIN, X_MAX], [y, y], color="0.8", lw=0.5, zorder=z)
            self.grid_lines.append(ln)

        def square(cell: tuple[int, int], **kw: Any) -> mpatches.Rectangle:
            c = cell_center(cell)
            patch = mpatches.Rectangle((c[0] - half, c[1] - half), CELL_SIZE, CELL_SIZE, **kw)
            ax.add_patch(patch)
            return patch

        self.static_patches = [
            square(c, facecolor=STATIC_COLOR, edgecolor="none", zorder=z + 0.1)
            for c in _cells(env, "static_cells")
        ]
        self.goal_patches = [
            square(c, facecolor=GOAL_COLOR, edgecolor=GOAL_COLOR, alpha=0.35, zorder=z + 0.1)
            for c in _cells(env, "goal_cells")
        ]
        self.home_patches = [
            square(c, facecolor=HOME_COLOR, edgecolor=HOME_COLOR, alpha=0.15, zorder=z + 0.1)
            for c in _cells(env, "home_cells")
        ]
        self.obstacle_patches = []
        for _ in range(n_obstacles):
            disc = mpatches.Circle(
                (np.nan, np.nan),
                OBSTACLE_MARGIN,
                facecolor=MOVING_COLOR,
                edgecolor=MOVING_COLOR,
                alpha=0.25,
                zorder=z + 0.2,
            )
            ax.add_patch(disc)
            self.obstacle_patches.append(disc)
        (self.expert_line,) = ax.plot(
            [], [], color=EXPERT_COLOR, lw=1.5, ls="--", zorder=z + 0.3, label="expert s"
        )
        self.tube_patch = mpatches.Circle(
            (np.nan, np.nan),
            0.0,
            facecolor=EXPERT_COLOR,
            edgecolor=EXPERT_COLOR,
            alpha=0.3,
            zorder=z + 0.3,
        )
        ax.add_patch(self.tube_patch)
        (self.path_line,) = ax.plot([], [], color=PATH_COLOR, lw=1.2, zorder=z + 0.4, label="ego")
        self._basing: bool | None = None
        self.set_basing(False)

    def set_basing(self, basing: bool) -> None:
        """Highlight the active goal set: G while B is false, the home cells H once B is true."""
        basing = bool(basing)
        if basing == self._basing:
            return
        self._basing = basing
        for p in self.goal_patches:
            p.set_alpha(0.1 if basing else 0.45)
        for p in self.home_patches:
            p.set_alpha(0.45 if basing else 0.1)

    def update(
        self,
        poses: np.ndarray | None = None,
        expert: np.ndarray | None = None,
        reference: np.ndarray | None = None,
        rho: float | None = None,
        path: np.ndarray | None = None,
        basing: bool | None = None,
    ) -> list[Any]:
        """Move the per-frame artists; arguments left None keep their previous state.

        Args:
            poses: (3, N) poses of all robots (robot 0 the ego, 1..N-1 moving obstacles).
            expert: (T, >=2) expert signal samples (x, y in the first two columns).
            reference: (>=2,) current reference s(t) (the tube's centre); NaN hides the tube.
            rho: tube radius rho(s, 0) [m]; NaN hides the tube.
            path: (K, >=2) ego positions so far.
            basing: the basing signal B (switches the highlighted goal set).

        Returns:
            The artists changed (for blitting).
        """
        changed: list[Any] = []
        if poses is not None:
            poses = np.asarray(poses)
            for i, disc in enumerate(self.obstacle_patches):
                if i + 1 < poses.shape[1]:
                    disc.center = (float(poses[0, i + 1]), float(poses[1, i + 1]))
                    changed.append(disc)
        if expert is not None:
            expert = np.asarray(expert)
            self.expert_line.set_data(expert[:, 0], expert[:, 1])
            changed.append(self.expert_line)
        if reference is not None or rho is not None:
            if reference is not None:
                self.tube_patch.center = (float(reference[0]), float(reference[1]))
            if rho is not None:
                radius = float(rho)
                self.tube_patch.set_radius(radius if np.isfinite(radius) else 0.0)
            changed.append(self.tube_patch)
        if path is not None:
            path = np.asarray(path)
            self.path_line.set_data(path[:, 0], path[:, 1])
            changed.append(self.path_line)
        if basing is not None:
            self.set_basing(basing)
        return changed
