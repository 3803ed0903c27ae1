"""Checks of a script's record path before the run (main.py, patrol.py: ``--out``).

A trial's record is written at the end, atomically through a temporary file beside it; a path
that cannot be written must be refused before the trial runs, or the run is lost.
"""

from __future__ import annotations

import os
import tempfile

__all__ = ["check_record_path"]


def check_record_path(text: str, example: str = "run.npy") -> str:
    """Return ``text`` if a record can be written there; else raise naming the problem.

    Args:
        text: The path as given on the command line.
        example: A file name shown in the messages (e.g. ``"--out run.npy"``).

    Returns:
        ``text`` unchanged.

    Raises:
        ValueError: the path is empty or a folder, lies under a file or a missing folder, or its
            folder is not writable; the message names the path and the fix.
    """
    if not text.strip():
        raise ValueError(f"{text!r} is empty: give a file name, e.g. {example}")
    folder = os.path.dirname(os.path.abspath(text))
    name = os.path.basename(text)
    if os.path.isdir(text) or name in ("", ".", ".."):  # 'x/', 'x/.': a folder, existing or not
        raise ValueError(
            f"{text} is a folder: give a file name, e.g. {os.path.join(text, 'run.npy')}"
        )
    above = folder  # the nearest existing path above the record: a file there is not a folder
    while not os.path.exists(above) and os.path.dirname(above) != above:
        above = os.path.dirname(above)
    if os.path.exists(above) and not os.path.isdir(above):
        raise ValueError(f"{text}: {above} is a file, not a folder; save the record in a folder")
    if not os.path.isdir(folder):
        raise ValueError(f"{text}: folder {folder} does not exist; create it first")
    try:  # the record is written atomically through a temporary file in that folder
        fd, probe = tempfile.mkstemp(prefix=".record-write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(
            f"{text}: cannot write in folder {folder} ({exc.strerror}); choose a writable folder"
        ) from None
    return text
