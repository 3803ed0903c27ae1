"""Fixture: a plain module using a relative import."""

from .errors import FixError


def answer() -> int:
    """The answer (42), or FixError if the package is broken."""
    if not issubclass(FixError, ValueError):
        raise FixError("broken")
    return 42
