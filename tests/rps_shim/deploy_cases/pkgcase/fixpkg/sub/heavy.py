"""Fixture: imports matplotlib (server package) at module level; relative imports upward."""

import matplotlib

from ..core import answer
from ..errors import FixError

BACKEND = matplotlib.get_backend()


def speed() -> float:
    """Forward speed [m/s] of the fixture robots."""
    return 0.05 if answer() == 42 else 0.0


def fail() -> None:
    """Raise FixError (the tests read its traceback)."""
    raise FixError("raised in fixpkg.sub.heavy")
