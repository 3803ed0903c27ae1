"""TrialRecord: everything one maze trial logs, one row per control step, and its file formats.

This docstring is THE description of the record format (docs/record.md renders it).

A trial of K steps with N robots (the ego is robot 0) records, at every step k (before
``r.step()``), the state x_k read by ``get_poses()`` and what the controller did with it:

============== ============ =======================================================================
field          shape, dtype meaning
============== ============ =======================================================================
t              (K,) f8      experiment time [s] = k * 0.033 (the Robotarium's TIME_STEP)
poses          (K, 3, N) f8 poses x, y [m], theta [rad] of all robots read by ``get_poses()``
commands       (K, 2, N) f8 velocities v [m/s], omega [rad/s] sent by ``set_velocities()``
u_nominal      (K, 2) f8    the ego's Lyapunov tracking input u_v before the CBF filter
h              (K,) f8      h^s_psi(x, t) of the active tube, Eq. (29);
                            NaN while no valid tube exists (ego holds position)
h_outgoing     (K,) f8      at a query step that replaces (or drops) the tube in force: the
                            outgoing tube's h at x_k, i.e. the state after its last held step;
                            NaN elsewhere (there ``h`` is that value already)
oa             (K,) f8      OA(x, t) of the ego, Eq. (25) [m]
path_distance  (K,) f8      P_odot of the ego's position for the current goal set [m]
filter_status  (K,) i1      ``FilterStatus`` of the ego's filter; -1 = held (no filter call)
basing         (K,) bool    the basing signal B(t) (True: goal set H, the home cells)
rho            (K,) f8      rho_psi(s, 0) of the expert queried at this step (of its turn-first
                            re-timing, if the trial re-timed it); NaN elsewhere
query          (K,) bool    whether the expert was queried at this step
rho_active     (K,) f8      rho_psi(s, 0) of the tube in force (the tube radius) [m]; NaN if none
signal_time    (K,) f8      time since the active tube's reset t_r [s]; NaN if none
reference      (K, 3) f8    expert reference s(t - t_r) of the active tube; NaN if none
compute_time   (K,) f8      wall time of this step's controller computation [s] (everything in the
                            loop except ``r.step()``; includes the expert query on query steps)
h_post         (K,) f8      h of the tube that produced this step's command at the state x_{k+1}
                            that command reached (tube time + dt): every post-step state judged
                            under its own tube, also the last one before a query replaces it;
                            NaN where the ego held without a tube
oa_post        (K,) f8      OA at x_{k+1} with the obstacles' positions then [m]
held_status    (K,) i1      ``held_step``: the ``HeldStepStatus`` of the step (0 OK, 1 PROJECTED,
                            2 EMPTY); -1 elsewhere
candidate      (K,) i1      ``trackable_switch``, at query steps: the ``TubeCandidate`` installed
                            (1 new, 2 re-timed, 4 held, 0 none); -1 elsewhere
min_radius     (K,) f8      ``trackable_switch``, at query steps: rho_min of the installed
                            candidate (docs/guarantee.md §2.4) [m]; NaN elsewhere
fallback       (K,) bool    ``trackable_switch``: the step sent the proof's turn-then-track command
============== ============ =======================================================================

plus ``metadata``: a JSON-serializable dict: ``params`` (TrialParameters.to_dict), ``env_seed``,
``environment`` (cells), ``goal_reached``, ``goal_time``, ``goal_times``, ``basing_time``,
``steps`` K, ``time_step``, ``counts`` (queries, infeasible_queries, negative_rho, kept_tube,
hold_queries, turn_first, keep_course, sampled_data, sampled_data_infeasible, and the guarantee
stage's held_step_ok / _projected / _empty, candidate_new / _retimed / _held / _none,
policy_fallback, obstacle_steps_cut; with ``reachable_hold`` on also reachable_hold /
_none (hold queries given the reachable hold or not), untrackable_tube / untrackable_replaced
(new tubes failing the lag check, and those replaced by the reachable hold)),
``final_state`` (the state after the last step, or the state at which the final goal was
reached: ``t`` [s], ``pose`` (3,) of the ego, ``h`` of the tube in force then (null if none),
``oa``, ``path_distance``), ``robotarium`` (collisions, boundary, actuator counts; -1 unknown),
``iterations``, ``rps`` ("rps" or "rps_shim") and ``wall_time`` [s].

Every post-step state is judged by ``h_post`` (under the tube that commanded the step into it),
and also by the ``h`` rows, the non-NaN ``h_outgoing`` rows and ``final_state["h"]``
(:meth:`TrialRecord.post_step_h`, all of them); likewise for OA with ``oa_post``. Records written
before ``h_post`` ... ``fallback`` existed load with those fields empty (NaN, -1, False).

File formats (both written atomically: a temporary file in the same directory, then
``os.replace``, so a crash never leaves a half-written record; neither needs pickle):

* ``save_npy``: ONE structured array of shape (K,), one row per step, with the fields above plus
  ``metadata_json`` (bytes, ``S<w>``): the UTF-8 JSON metadata cut into consecutive w-byte chunks,
  one per row; ``json.loads(b"".join(a["metadata_json"]))`` gives it back. This is the file main.py
  leaves in the Robotarium's working directory (.npy is an accepted data file type there).
* ``save_npz``: an uncompressed .npz with one array per field and a 0-d unicode array ``metadata``
  holding the JSON (the campaign format).

``TrialRecord.load(path)`` reads both.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError

#: Per-step fields: name -> (trailing shape with "N" for the robot count, dtype).
STEP_FIELDS: dict[str, tuple[tuple[int | str, ...], str]] = {
    "t": ((), "f8"),
    "poses": ((3, "N"), "f8"),
    "commands": ((2, "N"), "f8"),
    "u_nominal": ((2,), "f8"),
    "h": ((), "f8"),
    "h_outgoing": ((), "f8"),
    "oa": ((), "f8"),
    "path_distance": ((), "f8"),
    "filter_status": ((), "i1"),
    "basing": ((), "?"),
    "rho": ((), "f8"),
    "query": ((), "?"),
    "rho_active": ((), "f8"),
    "signal_time": ((), "f8"),
    "reference": ((3,), "f8"),
    "compute_time": ((), "f8"),
    "h_post": ((), "f8"),
    "oa_post": ((), "f8"),
    "held_status": ((), "i1"),
    "candidate": ((), "i1"),
    "min_radius": ((), "f8"),
    "fallback": ((), "?"),
}

#: Fields a record written before the guarantee stage lacks; they load empty.
LATER_FIELDS = ("h_post", "oa_post", "held_status", "candidate", "min_radius", "fallback")

#: ``filter_status`` value of a step where the ego held position without calling the filter.
HELD = -1

_METADATA_CHUNK = 64  # [bytes] minimum width of the metadata_json field of save_npy


def _shape(name: str, n_robots: int) -> tuple[int, ...]:
    return tuple(n_robots if d == "N" else int(d) for d in STEP_FIELDS[name][0])


@dataclass
class TrialRecord:
    """The per-step log of one maze trial (see the module docstring for every field).

    Use ``TrialRecord.empty(capacity, n_robots)`` to preallocate, fill row k in the loop, then
    ``truncate(k)``. Arrays are plain numpy arrays; ``metadata`` is a JSON-serializable dict.
    """

    t: np.ndarray
    poses: np.ndarray
    commands: np.ndarray
    u_nominal: np.ndarray
    h: np.ndarray
    h_outgoing: np.ndarray
    oa: np.ndarray
    path_distance: np.ndarray
    filter_status: np.ndarray
    basing: np.ndarray
    rho: np.ndarray
    query: np.ndarray
    rho_active: np.ndarray
    signal_time: np.ndarray
    reference: np.ndarray
    compute_time: np.ndarray
    h_post: np.ndarray
    oa_post: np.ndarray
    held_status: np.ndarray
    candidate: np.ndarray
    min_radius: np.ndarray
    fallback: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Validate shapes and dtypes: every field has the same length K and N robots."""
        if self.poses.ndim != 3 or self.poses.shape[1] != 3:
            raise ScenarioError(
                f"TrialRecord.poses must have shape (K, 3, N), got {self.poses.shape}; "
                "build records with TrialRecord.empty(capacity, n_robots)"
            )
        k, n = self.poses.shape[0], self.poses.shape[2]
        for name, (_, dtype) in STEP_FIELDS.items():
            value = np.asarray(getattr(self, name))
            want = (k, *_shape(name, n))
            if value.shape != want:
                raise ScenarioError(
                    f"TrialRecord.{name} must have shape {want} (K={k}, N={n}), got {value.shape}"
                )
            if value.dtype != np.dtype(dtype):
                value = value.astype(dtype)
            setattr(self, name, value)
        if not isinstance(self.metadata, dict):
            raise ScenarioError(
                f"TrialRecord.metadata must be a dict, got {type(self.metadata).__name__}"
            )

    # ------------------------------------------------------------------ construction
    @classmethod
    def empty(cls, capacity: int, n_robots: int) -> TrialRecord:
        """A record with room for ``capacity`` steps: floats NaN, flags False, status HELD.

        Args:
            capacity: number of rows K to allocate (>= 0).
            n_robots: number of robots N (>= 1).
        """
        if capacity < 0 or n_robots < 1:
            raise ScenarioError(
                f"TrialRecord.empty needs capacity >= 0 and n_robots >= 1, "
                f"got capacity={capacity}, n_robots={n_robots}"
            )
        return cls(**{name: _empty_field(name, capacity, n_robots) for name in STEP_FIELDS})

    def truncate(self, k: int) -> TrialRecord:
        """Keep the first ``k`` rows (in place; returns self)."""
        for name in STEP_FIELDS:
            setattr(self, name, getattr(self, name)[:k].copy())
        return self

    # ------------------------------------------------------------------ accessors
    def __len__(self) -> int:
        """Number of steps K."""
        return int(self.t.shape[0])

    @property
    def n_robots(self) -> int:
        """Number of robots N (the ego is robot 0)."""
        return int(self.poses.shape[2])

    @property
    def ego(self) -> np.ndarray:
        """(K, 3) poses of the ego robot (robot 0)."""
        return self.poses[:, :, 0]

    def post_step_h(self) -> np.ndarray:
        """h at every recorded state: each row's ``h``, the outgoing tubes' ``h_outgoing``,
        ``metadata["final_state"]["h"]`` if the metadata has a final state (NaN where the
        ego held without a tube: no h to judge), and every finite ``h_post``."""
        final = self.metadata.get("final_state")
        tail = [] if final is None else [math.nan if final["h"] is None else float(final["h"])]
        outgoing = self.h_outgoing[np.isfinite(self.h_outgoing)]
        return np.concatenate([self.h, outgoing, tail, self.h_post[np.isfinite(self.h_post)]])

    def post_step_oa(self) -> np.ndarray:
        """OA at every recorded state: each row's ``oa``, the final state's, if any, and every
        finite ``oa_post``."""
        final = self.metadata.get("final_state")
        tail = [] if final is None else [float(final["oa"])]
        return np.concatenate([self.oa, tail, self.oa_post[np.isfinite(self.oa_post)]])

    def step_dtype(self) -> np.dtype:
        """The structured dtype of one row of ``save_npy`` (without ``metadata_json``)."""
        n = self.n_robots
        return np.dtype([(name, dt, _shape(name, n)) for name, (_, dt) in STEP_FIELDS.items()])

    def to_structured(self) -> np.ndarray:
        """(K,) structured array with one row per step and the metadata JSON chunked over rows."""
        k = len(self)
        if k == 0:
            raise ScenarioError("cannot save an empty TrialRecord (K = 0 steps) as a .npy")
        blob = json.dumps(self.metadata, sort_keys=True, allow_nan=True).encode("utf-8")
        width = max(_METADATA_CHUNK, -(-len(blob) // k))
        dtype = np.dtype([*self.step_dtype().descr, ("metadata_json", f"S{width}")])
        out = np.zeros(k, dtype=dtype)
        for name in STEP_FIELDS:
            out[name] = getattr(self, name)
        chunks = [blob[i * width : (i + 1) * width] for i in range(k)]
        out["metadata_json"] = np.array(chunks, dtype=f"S{width}")
        return out

    # ------------------------------------------------------------------ files
    def save_npy(self, path: str | os.PathLike[str]) -> Path:
        """Write the record as one structured (K,) .npy (see the module docstring); atomic.

        Returns:
            The path written.
        """
        arr = self.to_structured()
        return _atomic_write(path, lambda fh: np.save(fh, arr, allow_pickle=False))

    def save_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the record as an .npz (one array per field + ``metadata`` JSON); atomic."""
        arrays = {name: getattr(self, name) for name in STEP_FIELDS}
        arrays["metadata"] = np.array(json.dumps(self.metadata, sort_keys=True, allow_nan=True))
        return _atomic_write(path, lambda fh: np.savez(fh, **arrays))

    @classmethod
    def from_structured(cls, arr: np.ndarray) -> TrialRecord:
        """Inverse of ``to_structured``."""
        names = arr.dtype.names or ()
        missing = [name for name in STEP_FIELDS if name not in names and name not in LATER_FIELDS]
        if missing or "metadata_json" not in names:
            raise ScenarioError(
                f"not a TrialRecord .npy: fields {[*missing, 'metadata_json']} missing "
                f"from {list(names)}"
            )
        blob = b"".join(arr["metadata_json"].tolist())
        metadata = json.loads(blob.decode("utf-8")) if blob else {}
        return cls(**_with_later_fields({n: np.array(arr[n]) for n in names}), metadata=metadata)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> TrialRecord:
        """Read a record written by ``save_npy`` (.npy) or ``save_npz`` (.npz), by file content."""
        path = Path(path)
        with open(path, "rb") as fh:
            magic = fh.read(6)
        if magic == b"\x93NUMPY":
            return cls.from_structured(np.load(path, allow_pickle=False))
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            missing = [n for n in STEP_FIELDS if n not in names and n not in LATER_FIELDS]
            if missing or "metadata" not in names:
                raise ScenarioError(
                    f"{path}: not a TrialRecord .npz, arrays {[*missing, 'metadata']} missing; "
                    "write records with TrialRecord.save_npz"
                )
            metadata = json.loads(str(data["metadata"][()]))
            arrays = _with_later_fields({n: data[n] for n in STEP_FIELDS if n in names})
            return cls(**arrays, metadata=metadata)


def _empty_field(name: str, capacity: int, n_robots: int) -> np.ndarray:
    """A field of ``capacity`` rows: floats NaN, flags False, statuses -1 (HELD)."""
    shape = (capacity, *_shape(name, n_robots))
    dtype = STEP_FIELDS[name][1]
    if dtype == "f8":
        return np.full(shape, np.nan)
    if dtype == "i1":
        return np.full(shape, HELD, dtype=np.int8)
    return np.zeros(shape, dtype=dtype)


def _with_later_fields(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The step fields of a loaded record, the missing :data:`LATER_FIELDS` filled empty."""
    out = {name: arrays[name] for name in STEP_FIELDS if name in arrays}
    k, n = out["poses"].shape[0], out["poses"].shape[2]
    for name in LATER_FIELDS:
        if name not in out:
            out[name] = _empty_field(name, k, n)
    return out


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: str | os.PathLike[str], write: Any) -> Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then rename it onto ``path``."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
