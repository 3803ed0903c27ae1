"""Fixture: the package's exception."""


class FixError(ValueError):
    """Raised by fixpkg.sub.heavy.fail()."""
