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
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from typing import Any


@dataclasses.dataclass(frozen=True)
class TrialTask:
    """One trial to run.

    Attributes:
        index: Trial index k in the campaign (0-based).
        env_seed: Seed of the maze environment (``TrialParameters.env_seed``).
        sim_seed: Seed of the trial's own shim generator (:func:`trial_rng`).
        overrides: ``(field, value)`` TrialParameters overrides from the config's ``[trial]``.
        timeout: Wall-clock limit of the trial [s] (:func:`deadline`); None: none.
        hardware_like: ``(parameter, value)`` pairs of the config's ``[hardware_like]``: the
            trial runs under the shim's hardware-like mode (:func:`hardware_like_mode`); None:
            no such section.
    """

    index: int
    env_seed: int
    sim_seed: int
    overrides: tuple[tuple[str, Any], ...] = ()
    timeout: float | None = None
    hardware_like: tuple[tuple[str, Any], ...] | None = None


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


#: Trials in one process take turns: the trial's stdout capture, warnings capture and the shim's
#: headless override are process-wide (and under the GIL threads would not run trials faster).
_TRIAL_LOCK = threading.Lock()


@contextlib.contextmanager
def trial_rng(sim_seed: int) -> Iterator[None]:
    """The shim's random generator of one trial: ``np.random.default_rng(sim_seed)``, its own.

    Uses ``rps_shim.rng_scope(seed)`` (the shim's per-thread generator for the block, captured
    by each Robotarium at construction), so no trial reads or advances a process-global stream.
    A shim without ``rng_scope`` has one process-global generator: it is then seeded here, which
    gives the same numbers because trials in one process take turns (``_TRIAL_LOCK``).
    Nothing in a trial draws from ``random`` or ``np.random``'s global streams (stl_cbf seeds its
    own ``np.random.default_rng`` from the env seed); tests/experiments check both.

    Args:
        sim_seed: The trial's simulator seed (``trial_seeds``), >= 0.
    """
    import rps_shim

    scope = getattr(rps_shim, "rng_scope", None)
    if scope is None:
        rps_shim.seed(int(sim_seed))
        yield
        return
    with scope(int(sim_seed)):
        yield


class TrialTimeoutError(BaseException):
    """A trial ran longer than its wall-clock limit (``[campaign] trial_timeout``).

    A BaseException (as KeyboardInterrupt): an ``except Exception`` inside the trial cannot
    swallow it.
    """


def timeout_outcome(task: TrialTask, limit: float, elapsed: float, how: str) -> TrialOutcome:
    """The failed outcome of a trial stopped at its wall-clock limit.

    Args:
        task: The trial.
        limit: Its limit [s].
        elapsed: Wall time it had run [s].
        how: What was done to it (e.g. ``"worker process 123 killed"``).
    """
    message = (
        f"trial {task.index} ran {elapsed:.0f} s, longer than its wall-clock limit of "
        f"{limit:.0f} s ([campaign] trial_timeout); {how}. Rerun it with --retry-failed, "
        "with a larger trial_timeout if it is only slow"
    )
    return TrialOutcome(
        index=task.index,
        ok=False,
        npz=None,
        error={"type": "TrialTimeoutError", "message": message, "traceback": ""},
        wall_time=elapsed,
        pid=0,
    )


#: Dask event topic on which a worker announces that a trial got its turn (see announce_start).
TRIAL_START_TOPIC = "stl-cbf-trial-start"


def announce_start(task: TrialTask) -> None:
    """On a Dask worker, tell the scheduler that this trial starts running now (an event on
    ``TRIAL_START_TOPIC`` with the task's key, the trial index and the worker's address).

    The runner's client reads these events to find trials past their ``task.timeout`` that the
    worker does not stop itself (the process stopped, one long C call) and restarts that
    worker. Outside a Dask worker this does nothing.
    """
    if "distributed" not in sys.modules:
        return
    from distributed import get_worker

    try:
        worker = get_worker()
    except ValueError:  # not in a Dask worker
        return
    key = worker.get_current_task()
    worker.log_event(
        TRIAL_START_TOPIC, {"key": str(key), "index": task.index, "worker": worker.address}
    )


