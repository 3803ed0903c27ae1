"""Content checks of the hardware records given to ``python -m experiments plot --hardware DIR``.

On the testbed, main.py saves its record with ``TrialRecord.save_npy`` into the Robotarium's
working directory, and the Robotarium returns it among the experiment's data files: ONE
structured array of shape (K,), one row per 0.033 s step, with the fields of
``stl_cbf.maze.record.STEP_FIELDS`` plus ``metadata_json`` (the record format is documented in
stl_cbf/maze/record.py and docs/record.md). Before a figure is drawn every file in DIR is checked
for what such a file holds, and the first problem of a bad file is named in one line
(:class:`HardwareRecordError`, exit status 2):

* a NumPy ``.npy`` file (magic bytes), readable without pickle, complete (not truncated);
* a 1-D structured array with at least one row and every field, each with its dtype and its
  per-row shape (``poses`` (3, N) f8 with 1 <= N <= ``MAX_ROBOTS``, ``commands`` (2, N) f8, ...);
* ``metadata_json`` that decodes to a JSON object;
* ``t`` finite, >= 0 and strictly increasing; ``poses`` and ``commands`` finite (the testbed's
  tracking system and main.py never produce NaN there);
* every robot's position inside the arena [-1.6, 1.6] x [-1, 1] m widened by ``ARENA_SLACK``
  (a robot's centre may be counted "outside" by a few cm; metres off means another unit or
  another file), headings within [-pi, pi] (``get_poses()`` wraps them).

``.npz`` records (the campaign format) in DIR are read with ``TrialRecord.load`` and must load.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from experiments.config import ConfigError

#: The Robotarium's arena [x_min, x_max, y_min, y_max] (rps 2.1.0's ``ARobotarium.BOUNDARIES``).
ARENA = (-1.6, 1.6, -1.0, 1.0)
#: [m] How far outside the arena a recorded robot centre may be and still be plausible.
ARENA_SLACK = 0.25
#: Robots on the testbed: at most 20 (the Robotarium's user guide).
MAX_ROBOTS = 20
_HEADING_SLACK = 1e-9  # [rad] atan2 wraps to [-pi, pi]; allow rounding


class HardwareRecordError(ConfigError):
    """A file given with ``--hardware`` that is not a record main.py writes (exit status 2)."""


def check_hardware_file(path: Path | str) -> str | None:
    """What is wrong with one hardware record file, in one line, or None if it is sound.

    Args:
        path: A ``.npy`` file (``TrialRecord.save_npy``) or ``.npz`` file (``save_npz``).
    """
    from stl_cbf.maze.record import STEP_FIELDS, TrialRecord

    path = Path(path)
    if path.suffix == ".npz":
        try:
            TrialRecord.load(path)
        except Exception as exc:  # any reader error: not a usable record
            return f"not a readable trial record ({type(exc).__name__}: {_short(exc)})"
        return None
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic != b"\x93NUMPY":
        return "not a NumPy .npy file (no .npy header): give the .npy files main.py wrote"
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as exc:
        if "pickle" in str(exc):
            return "holds Python objects (a pickled array), not a structured record"
        return f"unreadable .npy ({_short(exc)}): truncated or not written by main.py?"
    except (EOFError, OSError) as exc:
        return f"unreadable .npy ({type(exc).__name__}: {_short(exc)}): truncated?"
    names = arr.dtype.names
    if not names:
        return (
            f"holds a plain {arr.dtype} array of shape {arr.shape}, not a structured record "
            "(fields t, poses, commands, ..., metadata_json)"
        )
    missing = [name for name in (*STEP_FIELDS, "metadata_json") if name not in names]
    if missing:
        return f"fields {missing} missing (it has {list(names)[:8]})"
    if arr.ndim != 1 or arr.shape[0] == 0:
        return f"has shape {arr.shape}; a record is (K,) with K >= 1 steps"
    n = arr.dtype["poses"].shape[-1] if arr.dtype["poses"].shape else 0
    if arr.dtype["poses"].shape != (3, n) or not 1 <= n <= MAX_ROBOTS:
        return (
            f"field 'poses' has per-step shape {arr.dtype['poses'].shape}; main.py writes "
            f"(3, N) with 1 <= N <= {MAX_ROBOTS} robots"
        )
    for name, (shape, dtype) in STEP_FIELDS.items():
        want_shape = tuple(n if d == "N" else int(d) for d in shape)
        got = arr.dtype[name]
        if got.shape != want_shape or got.base != np.dtype(dtype):
            return (
                f"field {name!r} is {got.base.str} {got.shape} per step; main.py writes "
                f"{np.dtype(dtype).str} {want_shape}"
            )
    try:
        metadata = json.loads(b"".join(arr["metadata_json"].tolist()).decode("utf-8") or "{}")
    except (UnicodeDecodeError, ValueError) as exc:
        return f"metadata_json is not UTF-8 JSON ({_short(exc)})"
    if not isinstance(metadata, dict):
        return f"metadata_json holds a {type(metadata).__name__}, not a JSON object"
    return _check_values(arr)


def _check_values(arr: np.ndarray) -> str | None:
    """Finite, increasing times; finite poses and commands inside the (widened) arena."""
    t = arr["t"]
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        return f"t has {int(bad_t.sum())} non-finite values (first: step {_first(bad_t)})"
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        bad = 0 if t[0] < 0 else int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        return f"t is not >= 0 and strictly increasing (step {bad}: t = {t[bad]!r} s)"
    for name in ("poses", "commands"):
        values = arr[name]
        bad = ~np.isfinite(values)
        if bad.any():
            step, _, robot = np.argwhere(bad)[0]
            return f"{name} has non-finite values (first: step {step}, robot {robot})"
    poses = arr["poses"]
    x_min, x_max, y_min, y_max = ARENA
    s = ARENA_SLACK
    for axis, low, high in ((0, x_min, x_max), (1, y_min, y_max)):
        out = (poses[:, axis] < low - s) | (poses[:, axis] > high + s)
        if out.any():
            step, robot = np.argwhere(out)[0]
            where = poses[step, axis, robot]
            return (
                f"robot {robot} at step {step} is at {'xy'[axis]} = {where:.3g} m, outside the "
                f"arena [{low}, {high}] m by more than {s} m (metres? this experiment?)"
            )
    heading = np.abs(poses[:, 2])
    if np.any(heading > math.pi + _HEADING_SLACK):
        step, robot = np.argwhere(heading > math.pi + _HEADING_SLACK)[0]
        return (
            f"robot {robot} at step {step} has heading {poses[step, 2, robot]:.3g}, outside "
            "[-pi, pi] rad (get_poses() wraps headings; degrees?)"
        )
    return None


def load_hardware_records(folder: Path | str) -> list:
    """Every record in ``folder`` (``*.npy`` and ``*.npz``, by file name), each checked first.

    Args:
        folder: The folder of returned records (``--hardware DIR``).

    Returns:
        The ``TrialRecord``s.

    Raises:
        HardwareRecordError: No such folder, no record in it, or a file that fails its check
            (named, with its first problem).
    """
    from stl_cbf.maze.record import TrialRecord

    folder = Path(folder)
    if not folder.is_dir():
        what = (
            f"a file, not a folder (e.g. {folder.parent})" if folder.exists() else "no such folder"
        )
        raise HardwareRecordError(
            f"--hardware {folder}: {what}; give the folder holding the returned .npy files"
        )
    paths = sorted(
        p
        for pattern in ("*.npy", "*.npz")
        for p in folder.glob(pattern)
        if not p.name.startswith(".")
    )
    if not paths:
        raise HardwareRecordError(
            f"--hardware {folder}: no .npy records in it (main.py writes maze_trial.npy on the "
            "testbed; put the returned files there)"
        )
    records = []
    for path in paths:
        problem = check_hardware_file(path)
        if problem:
            raise HardwareRecordError(f"--hardware file {path}: {problem}")
        try:
            records.append(TrialRecord.load(path))
        except Exception as exc:  # passed the checks yet does not load: still one line
            raise HardwareRecordError(
                f"--hardware file {path}: not a trial record ({type(exc).__name__}: {_short(exc)})"
            ) from exc
    return records


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _short(exc: BaseException, limit: int = 120) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
