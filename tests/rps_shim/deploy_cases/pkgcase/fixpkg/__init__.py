"""Fixture package: errors and core load eagerly, fixpkg.sub.heavy only when imported."""

from fixpkg.errors import FixError

from . import core

__all__ = ["FixError", "core"]
