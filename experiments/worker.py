"""What one worker does for one trial: seed, run the real trial in the shim, return the record.

This module is what a local process pool or a Dask worker imports; it keeps imports light at module
level (the trial's modules are imported on first use). A trial never writes into the campaign
directory itself: it returns its record as .npz bytes and the coordinator writes them atomically,
so a worker killed at any moment leaves nothing half-written, and Dask workers on other machines
need no shared filesystem.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import random
import tempfile
import time
import traceback
import warnings
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class TrialTask:
    """One trial to run.

    Attributes:
        index: Trial index k in the campaign (0-based).
        env_seed: Seed of the maze environment (``TrialParameters.env_seed``).
        sim_seed: Seed of the simulator's randomness (``rps_shim.seed``, ``random``, ``np.random``).
        overrides: ``(field, value)`` TrialParameters overrides from the config's ``[trial]``.
    """

    index: int
    env_seed: int
    sim_seed: int
    overrides: tuple[tuple[str, Any], ...] = ()


@dataclasses.dataclass(frozen=True)
class TrialOutcome:
    """What a worker sends back.

    Attributes:
        index: Trial index k.
        ok: True if ``run_trial`` returned a record.
        npz: The record as ``TrialRecord.save_npz`` bytes (``None`` on failure).
        error: On failure: ``{"type", "message", "traceback"}``.
        wall_time: Wall time of the whole trial in the worker [s].
        sim_time: Simulated time covered by the record [s] (0 on failure).
        steps: Number of control steps K (0 on failure).
        stdout: What the trial printed (the shim's Robotarium messages), last 4000 characters.
        warnings: Text of the warnings the trial raised (at most 20).
        pid: Process id of the worker (informational).
    """

    index: int
    ok: bool
    npz: bytes | None
    error: dict[str, str] | None
    wall_time: float
    sim_time: float = 0.0
    steps: int = 0
    stdout: str = ""
    warnings: tuple[str, ...] = ()
    pid: int = 0


def robotarium_bindings():
    """RobotariumBindings built from the shim's modules (the campaign always runs in the shim)."""
    import rps_shim.robotarium
    from rps_shim.utilities import barrier_certificates, controllers, misc, transformations
    from stl_cbf.maze.trial import RobotariumBindings

    return RobotariumBindings(
        robotarium=rps_shim.robotarium,
        barrier_certificates=barrier_certificates,
        controllers=controllers,
        transformations=transformations,
        misc=misc,
    )


def seed_everything(sim_seed: int) -> None:
    """Seed every random stream a trial may touch: the shim's generator, ``random``, ``np.random``.

    The shim draws all its randomness from ``rps_shim.seed``'s generator; the two global streams are
    seeded too so that no library default can make a trial depend on what ran before it in the same
    process (that is what makes results independent of the worker count).
    """
    import rps_shim

    rps_shim.seed(int(sim_seed))
    random.seed(int(sim_seed))
    np.random.seed(int(sim_seed) % 2**32)


def execute_trial(task: TrialTask) -> TrialOutcome:
    """Run one real trial (``stl_cbf.maze.trial.run_trial``) headless in the shim.

    Any exception the trial raises is caught and returned as a failed outcome (with its
    traceback); it is counted, never lost.

    Args:
        task: Which trial, with its seeds and parameter overrides.

    Returns:
        The outcome, with the record's .npz bytes on success.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    start = time.perf_counter()
    captured = io.StringIO()
    caught: list[warnings.WarningMessage] = []
    try:
        import rps_shim
        from experiments.config import TrialConfig
        from stl_cbf.maze.trial import run_trial

        params = TrialConfig(task.overrides).parameters(env_seed=task.env_seed)
        bindings = robotarium_bindings()
        seed_everything(task.sim_seed)
        # headless for this trial only: an in-process worker must not leave the override set
        with (
            rps_shim.headless(True),
            contextlib.redirect_stdout(captured),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always")
            record = run_trial(params, bindings)
        with tempfile.TemporaryDirectory(prefix="stl-cbf-trial-") as tmp:
            path = os.path.join(tmp, f"trial_{task.index}.npz")
            record.save_npz(path)
            with open(path, "rb") as handle:
                data = handle.read()
        dt = float(record.t[1] - record.t[0]) if len(record) > 1 else 0.0
        sim_time = float(record.t[-1] + dt) if len(record) else 0.0
        return TrialOutcome(
            index=task.index,
            ok=True,
            npz=data,
            error=None,
            wall_time=time.perf_counter() - start,
            sim_time=sim_time,
            steps=len(record),
            stdout=captured.getvalue()[-4000:],
            warnings=_warning_texts(caught),
            pid=os.getpid(),
        )
    except Exception as exc:  # a failing trial is a result, not a crash of the campaign
        return TrialOutcome(
            index=task.index,
            ok=False,
            npz=None,
            error={
                "type": type(exc).__name__,
                "message": str(exc),
                "traceback": traceback.format_exc(),
            },
            wall_time=time.perf_counter() - start,
            stdout=captured.getvalue()[-4000:],
            warnings=_warning_texts(caught),
            pid=os.getpid(),
        )


def _warning_texts(caught: list[warnings.WarningMessage]) -> tuple[str, ...]:
    texts = [f"{w.category.__name__}: {w.message}" for w in caught[:20]]
    return tuple(texts)
