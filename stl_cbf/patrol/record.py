"""PatrolRecord: what one patrol trial logs, one row per control step, and its verdicts.

A trial of K steps with N robots records, at every step k (before ``r.step()``):

============== ============ =======================================================================
field          shape, dtype meaning
============== ============ =======================================================================
t              (K,) f8      time [s] = k * 0.033
poses          (K, 3, N) f8 poses x, y [m], theta [rad] read by ``get_poses()``
commands       (K, 2, N) f8 [v; omega] sent by ``set_velocities()``
u_nominal      (K, 2, N) f8 each robot's tracking command before its QP
h              (K, N) f8    h_i(x_k, t_k) of the tube in force when x_k was reached (row 0: the
                            new tube at the start)
h_outgoing     (K, N) f8    at a re-plan: the replaced tube's h at x_k; NaN elsewhere
status         (K, N) i1    ``FilterStatus`` value of each robot's QP
replan         (K, N) bool  robot i's demonstration was re-planned at step k
reference      (K, 3, N) f8 s_i(t_k) of the tube in force after step k's re-plans (the centre)
rho            (K, N) f8    rho_i(s_i, 0) of that tube (its radius) [m]
min_distance   (K,) f8      smallest distance between two robot centres [m] (NaN if N = 1)
compute_time   (K,) f8      wall time of the controller at this step [s]
============== ============ =======================================================================

``metadata`` (JSON): ``params``, ``instance`` (its TOML form), ``attempt``, ``specs`` (texts),
``rho_demonstrations`` (per robot, rho(s, 0) of each of its demonstrations), ``step0_plan``
(``closest_pair``: the smallest distance [m] between two demonstrations of the step-0 plan at
one sample, null for one robot; ``led_in``: whether that plan is the
led-in plan of ``plan_requested_starts``), ``replans``,
``replans_failed``, ``executed_rho`` (per robot, rho of the executed trajectory: the K poses and
the final pose), ``final_pose``, ``final_h``, ``robotarium`` (collisions, boundary, actuator),
``iterations``, ``rps``, ``wall_time``. Saved, atomically, either as one .npy (``save_npy``,
patrol.py's record: a 0-d structured array with one field per row above, of shape (K, ...), and
``metadata_json``, the metadata as UTF-8 bytes; ``.npy`` is an output type the Robotarium
returns) or as an uncompressed .npz (``save_npz``, the campaign's: one array per field, the
metadata as a 0-d string). ``load`` reads both.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from stl_cbf import ScenarioError

FIELDS = (
    "t", "poses", "commands", "u_nominal", "h", "h_outgoing", "status", "replan", "reference",
    "rho", "min_distance", "compute_time",
)  # fmt: skip


@dataclasses.dataclass
class PatrolRecord:
    """The per-step log of one patrol trial (module docstring)."""

    t: np.ndarray
    poses: np.ndarray
    commands: np.ndarray
    u_nominal: np.ndarray
    h: np.ndarray
    h_outgoing: np.ndarray
    status: np.ndarray
    replan: np.ndarray
    reference: np.ndarray
    rho: np.ndarray
    min_distance: np.ndarray
    compute_time: np.ndarray
    metadata: dict[str, Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def empty(cls, steps: int, n_robots: int) -> PatrolRecord:
        """A record of ``steps`` rows for ``n_robots`` robots (NaN / zero filled)."""
        K, N = steps, n_robots
        return cls(
            t=np.full(K, np.nan),
            poses=np.full((K, 3, N), np.nan),
            commands=np.zeros((K, 2, N)),
            u_nominal=np.zeros((K, 2, N)),
            h=np.full((K, N), np.nan),
            h_outgoing=np.full((K, N), np.nan),
            status=np.zeros((K, N), dtype=np.int8),
            replan=np.zeros((K, N), dtype=bool),
            reference=np.full((K, 3, N), np.nan),
            rho=np.full((K, N), np.nan),
            min_distance=np.full(K, np.nan),
            compute_time=np.zeros(K),
        )

    def __len__(self) -> int:
        return len(self.t)

    @property
    def n_robots(self) -> int:
        """N."""
        return self.poses.shape[2]

    def post_step_h(self) -> np.ndarray:
        """h of every post-step state: rows 1..K-1, the re-planned rows' outgoing h, the final h."""
        rows = [self.h[1:].ravel(), self.h_outgoing[np.isfinite(self.h_outgoing)]]
        rows.append(np.asarray(self.metadata.get("final_h", []), dtype=float))
        return np.concatenate(rows)

    def verdicts(self) -> dict[str, Any]:
        """The trial's criteria: spec satisfied, h >= 0, no Robotarium event, and the margins."""
        h = self.post_step_h()
        rho = np.asarray(self.metadata.get("executed_rho", [np.nan]), dtype=float)
        counts = self.metadata.get("robotarium", {})
        events = [int(counts.get(k, -1)) for k in ("collisions", "boundary", "actuator")]
        gaps = self.min_distance[np.isfinite(self.min_distance)]
        return {
            "spec_ok": bool(rho.size and np.all(rho >= 0.0)),
            "h_ok": bool(h.size and np.all(h >= 0.0)),
            "no_events": all(n == 0 for n in events),
            "min_rho": float(np.min(rho)) if rho.size else math.nan,
            "min_h": float(np.min(h)) if h.size else math.nan,
            "min_distance": float(np.min(gaps)) if gaps.size else math.nan,
            "collisions": events[0],
            "boundary": events[1],
            "actuator": events[2],
            "replans": int(self.metadata.get("replans", 0)),
        }

    def save_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the record to ``path`` (.npz) atomically; returns the path."""
        arrays = {name: getattr(self, name) for name in FIELDS}
        arrays["metadata"] = np.array(json.dumps(self.metadata))
        return _atomic_write(Path(path), lambda handle: np.savez(handle, **arrays))

    def to_structured(self) -> np.ndarray:
        """The record as one 0-d structured array (module docstring), for ``save_npy``."""
        blob = json.dumps(self.metadata).encode("utf-8")
        columns = [np.asarray(getattr(self, name)) for name in FIELDS]
        dtype = [(name, c.dtype, c.shape) for name, c in zip(FIELDS, columns, strict=True)]
        out = np.zeros((), dtype=[*dtype, ("metadata_json", f"S{max(1, len(blob))}")])
        for name, c in zip(FIELDS, columns, strict=True):
            out[name] = c
        out["metadata_json"] = blob
        return out

    def save_npy(self, path: str | os.PathLike[str]) -> Path:
        """Write the record to ``path`` (.npy, :meth:`to_structured`) atomically; returns it."""
        arr = self.to_structured()
        return _atomic_write(Path(path), lambda h: np.save(h, arr, allow_pickle=False))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PatrolRecord:
        """Read a record written by :meth:`save_npz` or :meth:`save_npy`.

        Raises:
            ScenarioError: If the file is not a patrol record (a field is missing).
        """
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.ndarray):  # save_npy
            names = loaded.dtype.names or ()
            missing = [name for name in (*FIELDS, "metadata_json") if name not in names]
            if missing or loaded.shape != ():
                raise ScenarioError(f"{path}: not a patrol record (missing {missing})")
            arrays = {name: np.array(loaded[name]) for name in FIELDS}
            metadata = json.loads(bytes(loaded["metadata_json"]).decode("utf-8"))
            return cls(**arrays, metadata=metadata)
        with loaded as data:
            missing = [name for name in (*FIELDS, "metadata") if name not in data.files]
            if missing:
                raise ScenarioError(f"{path}: not a patrol record (missing {missing})")
            arrays = {name: np.array(data[name]) for name in FIELDS}
            metadata = json.loads(str(data["metadata"]))
        return cls(**arrays, metadata=metadata)


def _atomic_write(path: Path, write: Any) -> Path:
    """``write(handle)`` into a temporary file beside ``path``, then rename it onto ``path``."""
    fd, tmp = tempfile.mkstemp(prefix=".patrol_", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        mask = os.umask(0)  # read the umask (os.umask sets it; put it straight back)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
