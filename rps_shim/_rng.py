"""The shim's random number generators (shim-only; not part of the rps surface).

rps 2.1.0 draws from the process-global ``random`` and ``np.random`` streams (charger poses,
``generate_random_poses``, the initialization deadlock breaker, the random graphs, sensor noise).
The shim draws every one of those numbers from an ``np.random.Generator`` instead, so a user's own
``np.random`` stream is never disturbed and a seed makes a whole run bit-for-bit repeatable:

* ``seed(n)`` replaces the process-wide generator with ``np.random.default_rng(n)``;
* ``with rng_scope(n):`` gives the *current thread only* a fresh ``np.random.default_rng(n)``
  for the block (other threads keep theirs), so concurrent trials in one process never share a
  stream;
* ``get_rng()`` is the current thread's scoped generator if there is one, else the process-wide
  one. A ``Robotarium`` captures ``get_rng()`` when it is built and draws all its own randomness
  (charger poses, initial poses, initialization waypoints, sensor noise) from that captured
  generator for the rest of its life, whatever ``seed``/``rng_scope`` happen afterwards.
* ``seed_like_rps(n)`` replaces it with ``RpsStreams(n)``: the two streams rps itself draws from
  after ``np.random.seed(n)`` and ``random.seed(n)``, consumed in rps's order (charger poses,
  random poses, distance-sensor readings, encoder and IMU noise every step), so a script that
  skips the initialization phase sees rps's very numbers at the same seed.
"""

from __future__ import annotations

import contextlib
import random
import threading
from collections.abc import Iterator

import numpy as np

_GENERATOR: np.random.Generator = np.random.default_rng()
_SCOPED = threading.local()  # .stack: the current thread's rng_scope generators, innermost last


def _checked(n: object, where: str) -> int | None:
    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0):
        raise ValueError(f"rps_shim.{where}: seed must be a non-negative int or None, got {n!r}")
    return None if n is None else int(n)


class RpsStreams(np.random.RandomState):
    """rps 2.1.0's random streams as one object: ``np.random``'s legacy MT19937 (this
    ``RandomState``, as after ``np.random.seed(n)``) and stdlib ``random`` (``.stdlib``, as after
    ``random.seed(n)``; rps samples the charger poses from it).

    A Robotarium that captures one draws in rps's order instead of the shim's batched order
    (readings one by one, robot by robot; encoder, accelerometer, gyro, magnetometer and
    orientation noise every step), so where the two simulators compute the same thing they
    draw the same numbers. It is also a generator the shim's functions accept (``integers``).
    """

    def __init__(self, n: int):
        super().__init__(n)
        self._n = n
        self.stdlib = random.Random(n)

    @property
    def bit_generator(self) -> np.random.BitGenerator:
        """What ``np.random.default_rng(n).bit_generator`` is (for code that spawns child
        generators from the current one, e.g. the hardware-like mode)."""
        return np.random.default_rng(self._n).bit_generator

    def integers(self, low, high=None, size=None):
        """``Generator.integers``'s signature on ``randint`` (half-open, as both are)."""
        return self.randint(low, high, size)


def seed(n: int | None) -> np.random.Generator:
    """Re-seed the process-wide generator with ``np.random.default_rng(n)`` and return it.

    Inside an ``rng_scope`` block of the calling thread, the scope's generator is replaced
    instead (so a trial that seeds itself stays in its own thread's stream).

    Args:
        n: Any seed ``np.random.default_rng`` accepts (a non-negative int); ``None`` draws fresh
            entropy from the OS (the unseeded default).

    Returns:
        The new generator (also what ``get_rng()`` returns from now on in this scope).
    """
    return _replace_current(np.random.default_rng(_checked(n, "seed")))


def _replace_current(generator):
    """Make ``generator`` the current thread's scope generator, or the process-wide one outside
    any ``rng_scope``; returns it."""
    global _GENERATOR
    stack = getattr(_SCOPED, "stack", None)
    if stack:
        stack[-1] = generator
    else:
        _GENERATOR = generator
    return generator


def seed_like_rps(n: int) -> RpsStreams:
    """Replace the process-wide generator (or, inside an ``rng_scope``, the scope's) with
    ``RpsStreams(n)``: what rps draws after ``np.random.seed(n)``; ``random.seed(n)``.

    Args:
        n: A non-negative int seed.

    Returns:
        The new streams (also what ``get_rng()`` returns from now on in this scope).
    """
    n = _checked(n, "seed_like_rps")
    if n is None:
        raise ValueError("rps_shim.seed_like_rps: seed must be a non-negative int, got None")
    return _replace_current(RpsStreams(n))


@contextlib.contextmanager
def rng_scope(n: int | None) -> Iterator[np.random.Generator]:
    """In the current thread only, ``get_rng()`` is a fresh ``np.random.default_rng(n)`` for the
    ``with`` block; afterwards the previous generator again. Scopes nest.

    Args:
        n: Seed as for ``seed``.

    Yields:
        The block's generator.
    """
    with using(np.random.default_rng(_checked(n, "rng_scope"))) as generator:
        yield generator


@contextlib.contextmanager
def using(generator: np.random.Generator) -> Iterator[np.random.Generator]:
    """``get_rng()`` is ``generator`` in the current thread for the block (shim-internal: how a
    Robotarium routes the shim functions it calls to its own captured generator)."""
    stack = getattr(_SCOPED, "stack", None)
    if stack is None:
        stack = _SCOPED.stack = []
    stack.append(generator)
    depth = len(stack)
    try:
        yield generator
    finally:
        del stack[depth - 1 :]


def get_rng() -> np.random.Generator:
    """The current thread's ``rng_scope`` generator, else the process-wide one (look it up at each
    use: ``seed`` and ``rng_scope`` replace it)."""
    stack = getattr(_SCOPED, "stack", None)
    return stack[-1] if stack else _GENERATOR
