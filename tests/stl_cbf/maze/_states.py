"""Query states drawn as a trial sees them; shared by tests/stl_cbf/maze/test_expert.py and
benchmarks/expert_query.py (the benchmark times the states the test checks)."""

from __future__ import annotations

import numpy as np

from stl_cbf.maze.grid import CELL_CENTERS, NEIGHBOR_INDICES
from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance


def draw_state(env, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A state as a trial sees it at a query.

    Obstacles on the centre lines between adjacent free cells (where their BFS paths run); the ego
    anywhere in a free cell with OA(x0) >= 0 and >= 0.2 m from every obstacle (rule 4).

    Returns:
        ``(x0 (3,) pose [m, m, rad], obstacles (4, 2) positions [m])``.
    """
    free = np.flatnonzero(~env.static_blocked)
    obs = []
    for _ in range(4):
        a = rng.choice(free)
        nb = [j for j in NEIGHBOR_INDICES[a] if not env.static_blocked[j]]
        b = rng.choice(nb) if nb else a
        obs.append(CELL_CENTERS[a] + rng.uniform(0, 0.5) * (CELL_CENTERS[b] - CELL_CENTERS[a]))
    obs = np.array(obs)
    while True:
        x = CELL_CENTERS[rng.choice(free)] + rng.uniform(-0.2, 0.2, 2)
        far = np.min(np.hypot(*(obs - x).T)) >= 0.2
        if far and obstacle_avoidance(x, env.static_centers, obs) >= 0:
            return np.array([x[0], x[1], rng.uniform(-np.pi, np.pi)]), obs
