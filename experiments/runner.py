"""Campaign runner: many real trials in parallel, resumable, bit-reproducible, fault-tolerant.

The campaign folder (``--out``, default ``campaigns/<name>``) is described in
:mod:`experiments.layout`. Every file is written atomically (temporary file + ``os.replace``), so
a file that exists is complete. On every run each existing trial file is checked
(:meth:`~experiments.layout.CampaignLayout.check_record`): one that is unreadable or of another
trial or experiment is named, moved to ``quarantine/`` and its trial is rerun. Trial k is seeded
from ``np.random.SeedSequence([campaign_seed, k])`` only and owns its random generator, so results
do not depend on the number of workers or their threads, on the order trials finish in, on
retries, or on interruptions.

Parallelism: ``workers == 1`` runs in this process; ``workers > 1`` starts that many worker
processes (spawn), each running one trial at a time, each exiting when this process dies; a
worker that dies is replaced and its trial rerun (a trial that kills two workers is recorded as
failed), and a trial past its wall-clock limit (``[campaign] trial_timeout``) has its worker
killed and is recorded as failed. ``--dask ADDRESS`` sends the same tasks to a Dask distributed
scheduler (any number of threads per worker); a Dask worker that does not stop a trial past its
limit is restarted and the trial recorded as failed.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import datetime as _dt
import json
import logging
import multiprocessing
import multiprocessing.connection
import os
import platform
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from experiments.config import ConfigError, ExperimentConfig
from experiments.layout import (
    TRIALS_DIR,  # noqa: F401  (re-exported: experiments.runner.TRIALS_DIR)
    BadTrialFile,
    CampaignLayout,
    Expectation,
    _differences,
    trial_name,  # noqa: F401  (re-exported: experiments.runner.trial_name)
    trial_seeds,
)
from experiments.progress import ProgressBar
from experiments.storage import (
    atomic_write_bytes,
    atomic_write_json,
    remove_stale_temporaries,
)
from experiments.worker import (
    TrialOutcome,
    TrialTask,
    execute_trial,
    pool_worker,
    timeout_outcome,
)

CAMPAIGN_FORMAT = 1
#: Attempts of one trial whose worker process dies (SIGKILL, out of memory) before it is failed.
WORKER_DEATHS_PER_TRIAL = 2
MAX_WORKERS = 1024  # local worker processes (each holds a whole trial in memory)
#: Seconds past a trial's timeout before the runner kills a worker that did not stop it itself.
KILL_GRACE = 10.0
REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ROOT = REPO_ROOT / "campaigns"
_PACKAGES = ("numpy", "scipy", "matplotlib", "cvxopt", "cvxpy", "clarabel", "dask", "distributed")


class CampaignError(RuntimeError):
    """A campaign folder that cannot be used with this config (a usage error: exit status 2)."""

    exit_status = 2


class CampaignRuntimeError(CampaignError):
    """A campaign that could not go on: lost cluster, unreachable scheduler (exit status 1).

    Every trial saved before it is intact; rerunning the same command resumes.
    """

    exit_status = 1


def package_versions() -> dict[str, Any]:
    """Python, platform and the versions of the packages a trial uses; git commit if available."""
    from importlib import metadata

    versions: dict[str, Any] = {
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "packages": {},
    }
    for name in _PACKAGES:
        try:
            versions["packages"][name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions["packages"][name] = None
    try:
        commit = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            [
                "git",
                "-C",
                str(REPO_ROOT),
                "status",
                "--porcelain",
                "--",
                "stl_cbf",
                "rps_shim",
                "experiments",
                "main.py",
            ],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        versions["git_commit"] = commit
        versions["git_dirty"] = bool(dirty)
    except (OSError, subprocess.SubprocessError):
        versions["git_commit"] = None
        versions["git_dirty"] = None
    return versions


@dataclasses.dataclass
class Campaign:
    """A campaign folder bound to a config.

    Attributes:
        config: The validated config.
        path: The campaign folder.
    """

    config: ExperimentConfig
    path: Path

    @property
    def layout(self) -> CampaignLayout:
        """The folder's paths and file checks."""
        return CampaignLayout(self.path)

    @property
    def trials_dir(self) -> Path:
        """``<path>/trials``."""
        return self.layout.trials_dir

    def record_path(self, index: int) -> Path:
        """Path of trial ``index``'s record (``trials/trial_00007.npz``)."""
        return self.layout.record_path(index)

    def failure_path(self, index: int) -> Path:
        """Path of trial ``index``'s failure report (``trials/trial_00007.failed.json``)."""
        return self.layout.failure_path(index)

    def expectation(self) -> Expectation:
        """What every record of this campaign must hold (seed, resolved [trial])."""
        return Expectation.from_results_key(self.config.results_key())

    def tasks(self) -> list[TrialTask]:
        """Every trial of the config, with its seeds and wall-clock limit."""
        seed = self.config.campaign.seed
        overrides = self.config.trial.overrides
        timeout = self.config.campaign.timeout_for(self.config.trial)
        return [
            TrialTask(
                k,
                *trial_seeds(seed, k),
                overrides=overrides,
                timeout=timeout,
                hardware_like=self.config.hardware_like,
            )
            for k in range(self.config.campaign.trials)
        ]

    def status(self, index: int) -> str:
        """``"done"``, ``"failed"`` or ``"todo"`` for trial ``index`` (from the files alone)."""
        return self.layout.status(index)

    def prepare(self, stream=None) -> list[tuple[BadTrialFile, Path]]:
        """Create the folder or check that an existing one holds this experiment; check its files.

        Writes ``campaign.json`` (first time only), ``config.json``, ``versions.json`` and
        ``seeds.json``, removes temporary files a killed session left behind, and moves every
        trial file that fails its check to ``quarantine/`` (so its trial is rerun).

        Args:
            stream: Where each quarantined file is named (default ``sys.stderr``).

        Returns:
            ``(bad file, where it was moved)`` for each quarantined file.

        Raises:
            CampaignError: If the folder holds a campaign with another seed or other trial
                parameters (by its ``campaign.json`` or, without one, by its records): its
                results would mix two experiments.
        """
        layout = self.layout
        key = self.config.results_key()
        expect = self.expectation()
        marker = layout.campaign_file
        existing: dict[str, Any] = {}
        if marker.exists():
            existing = json.loads(marker.read_text(encoding="utf-8"))
            if existing.get("format") != CAMPAIGN_FORMAT:
                raise CampaignError(
                    f"{self.path}: campaign format {existing.get('format')!r}, this code writes "
                    f"format {CAMPAIGN_FORMAT}; use another --out directory"
                )
            if existing.get("results_key") != json.loads(json.dumps(key)):
                differences = _differences(existing.get("results_key", {}), key)
                raise CampaignError(
                    f"{self.path} holds a campaign made with a different seed, [trial] or "
                    f"[hardware_like] section ({'; '.join(differences[:5])}); resuming would mix "
                    "two experiments. Use another --out directory, or delete this one to start "
                    "over."
                )
        else:
            self._refuse_foreign_records(expect)
        layout.trials_dir.mkdir(parents=True, exist_ok=True)
        versions = package_versions()
        if existing:
            code = (versions["git_commit"], versions["git_dirty"])
            if existing.get("code") not in (None, list(code)) or versions["git_dirty"]:
                print(
                    f"experiments: warning: {self.path} was started with code "
                    f"{existing.get('code')}, resuming with {list(code)} (commit, dirty); trials "
                    "run now may differ from the earlier ones if the trial code changed",
                    file=sys.stderr,
                )
        else:
            atomic_write_json(
                marker,
                {
                    "format": CAMPAIGN_FORMAT,
                    "results_key": key,
                    "created": _now(),
                    "name": self.config.campaign.name,
                    "code": [versions["git_commit"], versions["git_dirty"]],
                },
            )
        for directory in (self.path, layout.trials_dir):
            remove_stale_temporaries(directory)
            for stale in directory.glob(".trial_*.tmp"):  # TrialRecord's own temporaries
                stale.unlink(missing_ok=True)
        moved = []
        for bad in layout.bad_files(expect):
            target = layout.quarantine(bad)
            moved.append((bad, target))
            print(
                f"experiments: {bad.path.relative_to(self.path)} {bad.reason}: moved to "
                f"{target.relative_to(self.path)}; trial {bad.index} will be rerun",
                file=stream or sys.stderr,
            )
        atomic_write_json(layout.config_file, self.config.to_dict())
        atomic_write_json(layout.versions_file, versions)
        atomic_write_json(
            layout.seeds_file,
            {
                "campaign_seed": self.config.campaign.seed,
                "rule": "env_seed, sim_seed = SeedSequence([campaign_seed, k]).generate_state(2)",
                "trials": [
                    {"index": t.index, "env_seed": t.env_seed, "sim_seed": t.sim_seed}
                    for t in self.tasks()
                ],
            },
        )
        return moved

    def _refuse_foreign_records(self, expect: Expectation) -> None:
        """Without ``campaign.json``: refuse a folder whose trial files are of another experiment.

        Unreadable files are not evidence of another experiment: they are quarantined later.
        """
        foreign = [b for b in self.layout.bad_files(expect) if not b.reason.startswith("unread")]
        if foreign:
            listed = "; ".join(f"{b.path.name} {b.reason}" for b in foreign[:3])
            more = f" (and {len(foreign) - 3} more)" if len(foreign) > 3 else ""
            raise CampaignError(
                f"{self.path} has no campaign.json and holds trials of another experiment: "
                f"{listed}{more}; adding to it would mix two experiments. Use another --out "
                "directory, or run with the config that made it."
            )

    def save_outcome(self, outcome: TrialOutcome, task: TrialTask) -> None:
        """Write a finished trial: its record (.npz) or its failure report (.failed.json)."""
        if outcome.ok:
            if outcome.npz is None:
                raise CampaignRuntimeError(
                    f"trial {outcome.index}: a successful outcome without data"
                )
            atomic_write_bytes(self.record_path(outcome.index), outcome.npz)
            self.failure_path(outcome.index).unlink(missing_ok=True)
        else:
            atomic_write_json(
                self.failure_path(outcome.index),
                {
                    "index": outcome.index,
                    "env_seed": task.env_seed,
                    "sim_seed": task.sim_seed,
                    "trial": self.expectation().trial,
                    "wall_time": outcome.wall_time,
                    "error": outcome.error,
                    "stdout": outcome.stdout,
                    "warnings": list(outcome.warnings),
                },
            )

    def append_session(self, entry: dict[str, Any]) -> None:
        """Add one session entry to ``sessions.json`` (rewritten atomically)."""
        path = self.layout.sessions_file
        sessions = json.loads(path.read_text(encoding="utf-8")) if path.exists() else []
        sessions.append(entry)
        atomic_write_json(path, sessions)