def execute_trial(task: TrialTask) -> TrialOutcome:
    """Run one real trial (``stl_cbf.maze.trial.run_trial``) headless in the shim.

    Any exception the trial raises is caught and returned as a failed outcome (with its
    traceback); it is counted, never lost. A trial still running after ``task.timeout`` seconds
    (counted from when it gets its turn in this process) is stopped by :func:`deadline` and
    returned as failed (``TrialTimeoutError``).

    Args:
        task: Which trial, with its seeds and parameter overrides.

    Returns:
        The outcome, with the record's .npz bytes on success.
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    start = started = time.perf_counter()
    captured = io.StringIO()
    caught: list[warnings.WarningMessage] = []
    try:
        import rps_shim

        run = scenario_trial(task)
        # headless for this trial only: an in-process worker must not leave the override set
        with (
            _TRIAL_LOCK,
            trial_rng(task.sim_seed),
            rps_shim.headless(True),
            contextlib.redirect_stdout(captured),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always")
            started = time.perf_counter()
            announce_start(task)
            with deadline(task.timeout), hardware_like_mode(task.hardware_like) as hardware:
                record = run()
            if hardware is not None:
                record.metadata["hardware_like"] = hardware.as_dict()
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
    except TrialTimeoutError:
        elapsed = time.perf_counter() - started
        return timeout_outcome(task, task.timeout or 0.0, elapsed, "stopped in its worker")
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


@contextlib.contextmanager
def hardware_like_mode(section: tuple[tuple[str, Any], ...] | None) -> Iterator[Any]:
    """The shim's hardware-like mode for one trial (``[hardware_like]``; this thread only).

    None: nothing changes (whatever the process or environment sets applies). The per-trial
    noise then follows from the trial's ``sim_seed`` (the model's generator is a child of the
    shim generator of :func:`trial_rng`) unless the section sets ``seed``.

    Yields:
        The ``HardwareLikeParams`` in force, or None.
    """
    if section is None:
        yield None
        return
    from rps_shim import hardware_like

    with hardware_like.active(hardware_like.HardwareLikeParams.from_mapping(dict(section))) as hw:
        yield hw


def scenario_trial(task: TrialTask) -> Callable[[], Any]:
    """A callable that runs the task's trial and returns its record: the maze's ``run_trial``,
    or the patrol's (a task whose overrides say ``scenario = "patrol"``)."""
    from experiments.patrol_campaign import is_patrol_task, trial_function

    if is_patrol_task(task):
        return trial_function(task)
    from experiments.config import TrialConfig
    from stl_cbf.maze.trial import run_trial

    params = TrialConfig(task.overrides).parameters(env_seed=task.env_seed)
    bindings = robotarium_bindings()
    return lambda: run_trial(params, bindings)


def _warning_texts(caught: list[warnings.WarningMessage]) -> tuple[str, ...]:
    texts = [f"{w.category.__name__}: {w.message}" for w in caught[:20]]
    return tuple(texts)


def exit_with_parent(lifeline, parent: int | None = None) -> None:
    """Make this worker process exit when the runner that started it dies, however it dies.

    Two mechanisms: on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills this process
    when its parent dies, even while it is stopped by SIGSTOP); everywhere a daemon thread that
    blocks on ``lifeline``, a pipe whose writing end only the runner holds, and exits at EOF.

    Args:
        lifeline: The reading end (``multiprocessing.connection.Connection``) of that pipe.
        parent: The runner's process id: if it is no longer this process's parent (it died
            before the signal was armed), exit now.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG (linux/prctl.h)
    if parent is not None and os.getppid() != parent:
        os._exit(3)

    def watch() -> None:
        with contextlib.suppress(EOFError, OSError):
            while True:
                lifeline.recv_bytes()
        os._exit(3)

    threading.Thread(target=watch, name="exit-with-runner", daemon=True).start()


def pool_worker(
    conn, lifeline, function: Callable[[TrialTask], TrialOutcome], parent: int | None = None
) -> None:
    """Main loop of one local worker process: receive a task, send back its outcome, repeat.

    Exits on ``None``, at EOF of ``conn`` or when the runner dies (:func:`exit_with_parent`).

    Args:
        conn: This worker's end of its task pipe.
        lifeline: See :func:`exit_with_parent`.
        function: What runs one task (``execute_trial``).
        parent: The runner's process id (see :func:`exit_with_parent`).
    """
    exit_with_parent(lifeline, parent)
    # Ctrl-C reaches the whole process group: the runner handles it and stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("MPLBACKEND", "Agg")
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(function(task))


@contextlib.contextmanager
def deadline(seconds: float | None) -> Iterator[None]:
    """Raise :class:`TrialTimeoutError` in this thread after ``seconds`` of wall time.

    In the main thread by ``SIGALRM`` (it also interrupts ``time.sleep``); in any other thread
    (a Dask worker thread) by a timer that raises it asynchronously in this thread
    (``PyThreadState_SetAsyncExc``, CPython), which takes effect at the next Python bytecode.
    Neither reaches a trial stuck inside one C call or a stopped process: the local pool kills
    such a worker itself. ``seconds`` None: no limit.
    """
    if seconds is None:
        yield
        return
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
        with _alarm(seconds):
            yield
        return
    with _async_raise_after(seconds):
        yield


@contextlib.contextmanager
def _async_raise_after(seconds: float) -> Iterator[None]:
    import ctypes

    set_async_exc = getattr(getattr(ctypes, "pythonapi", None), "PyThreadState_SetAsyncExc", None)
    if set_async_exc is None:  # not CPython: no limit inside the worker
        yield
        return
    target = ctypes.c_ulong(threading.get_ident())
    guard = threading.Lock()
    state = {"inside": True, "fired": False}

    def ring() -> None:
        with guard:
            if state["inside"]:
                state["fired"] = True
                set_async_exc(target, ctypes.py_object(TrialTimeoutError))

    timer = threading.Timer(float(seconds), ring)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with guard:
            state["inside"] = False
            if state["fired"]:  # not delivered yet: it must not fire after the block
                set_async_exc(target, ctypes.c_void_p(0))
        timer.cancel()


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    """:func:`deadline` in the main thread: ``SIGALRM`` after ``seconds``."""

    def ring(signum, frame):
        raise TrialTimeoutError(f"wall-clock limit of {seconds:.0f} s reached")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
