"""The shim's own random number generator (shim-only; not part of the rps surface).

rps 2.1.0 draws from the process-global ``random`` and ``np.random`` streams (charger poses,
``generate_random_poses``, the initialization deadlock breaker, the random graphs, sensor noise).
The shim draws every one of those numbers from a single ``np.random.Generator`` held here instead,
so a user's own ``np.random`` stream is never disturbed and ``rps_shim.seed(n)`` makes a whole run
bit-for-bit repeatable.
"""

from __future__ import annotations

import numpy as np

_GENERATOR: np.random.Generator = np.random.default_rng()


def seed(n: int | None) -> np.random.Generator:
    """Re-seed the shim's generator with ``np.random.default_rng(n)`` and return it.

    Args:
        n: Any seed ``np.random.default_rng`` accepts (a non-negative int); ``None`` draws fresh
            entropy from the OS (the unseeded default).

    Returns:
        The new generator (also what ``get_rng()`` returns from now on).
    """
    global _GENERATOR
    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0):
        raise ValueError(f"rps_shim.seed: seed must be a non-negative int or None, got {n!r}")
    _GENERATOR = np.random.default_rng(None if n is None else int(n))
    return _GENERATOR


def get_rng() -> np.random.Generator:
    """The generator all shim randomness uses (look it up at each use: seed() replaces it)."""
    return _GENERATOR