@dataclasses.dataclass(frozen=True)
class RunReport:
    """What one ``run`` session did.

    Attributes:
        path: Campaign directory.
        total: Trials in the campaign.
        skipped: Trials already finished before this session.
        ran: Trials run in this session.
        failures: Failed trials in the whole campaign.
        wall_time: Wall time of this session [s].
        sim_time: Simulated time of the trials run in this session [s].
        trial_wall_time: Sum of the trials' own wall times in this session [s].
        workers: Worker processes (local) or Dask worker count.
        backend: ``"serial"``, ``"processes"`` or ``"dask"``.
    """

    path: Path
    total: int
    skipped: int
    ran: int
    failures: int
    wall_time: float
    sim_time: float
    trial_wall_time: float
    workers: int
    backend: str


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def default_workers() -> int:
    """Worker processes by default: every core (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS/Windows
        return max(1, os.cpu_count() or 1)


def _pool_context() -> multiprocessing.context.BaseContext:
    """spawn everywhere: each worker is a direct child of the runner (so the kernel's parent-death
    signal reaches it) and no forkserver process is left to outlive the runner.

    Never plain fork: the coordinator may hold threads (Dask, matplotlib) and locks.
    """
    return multiprocessing.get_context("spawn")


def _run_serial(tasks: list[TrialTask]) -> Iterator[TrialOutcome]:
    """Run tasks one after the other in this process (each within its ``task.timeout``)."""
    for task in tasks:
        yield execute_trial(task)


class _Worker:
    """One local worker process running one trial at a time (see ``worker.pool_worker``)."""

    def __init__(self, ctx, function: Callable[[TrialTask], TrialOutcome]) -> None:
        self.conn, child_conn = ctx.Pipe(duplex=True)
        lifeline_read, self._lifeline = ctx.Pipe(duplex=False)
        self.process = ctx.Process(
            target=pool_worker,
            args=(child_conn, lifeline_read, function, os.getpid()),
            name="stl-cbf-trial-worker",
            daemon=True,
        )
        self.process.start()
        child_conn.close()
        lifeline_read.close()
        self.task: TrialTask | None = None
        self.started = 0.0

    def submit(self, task: TrialTask) -> None:
        self.task, self.started = task, time.monotonic()
        self.conn.send(task)

    def kill(self) -> None:
        """SIGKILL (works on a stopped process too) and reap."""
        with contextlib.suppress(OSError, ValueError):
            self.process.kill()
        self.process.join(5)
        self.close()

    def stop(self) -> None:
        """Ask an idle worker to exit; kill it if it does not."""
        with contextlib.suppress(OSError, ValueError):
            self.conn.send(None)
        self.process.join(5)
        if self.process.is_alive():
            self.kill()
        self.close()

    def close(self) -> None:
        for conn in (self.conn, self._lifeline):
            with contextlib.suppress(OSError):
                conn.close()


def _exit_description(code: int | None) -> str:
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit status {code}"


def _run_processes(
    tasks: list[TrialTask],
    workers: int,
    function=execute_trial,
    timeout: float | None = None,
    stream=None,
) -> Iterator[TrialOutcome]:
    """Run tasks on ``workers`` local processes, one trial per process at a time.

    A worker process that dies (SIGKILL, out of memory) is replaced and its trial rerun on a new
    one (trial results do not depend on which process runs them); a trial that kills
    ``WORKER_DEATHS_PER_TRIAL`` workers is returned as failed. A trial past its ``task.timeout``
    is stopped inside its worker (``worker.deadline``); one whose worker does not answer
    ``KILL_GRACE`` seconds after ``timeout`` (stopped, stuck in a C call) has its worker killed
    and is returned as failed (``TrialTimeoutError``); the campaign goes on. Every worker exits
    when this process dies (``worker.exit_with_parent``).

    Args:
        tasks: Trials to run.
        workers: Number of worker processes.
        function: What runs one task (``execute_trial``; a picklable module-level callable).
        timeout: Seconds of wall time after which a busy worker is killed (None: the largest
            ``task.timeout`` plus ``KILL_GRACE``; no limit if the tasks have none).
        stream: Where worker deaths are reported (default ``sys.stderr``).
    """
    ctx = _pool_context()
    if timeout is None:
        limits = [t.timeout for t in tasks if t.timeout is not None]
        timeout = max(limits) + KILL_GRACE if limits else None
    pending = collections.deque(tasks)
    deaths: collections.Counter[int] = collections.Counter()
    pool: list[_Worker] = []
    try:
        while pending or any(w.task is not None for w in pool):
            for worker in pool:
                if worker.task is None and pending:
                    worker.submit(pending.popleft())
            while pending and len(pool) < workers:
                pool.append(_Worker(ctx, function))
                pool[-1].submit(pending.popleft())
            busy = [w for w in pool if w.task is not None]
            wait_for = None
            if timeout is not None:
                now = time.monotonic()
                wait_for = max(0.0, min(w.started + timeout - now for w in busy))
            handles = {w.conn: w for w in busy} | {w.process.sentinel: w for w in busy}
            ready = multiprocessing.connection.wait(list(handles), timeout=wait_for)
            finished: list[_Worker] = []
            for handle in ready:
                worker = handles[handle]
                if worker in finished or worker.task is None:
                    continue
                task = worker.task
                try:
                    outcome = worker.conn.recv() if worker.conn.poll() else None
                except (EOFError, OSError):
                    outcome = None
                finished.append(worker)
                if outcome is not None:
                    worker.task = None
                    if pending:  # before the caller saves this outcome: the worker goes on
                        worker.submit(pending.popleft())
                    yield outcome
                    continue
                worker.process.join(5)
                code = worker.process.exitcode
                worker.kill()
                pool.remove(worker)
                deaths[task.index] += 1
                how = _exit_description(code)
                if deaths[task.index] >= WORKER_DEATHS_PER_TRIAL:
                    yield TrialOutcome(
                        index=task.index,
                        ok=False,
                        npz=None,
                        error={
                            "type": "WorkerDied",
                            "message": f"the worker process running trial {task.index} died "
                            f"({how}) {deaths[task.index]} times; rerun it with --retry-failed",
                            "traceback": "",
                        },
                        wall_time=time.monotonic() - worker.started,
                    )
                else:
                    print(
                        f"\nexperiments: the worker process running trial {task.index} died "
                        f"({how}); starting another and rerunning the trial",
                        file=stream or sys.stderr,
                    )
                    pending.appendleft(task)
            if timeout is not None:
                now = time.monotonic()
                for worker in [w for w in pool if w.task is not None and w not in finished]:
                    elapsed = now - worker.started
                    if elapsed >= timeout:
                        task, pid = worker.task, worker.process.pid
                        worker.kill()
                        pool.remove(worker)
                        yield timeout_outcome(
                            task, timeout, elapsed, f"its worker process {pid} was killed"
                        )
    finally:
        for worker in pool:
            if worker.task is None:
                worker.stop()
            else:
                worker.kill()


_HOST = re.compile(r"[A-Za-z0-9._\-\[\]:]+")


def check_dask_address(address: str) -> str:
    """``address`` as a Dask scheduler address (``tcp://host:8786``, ``host:8786``, ``host``).

    Parsed with distributed's own address parser; host and port are checked as well. A TCP-like
    address without a port gets 8786, the port ``dask scheduler`` listens on by default
    (``distributed.Client`` itself would refuse it), so ``localhost`` is ``tcp://localhost:8786``.

    Raises:
        ConfigError: naming the address and the expected form (a usage error).
    """
    from distributed.comm.addressing import parse_address, parse_host_port, unparse_host_port
    from distributed.comm.registry import backends

    why, normal = "", str(address).strip()
    try:
        scheme, location = parse_address(str(address).strip(), strict=False)
        if scheme not in backends:
            why = f"unknown scheme {scheme!r} (known: {', '.join(sorted(backends))})"
        elif scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(location, default_port=8786)
            if not _HOST.fullmatch(host or "") or not 0 < int(port) < 65536:
                why = f"host {host!r}, port {port}: need a host name and a port in [1, 65535]"
            normal = f"{scheme}://{unparse_host_port(host, int(port))}"
        elif not location:
            why = "no location after the scheme"
    except (ValueError, TypeError) as exc:
        why = "the port is not a number" if "int()" in str(exc) else str(exc).splitlines()[0]
    if why:
        raise ConfigError(
            f"--dask {address!r} is not a scheduler address ({why}); use the address "
            "`dask scheduler` prints, e.g. tcp://127.0.0.1:8786"
        )
    return normal


def connect_dask(address: Any, timeout: float = 20.0):
    """A ``distributed.Client`` for ``address`` (a Client is returned as is).

    Raises:
        ConfigError: If the address is malformed.
        CampaignRuntimeError: If no scheduler answers there within ``timeout`` seconds.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask[distributed] is in requirements.txt
        raise CampaignRuntimeError(
            "--dask needs dask[distributed]: pip install 'dask[distributed]'"
        ) from exc
    if isinstance(address, Client):
        return address
    address = check_dask_address(address)
    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        raise CampaignRuntimeError(
            f"--dask {address}: no Dask scheduler answered within {timeout:.0f} s "
            f"({type(exc).__name__}: {_one_line(exc)}); start one "
            "(`dask scheduler`, then `dask worker ADDRESS`) or check the address"
        ) from exc


def _run_dask(
    tasks: list[TrialTask],
    client: Any,
    address: Any,
    function: Callable[[TrialTask], TrialOutcome] = execute_trial,
    poll: float = 1.0,
) -> Iterator[TrialOutcome]:
    """Run tasks on a Dask distributed cluster.

    Workers may have any number of threads and may join at any time: each trial owns its random
    generator (``worker.trial_rng``) and trials in one worker process take turns. A trial that
    its worker does not stop at ``task.timeout`` (the worker process stopped, or stuck in one C
    call) is found here: each worker announces when a trial gets its turn
    (``worker.announce_start``), and ``KILL_GRACE`` seconds past the timeout the runner records
    the trial as timed out, cancels it and restarts that worker (removes it from the cluster
    when it has no nanny); the worker's other trials go to the workers left.

    Args:
        tasks: The trials.
        client: A connected ``distributed.Client``.
        address: The scheduler's address (for messages).
        function: What runs one trial on a worker (tests inject faults here).
        poll: Seconds between looks at the started trials' clocks.

    Raises:
        CampaignRuntimeError: If the scheduler is lost; trials saved before are kept.
    """
    from distributed import TimeoutError as DaskTimeoutError
    from distributed import wait

    if not client.nthreads():
        print(
            f"experiments: Dask scheduler {address} has no workers yet; the trials wait for one",
            file=sys.stderr,
        )
    token = f"{os.getpid()}-{time.time_ns()}"
    done = 0
    lost = (OSError, TimeoutError, *concurrent_errors())
    watch = any(t.timeout is not None for t in tasks)
    try:
        futures = client.map(
            function, tasks, key=[f"trial-{t.index}-{token}" for t in tasks], pure=False
        )
        by_key = {str(f.key): (f, t) for f, t in zip(futures, tasks, strict=True)}
        pending = set(futures)
        started: dict[str, tuple[str, float]] = {}  # key -> (worker, when the runner saw it)
        while pending:
            try:
                finished = wait(pending, timeout=poll, return_when="FIRST_COMPLETED").done
            except (TimeoutError, DaskTimeoutError):  # (distinct classes on Python 3.10)
                finished = set()
            for future in finished:
                pending.discard(future)
                yield future.result()
                done += 1
            if watch and pending:
                for outcome in _overrun_trials(client, by_key, pending, started):
                    done += 1
                    yield outcome
    except RuntimeError as exc:
        if "deserializ" not in str(exc):
            raise
        raise CampaignRuntimeError(
            f"the Dask cluster at {address} cannot load the trials ({_one_line(exc)}): start "
            "`dask scheduler` and `dask worker` with this repository on PYTHONPATH "
            "(PYTHONPATH=/path/to/stl-cbf-robotarium dask scheduler) and the same packages; "
            "the trials saved so far are kept"
        ) from exc
    except lost as exc:
        raise CampaignRuntimeError(
            f"lost the Dask scheduler {address} ({type(exc).__name__}: "
            f"{_one_line(exc) or 'connection closed'}) with "
            f"{len(tasks) - done} trials unfinished; the trials saved so far are kept: restart "
            "the scheduler and rerun the same command to resume"
        ) from exc


def _overrun_trials(client, by_key, pending: set, started: dict) -> Iterator[TrialOutcome]:
    """Timed-out outcomes of the pending trials running ``KILL_GRACE`` s past their timeout on
    their worker; each is cancelled (removed from ``pending``) and its worker replaced."""
    from experiments.worker import TRIAL_START_TOPIC

    now = time.monotonic()
    for _, event in client.get_events(TRIAL_START_TOPIC):
        key = str(event.get("key"))
        ours = key in by_key and by_key[key][0] in pending
        # a retried trial announces again: its clock restarts on the new worker
        if ours and (key not in started or started[key][0] != event["worker"]):
            started[key] = (event["worker"], now)
    for key, (worker, since) in list(started.items()):
        future, task = by_key[key]
        elapsed = now - since
        if future not in pending or task.timeout is None or elapsed < task.timeout + KILL_GRACE:
            continue
        pending.discard(future)
        del started[key]
        future.cancel()
        how = _replace_dask_worker(client, worker)
        yield timeout_outcome(task, task.timeout, elapsed, how)


def _replace_dask_worker(client, worker: str) -> str:
    """Restart a Dask worker that does not stop its trial (through its nanny), or, without a
    nanny, remove it from the cluster; returns what was done, for the failure report."""
    try:
        client.restart_workers([worker], timeout=3 * KILL_GRACE)
        return f"its Dask worker {worker} did not stop it and was restarted"
    except Exception:  # no nanny (an in-process or --no-nanny worker), or the restart failed
        with contextlib.suppress(Exception):
            client.run_on_scheduler(_remove_worker, worker)
        return f"its Dask worker {worker} did not stop it and was removed from the cluster"


async def _remove_worker(worker: str, dask_scheduler=None) -> None:
    """On the scheduler: drop ``worker`` at once (its other tasks are rescheduled), without
    waiting for an answer it may never give."""
    await dask_scheduler.remove_worker(address=worker, stimulus_id="stl-cbf-trial-overrun")


def _one_line(exc: BaseException, limit: int = 160) -> str:
    """An exception's message as one line of at most ``limit`` characters."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def concurrent_errors() -> tuple[type[BaseException], ...]:
    """The exceptions a Dask future raises when the scheduler or its workers go away."""
    import asyncio
    import concurrent.futures

    errors: list[type[BaseException]] = [
        concurrent.futures.CancelledError,
        asyncio.CancelledError,
    ]
    with contextlib.suppress(ImportError):
        from distributed.client import FutureCancelledError

        errors.append(FutureCancelledError)
    with contextlib.suppress(ImportError):
        from distributed.comm.core import CommClosedError

        errors.append(CommClosedError)
    with contextlib.suppress(ImportError):
        from distributed.scheduler import KilledWorker

        errors.append(KilledWorker)
    return tuple(errors)


def run_campaign(
    config: ExperimentConfig,
    out: Path | str | None = None,
    workers: int | None = None,
    dask: Any = None,
    retry_failed: bool = False,
    progress: bool = True,
    stream=None,
    dask_timeout: float = 20.0,
) -> RunReport:
    """Run (or resume) every unfinished trial of ``config`` and write the summary.

    Nothing is created before the arguments are checked and (with ``dask``) the scheduler
    answered. Every trial file already in the folder is checked first; bad ones are moved to
    ``quarantine/`` and rerun (see :meth:`Campaign.prepare`).

    Args:
        config: A validated config (``experiments.config.load_config``).
        out: Campaign directory (default ``campaigns/<name>`` in the repository).
        workers: Local worker processes (default: every core; 1 = in this process). Ignored
            with ``dask``.
        dask: A Dask scheduler address (``tcp://host:8786``) or a ``distributed.Client``.
        retry_failed: Also rerun trials recorded as failed.
        progress: Draw the progress bar on ``stream``.
        stream: Where the progress bar goes (default ``sys.stderr``).
        dask_timeout: Seconds to wait for the Dask scheduler to answer.

    Returns:
        A :class:`RunReport` of this session.

    Raises:
        ConfigError: Bad arguments (``workers`` < 1, a malformed Dask address).
        CampaignError: A folder of another experiment.
        CampaignRuntimeError: An unreachable or lost Dask scheduler.
    """
    path = Path(out) if out is not None else DEFAULT_ROOT / config.campaign.name
    if workers is not None and (isinstance(workers, bool) or not 1 <= workers <= MAX_WORKERS):
        raise ConfigError(f"--workers {workers}: must be an integer in [1, {MAX_WORKERS}]")
    if not (isinstance(dask_timeout, int | float) and 0 < dask_timeout <= 3600):
        raise ConfigError(
            f"--dask-timeout {dask_timeout!r}: must be a number of seconds in (0, 3600]"
        )
    if dask is None:
        return _run(config, path, workers, None, None, retry_failed, progress, stream)
    client = connect_dask(dask, timeout=dask_timeout)
    if client is dask:
        return _run(config, path, workers, client, dask, retry_failed, progress, stream)
    # Our own client: a lost scheduler is reported as one CampaignRuntimeError (its cause chained
    # for --traceback), not as the client's own reconnection tracebacks on stderr.
    quiet = logging.getLogger("distributed.client")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        return _run(config, path, workers, client, dask, retry_failed, progress, stream)
    finally:
        with contextlib.suppress(Exception):
            client.close()
        quiet.setLevel(level)


def _run(config, path, workers, client, address, retry_failed, progress, stream) -> RunReport:
    from experiments.summary import write_summary

    campaign = Campaign(config, path)
    campaign.prepare()
    tasks = campaign.tasks()
    states = {t.index: campaign.status(t.index) for t in tasks}
    rerun = {"todo", "failed"} if retry_failed else {"todo"}
    todo = [t for t in tasks if states[t.index] in rerun]
    skipped = len(tasks) - len(todo)
    failed_before = 0 if retry_failed else sum(s == "failed" for s in states.values())
    by_index = {t.index: t for t in tasks}
    timeout = config.campaign.timeout_for(config.trial)

    if client is not None:
        backend, n_workers = "dask", len(client.nthreads())
        outcomes: Iterable[TrialOutcome] = _run_dask(todo, client, address)
    else:
        n_workers = min(workers or default_workers(), max(1, len(todo)))
        backend = "serial" if n_workers == 1 else "processes"
        outcomes = _run_serial(todo) if n_workers == 1 else _run_processes(todo, n_workers)

    bar = ProgressBar(
        len(tasks),
        skipped,
        failed_before,
        stream=(stream or sys.stderr) if progress else None,
        label=config.campaign.name,
    )
    start = time.perf_counter()
    started = _now()
    ran = 0
    sim_time = trial_wall = 0.0
    failures_now = 0
    interrupted = completed = False
    try:
        if todo:
            for outcome in outcomes:
                campaign.save_outcome(outcome, by_index[outcome.index])
                ran += 1
                sim_time += outcome.sim_time
                trial_wall += outcome.wall_time
                failures_now += not outcome.ok
                bar.update(failed=not outcome.ok)
        completed = True
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        if isinstance(outcomes, Iterator) and hasattr(outcomes, "close"):
            with contextlib.suppress(Exception):
                outcomes.close()
        wall = time.perf_counter() - start
        entry = {
            "started": started,
            "wall_time": wall,
            "backend": backend,
            "workers": n_workers,
            "trials_run": ran,
            "failures": failures_now,
            "skipped": skipped,
            "sim_time": sim_time,
            "trial_wall_time": trial_wall,
            "trial_timeout": timeout,
            "interrupted": interrupted,
            "overrides": list(config.overrides),
        }
        try:
            campaign.append_session(entry)
        except OSError:
            if completed:
                raise
            # the session is failing already (disk full, folder gone): report that error
    summary = write_summary(campaign.path, trials=len(tasks))
    return RunReport(
        path=campaign.path,
        total=len(tasks),
        skipped=skipped,
        ran=ran,
        failures=summary.errored,
        wall_time=wall,
        sim_time=sim_time,
        trial_wall_time=trial_wall,
        workers=n_workers,
        backend=backend,
    )
