"""A small progress bar for campaigns (done, failures so far, ETA) on stderr; no dependency.

On a terminal the bar is redrawn in place (``\\r``); on a pipe or a CI log it prints one line each
time another tenth of the campaign is done, so logs stay short.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def format_duration(seconds: float) -> str:
    """``75.3`` -> ``"1m15s"``; ``"?"`` for an unknown (negative or non-finite) duration."""
    if not seconds >= 0 or seconds == float("inf"):
        return "?"
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds}s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes}m{seconds:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class ProgressBar:
    """Counts finished trials and failures and estimates the time left.

    The ETA uses only trials finished in this session (resumed trials are not timed), as
    ``elapsed / finished_now * remaining``.

    Args:
        total: Number of trials in the campaign.
        already_done: Trials finished by an earlier session (resume); shown as done.
        already_failed: Failures among ``already_done``.
        stream: Where to draw (default ``sys.stderr``); ``None`` draws nothing.
        label: Text in front of the bar.
        width: Characters of the bar itself.
        clock: Monotonic clock in seconds (injectable for tests).
    """

    def __init__(
        self,
        total: int,
        already_done: int = 0,
        already_failed: int = 0,
        stream: TextIO | None = sys.stderr,
        label: str = "trials",
        width: int = 30,
        clock=time.monotonic,
    ) -> None:
        self.total = int(total)
        self.done = int(already_done)
        self.failed = int(already_failed)
        self._resumed = int(already_done)
        self._stream = stream
        self._label = label
        self._width = width
        self._clock = clock
        self._start = clock()
        self._tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._last_decile = -1
        self._draw()

    @property
    def elapsed(self) -> float:
        """Seconds since the bar was created."""
        return self._clock() - self._start

    def eta(self) -> float:
        """Estimated seconds left; ``nan`` before the first trial of this session finishes."""
        finished_now = self.done - self._resumed
        if finished_now <= 0:
            return float("nan")
        return self.elapsed / finished_now * (self.total - self.done)

    def update(self, failed: bool = False) -> None:
        """Count one more finished trial (``failed`` if it raised or was recorded as a failure)."""
        self.done += 1
        self.failed += int(bool(failed))
        self._draw()

    def text(self) -> str:
        """The current line, e.g. ``trials [#####.....] 12/24  failures 0  3s  ETA 3s``."""
        fraction = self.done / self.total if self.total else 1.0
        filled = round(self._width * fraction)
        bar = "#" * filled + "." * (self._width - filled)
        resumed = f" ({self._resumed} resumed)" if self._resumed else ""
        return (
            f"{self._label} [{bar}] {self.done}/{self.total}{resumed}  failures {self.failed}  "
            f"{format_duration(self.elapsed)}  ETA {format_duration(self.eta())}"
        )

    def _draw(self) -> None:
        if self._stream is None:
            return
        if self._tty:
            self._stream.write("\r" + self.text())
            self._stream.flush()
            return
        decile = int(10 * self.done / self.total) if self.total else 10
        if decile != self._last_decile:
            self._last_decile = decile
            self._stream.write(self.text() + "\n")
            self._stream.flush()

    def close(self) -> None:
        """Finish the line (terminal) so later output starts on a new line."""
        if self._stream is not None and self._tty:
            self._stream.write("\n")
            self._stream.flush()
