"""Hand-coded case split of Eq. (28), used ONLY by the tests.

    Φ(s, 0, ⊙) = min( P_⊙(Π x0) - P_⊙(Π s(10)),  min_{t' in [0, 10]} OA(Π s(t'), 0) )
    rho_psi(s, 0) = Φ(s, 0, H) if B(0) else Φ(s, 0, G)

Written straight from the paper with plain loops, independent of the formula tree.
"""

from __future__ import annotations

import math

import numpy as np

from stl_cbf.maze.path_distance import path_distances


def oa_point(p, static_centers, obstacles) -> float:
    """Eq. (25) at one point, with Python loops."""
    best = math.inf
    for o in static_centers:
        best = min(best, max(abs(p[0] - o[0]), abs(p[1] - o[1])) - 0.2)
    for o in obstacles:
        best = min(best, math.hypot(p[0] - o[0], p[1] - o[1]) - 0.18)
    return best


def case_split_robustness(env, values, dt, x0, obstacles, basing, horizon=10.0) -> float:
    """rho_psi(s, 0) by the case split of Eq. (28)."""
    pd_g, pd_h = path_distances(
        x0, (env.goal_cells, env.home_cells), obstacles=obstacles, blocked_static=env.static_blocked
    )
    pd = pd_h if basing else pd_g
    k_end = round(horizon / dt)
    end = values[k_end]
    progress = pd.p0 - math.hypot(end[0] - pd.center[0], end[1] - pd.center[1])
    oa = oa_window(values[: k_end + 1], env.static_centers, obstacles)
    return min(progress, oa)


def oa_window(values, static_centers, obstacles) -> float:
    """min over samples of Eq. (25), with np.linalg.norm (inf- and 2-norms)."""
    xy = np.asarray(values, dtype=float)[:, None, :2]
    best = math.inf
    if len(static_centers):
        best = float(np.min(np.linalg.norm(xy - static_centers, ord=np.inf, axis=-1)) - 0.2)
    if len(obstacles):
        best = min(best, float(np.min(np.linalg.norm(xy - obstacles, axis=-1)) - 0.18))
    return best
