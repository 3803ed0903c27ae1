"""Process-wide shim-only settings (headless override). Not part of the rps surface."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

HEADLESS_ENV = "RPS_SHIM_HEADLESS"
_headless: bool = False


def set_headless(flag: bool = True) -> None:
    """Force ``show_figure=False`` and ``sim_in_real_time=False`` for Robotariums built from now.

    Also readable from the environment: ``RPS_SHIM_HEADLESS=1`` (inherited by subprocesses).
    """
    global _headless
    if not isinstance(flag, bool):
        raise TypeError(f"set_headless: flag must be a bool, got {type(flag).__name__}")
    _headless = flag


def is_headless() -> bool:
    """True if ``set_headless(True)`` was called or ``RPS_SHIM_HEADLESS`` is 1/true/yes/on."""
    env = os.environ.get(HEADLESS_ENV, "").strip().lower()
    return _headless or env in ("1", "true", "yes", "on")


@contextlib.contextmanager
def headless(flag: bool = True) -> Iterator[None]:
    """``set_headless(flag)`` for the duration of a ``with`` block, then the previous setting.

    For code that runs trials inside a longer-lived process (a campaign worker, a test session),
    where a process-wide ``set_headless(True)`` would leak into whatever runs next.
    """
    global _headless
    previous = _headless
    set_headless(flag)
    try:
        yield
    finally:
        _headless = previous
