"""The obstacle avoidance function OA of Eq. (25).

    OA(x, t) = min( min_{o in SO} ||x - o||_inf - 0.2,  min_{i=1..4} ||x - o_i(t)|| - 0.18 )

``SO`` are the centres of the static obstacle cells (``||x - o||_inf - 0.2`` is the Chebyshev
distance to the 0.4 m square, negative inside it) and ``o_i(t)`` the moving obstacles' positions
(frozen at the evaluation time in the spec). OA is 1-Lipschitz in ``Π x`` for the Euclidean norm,
since ``||v||_inf <= ||v||`` (Section V), hence 1-Lipschitz for ``||.||_Q``, Q = diag(1, 1, 0).
"""

from __future__ import annotations

import numpy as np

from stl_cbf.errors import ScenarioError

STATIC_MARGIN = 0.2  # [m] half a cell: ||x - o||_inf >= 0.2 keeps x out of the static cell
MOVING_MARGIN = 0.18  # [m] clearance to a moving obstacle's centre (Eq. (25))


def obstacle_avoidance(
    points: np.ndarray,
    static_centers: np.ndarray,
    obstacles: np.ndarray | None = None,
    *,
    static_margin: float = STATIC_MARGIN,
    moving_margin: float = MOVING_MARGIN,
) -> np.ndarray:
    """OA of Eq. (25) at many points, vectorized.

    Args:
        points: (..., d) points with d >= 2 (poses ``[x, y, theta]`` are fine; only ``Π x`` = the
            first two coordinates is read) [m].
        static_centers: (S, 2) centres of the static obstacle cells ``SO`` [m].
        obstacles: (M, 2) moving-obstacle positions ``o_i(t)`` [m] ((2,) for one), or None /
            (0, 2) for none; or (..., M, 2) with the leading axes of ``points`` (one obstacle
            set per point, e.g. the per-sample exogenous array of a Signal).
        static_margin: the 0.2 of Eq. (25) [m].
        moving_margin: the 0.18 of Eq. (25) [m].

    Returns:
        (...) array of OA values [m] (+inf if there are no obstacles at all).

    Raises:
        ScenarioError: for points without x, y, or centres/obstacles not of shape (..., 2).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim == 0 or points.shape[-1] < 2:
        raise ScenarioError(f"points of shape {points.shape}: expected (..., >=2) with x, y first")
    xy = points[..., :2]
    out = np.full(xy.shape[:-1], np.inf)
    static_centers = np.asarray(static_centers, dtype=float)
    if static_centers.size == 0:
        static_centers = static_centers.reshape(0, 2)
    elif static_centers.ndim != 2 or static_centers.shape[1] != 2:
        raise ScenarioError(
            f"static_centers of shape {static_centers.shape}: expected (S, 2) cell centres"
        )
    if static_centers.shape[0]:
        # coordinates split: numpy reductions over a length-2 axis are slow
        dx = np.abs(xy[..., 0, None] - static_centers[:, 0])  # (..., S)
        dy = np.abs(xy[..., 1, None] - static_centers[:, 1])
        out = np.minimum(out, np.min(np.maximum(dx, dy), axis=-1) - static_margin)
    if obstacles is not None:
        obstacles = np.asarray(obstacles, dtype=float)
        if obstacles.ndim < 2 and obstacles.size in (0, 2):  # none, or one (2,) point
            obstacles = obstacles.reshape(-1, 2)
        if obstacles.ndim < 2 or obstacles.shape[-1] != 2:
            raise ScenarioError(
                f"obstacles of shape {obstacles.shape}: expected (M, 2) or (..., M, 2) positions"
            )
        if obstacles.shape[-2]:
            dx = xy[..., 0, None] - obstacles[..., 0]  # (..., M)
            dy = xy[..., 1, None] - obstacles[..., 1]
            out = np.minimum(out, np.sqrt(np.min(dx * dx + dy * dy, axis=-1)) - moving_margin)
    return out
