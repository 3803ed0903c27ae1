"""The exception the shim raises where rps 2.1.0 uses a bare ``assert`` (shim-internal).

rps reports bad input with ``assert cond, message``. The shim raises ``RpsAssertionError`` with
rps's exact message instead: it *is* an ``AssertionError`` (so code written against rps catches it
the same way) and also a ``ValueError``/``TypeError`` (the project rule for library errors), and it
is raised explicitly, so ``python -O`` does not silence it.
"""

from __future__ import annotations


class RpsAssertionError(AssertionError, ValueError, TypeError):
    """A failed rps 2.1.0 precondition; the message is rps's own."""


def require(condition: object, message: str) -> None:
    """Raise ``RpsAssertionError(message)`` unless ``condition`` is truthy (rps's ``assert``)."""
    if not condition:
        raise RpsAssertionError(message)
