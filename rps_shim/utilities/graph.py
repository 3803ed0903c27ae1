"""Mirror of ``rps.utilities.graph`` (rps 2.1.0): graph Laplacians and neighbour queries.

Same names, keyword names, defaults and messages as rps; the random graphs draw from the shim's
generator (``rps_shim.seed``).
"""

from __future__ import annotations

import numpy as np

from rps_shim._errors import require
from rps_shim._rng import get_rng


def completeGL(n):
    """Laplacian (n, n) of the complete graph: n I − 1 1ᵀ."""
    require(isinstance(n, int) and n > 0, "n must be a positive integer.")
    return n * np.eye(n) - np.ones((n, n))


def cycleGL(n):
    """Laplacian (n, n) of the cycle 0 – 1 – … – (n−1) – 0 (n ≥ 3)."""
    require(isinstance(n, int) and n >= 3, "n must be an integer >= 3.")
    L = 2 * np.eye(n) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
    L[0, n - 1] = -1
    L[n - 1, 0] = -1
    return L


def lineGL(n):
    """Laplacian (n, n) of the path 0 – 1 – … – (n−1) (n ≥ 2)."""
    require(isinstance(n, int) and n >= 2, "n must be an integer >= 2.")
    L = 2 * np.eye(n) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
    L[0, 0] = 1
    L[n - 1, n - 1] = 1
    return L


def _add_edges(L, candidates, e):
    count = min(e, len(candidates))
    if count > 0:
        get_rng().shuffle(candidates)
        for i, j in candidates[:count]:
            L[i, j] = -1
            L[j, i] = -1
            L[i, i] += 1
            L[j, j] += 1
    return L


def random_connectedGL(v, e):
    """Laplacian (v, v) of a random connected graph: a random tree (node i joins a uniformly
    chosen j < i) plus up to ``e`` extra edges drawn uniformly from the missing pairs."""
    require(isinstance(v, int) and v > 0, "v must be a positive integer.")
    require(isinstance(e, int) and e >= 0, "e must be a non-negative integer.")
    rng = get_rng()
    L = np.zeros((v, v))
    for i in range(1, v):
        j = int(rng.integers(0, i))
        L[i, j] = -1
        L[j, i] = -1
        L[i, i] += 1
        L[j, j] += 1
    return _add_edges(L, np.argwhere(np.triu(L == 0, 1)), e)


def randomGL(v, e):
    """Laplacian (v, v) of a random graph with min(e, v(v−1)/2) edges (maybe disconnected)."""
    require(isinstance(v, int) and v > 0, "v must be a positive integer.")
    require(isinstance(e, int) and e >= 0, "e must be a non-negative integer.")
    return _add_edges(np.zeros((v, v)), np.argwhere(np.triu(np.ones((v, v)), 1)), e)


def delta_disk_neighbors(poses, agent, delta):
    """Indices (int array) of the other agents within ``delta`` [m] (≤) of ``agent``.

    Args:
        poses: (≥2, N) positions in the first two rows.
        agent: 0-based index of the query agent.
        delta: Neighbourhood radius [m].
    """
    N = poses.shape[1]
    require(0 <= agent < N, f"agent ({agent}) must be between 0 and {N - 1}.")
    others = np.concatenate((np.arange(agent), np.arange(agent + 1, N)))
    if len(others) == 0:
        return np.array([], dtype=int)
    dists = np.linalg.norm(poses[:2, others] - poses[:2, agent : agent + 1], axis=0)
    return others[dists <= delta]


def topological_neighbors(L, agent):
    """Indices (int array) of ``agent``'s neighbours: nonzero off-diagonal entries of row
    ``agent`` of the (N, N) Laplacian ``L``."""
    N = L.shape[0]
    require(0 <= agent < N, f"agent ({agent}) must be between 0 and {N - 1}.")
    row = np.copy(L[agent, :])
    row[agent] = 0
    return np.where(row != 0)[0]
