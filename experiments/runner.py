"""Campaign runner: many real trials in parallel, resumable, bit-reproducible.

Campaign directory (``--out``, default ``campaigns/<name>``)::

    campaign.json          format version + what determines results (seed, resolved [trial])
    config.json            the resolved config of the latest session (all defaults filled in)
    versions.json          Python, platform, package versions, git commit of the code
    seeds.json             campaign seed and, per trial, the env seed and simulator seed
    sessions.json          one entry per run session (workers, backend, wall time, trials run)
    trials/trial_00000.npz one TrialRecord per finished trial (TrialRecord.save_npz format)
    trials/trial_00007.failed.json   a trial that raised: exception, message, traceback
    summary.json / summary.csv / summary.md   the summary table (see experiments.summary)

Every file is written atomically (temporary file + ``os.replace``), so a file that exists is
complete. A trial is finished iff its ``.npz`` (or ``.failed.json``) exists; rerunning the same
command skips finished trials and redoes interrupted ones. Trial k is seeded from
``np.random.SeedSequence([campaign_seed, k])`` only, so results do not depend on the number of
workers, on the order trials finish in, or on interruptions.

Parallelism: ``workers == 1`` runs in this process; ``workers > 1`` uses a
``concurrent.futures.ProcessPoolExecutor`` (forkserver on Linux, spawn elsewhere);
``--dask ADDRESS`` sends the same tasks to a Dask distributed scheduler.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import datetime as _dt
import json
import multiprocessing
import os
import platform
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from experiments.config import ConfigError, ExperimentConfig
from experiments.progress import ProgressBar
from experiments.storage import (
    atomic_write_bytes,
    atomic_write_json,
    remove_stale_temporaries,
)
from experiments.worker import TrialOutcome, TrialTask, execute_trial

CAMPAIGN_FORMAT = 1
TRIALS_DIR = "trials"
REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ROOT = REPO_ROOT / "campaigns"
_PACKAGES = ("numpy", "scipy", "matplotlib", "cvxopt", "cvxpy", "clarabel", "dask", "distributed")


class CampaignError(RuntimeError):
    """A campaign directory that cannot be used with this config, or a lost cluster."""


def trial_seeds(campaign_seed: int, index: int) -> tuple[int, int]:
    """The two seeds of trial ``index``: (environment seed, simulator seed).

    Both come from ``np.random.SeedSequence([campaign_seed, index]).generate_state(2)`` (uint32),
    so they depend on nothing but the campaign seed and the index.

    Args:
        campaign_seed: ``[campaign] seed`` (>= 0).
        index: Trial index k (>= 0).

    Returns:
        ``(env_seed, sim_seed)``, each in [0, 2**32).
    """
    if campaign_seed < 0 or index < 0:
        raise ValueError(
            f"seeds need campaign_seed >= 0 and index >= 0, got {campaign_seed}, {index}"
        )
    state = np.random.SeedSequence([int(campaign_seed), int(index)]).generate_state(2, np.uint32)
    return int(state[0]), int(state[1])


def trial_name(index: int) -> str:
    """``7`` -> ``"trial_00007"`` (file stem of trial 7)."""
    return f"trial_{index:05d}"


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
    """A campaign directory bound to a config.

    Attributes:
        config: The validated config.
        path: The campaign directory.
    """

    config: ExperimentConfig
    path: Path

    @property
    def trials_dir(self) -> Path:
        """``<path>/trials``."""
        return self.path / TRIALS_DIR

    def record_path(self, index: int) -> Path:
        """Path of trial ``index``'s record (``trials/trial_00007.npz``)."""
        return self.trials_dir / f"{trial_name(index)}.npz"

    def failure_path(self, index: int) -> Path:
        """Path of trial ``index``'s failure report (``trials/trial_00007.failed.json``)."""
        return self.trials_dir / f"{trial_name(index)}.failed.json"

    def tasks(self) -> list[TrialTask]:
        """Every trial of the config, with its seeds."""
        seed = self.config.campaign.seed
        overrides = self.config.trial.overrides
        return [
            TrialTask(k, *trial_seeds(seed, k), overrides=overrides)
            for k in range(self.config.campaign.trials)
        ]

    def status(self, index: int) -> str:
        """``"done"``, ``"failed"`` or ``"todo"`` for trial ``index`` (from the files alone)."""
        if self.record_path(index).exists():
            return "done"
        if self.failure_path(index).exists():
            return "failed"
        return "todo"

    def prepare(self) -> None:
        """Create the directory or check that an existing one was made by a compatible config.

        Writes ``campaign.json`` (first time only), ``config.json``, ``versions.json`` and
        ``seeds.json``, and removes temporary files a killed session left behind.

        Raises:
            CampaignError: If the directory holds a campaign with another seed or other trial
                parameters (its results would mix two experiments).
        """
        self.trials_dir.mkdir(parents=True, exist_ok=True)
        key = self.config.results_key()
        marker = self.path / "campaign.json"
        versions = package_versions()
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
                    f"{self.path} holds a campaign made with a different seed or [trial] section "
                    f"({'; '.join(differences[:5])}); resuming would mix two experiments. Use "
                    "another --out directory, or delete this one to start over."
                )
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
        for directory in (self.path, self.trials_dir):
            remove_stale_temporaries(directory)
            for stale in directory.glob(".trial_*.tmp"):  # TrialRecord's own temporaries
                stale.unlink(missing_ok=True)
        atomic_write_json(self.path / "config.json", self.config.to_dict())
        atomic_write_json(self.path / "versions.json", versions)
        atomic_write_json(
            self.path / "seeds.json",
            {
                "campaign_seed": self.config.campaign.seed,
                "rule": "env_seed, sim_seed = SeedSequence([campaign_seed, k]).generate_state(2)",
                "trials": [
                    {"index": t.index, "env_seed": t.env_seed, "sim_seed": t.sim_seed}
                    for t in self.tasks()
                ],
            },
        )

    def save_outcome(self, outcome: TrialOutcome, task: TrialTask) -> None:
        """Write a finished trial: its record (.npz) or its failure report (.failed.json)."""
        if outcome.ok:
            assert outcome.npz is not None
            atomic_write_bytes(self.record_path(outcome.index), outcome.npz)
            self.failure_path(outcome.index).unlink(missing_ok=True)
        else:
            atomic_write_json(
                self.failure_path(outcome.index),
                {
                    "index": outcome.index,
                    "env_seed": task.env_seed,
                    "sim_seed": task.sim_seed,
                    "wall_time": outcome.wall_time,
                    "error": outcome.error,
                    "stdout": outcome.stdout,
                    "warnings": list(outcome.warnings),
                },
            )

    def append_session(self, entry: dict[str, Any]) -> None:
        """Add one session entry to ``sessions.json`` (rewritten atomically)."""
        path = self.path / "sessions.json"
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


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    new = json.loads(json.dumps(new))
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += _differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix.rstrip('.')}: {old!r} -> {new!r}"]


def default_workers() -> int:
    """Worker processes by default: every core (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS/Windows
        return max(1, os.cpu_count() or 1)


def _pool_context() -> multiprocessing.context.BaseContext:
    """forkserver on Linux (fast workers that share the preloaded imports), spawn elsewhere.

    Never plain fork: the coordinator may hold threads (Dask, matplotlib) and locks.
    """
    if sys.platform.startswith("linux"):
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["experiments.worker"])
        return ctx
    return multiprocessing.get_context("spawn")  # pragma: no cover


def _run_serial(tasks: list[TrialTask]) -> Iterator[TrialOutcome]:
    for task in tasks:
        yield execute_trial(task)


def _run_processes(
    tasks: list[TrialTask], workers: int, function=execute_trial
) -> Iterator[TrialOutcome]:
    """Run tasks in a process pool; a pool broken by a killed worker is rebuilt (twice at most).

    A worker process that dies (SIGKILL, out of memory) breaks the whole pool: the trials that
    were not yet collected are resubmitted to a new pool. Their results do not depend on which
    process runs them.

    Args:
        tasks: Trials to run.
        workers: Pool size.
        function: What runs one task (``execute_trial``; a picklable module-level function).
    """
    remaining = {t.index: t for t in tasks}
    for _attempt in range(3):
        executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(workers, len(remaining)), mp_context=_pool_context()
        )
        try:
            futures = [executor.submit(function, t) for t in remaining.values()]
            for future in concurrent.futures.as_completed(futures):
                outcome = future.result()
                remaining.pop(outcome.index, None)
                yield outcome
            executor.shutdown(wait=True)
            return
        except concurrent.futures.process.BrokenProcessPool:
            executor.shutdown(wait=False, cancel_futures=True)
            print(
                f"\nexperiments: a worker process died; restarting the pool for the "
                f"{len(remaining)} unfinished trials",
                file=sys.stderr,
            )
        except BaseException:
            executor.shutdown(wait=False, cancel_futures=True)
            raise
    raise CampaignError(
        f"worker processes kept dying; {len(remaining)} trials unfinished "
        f"(first: {min(remaining)}); rerun the same command to resume"
    )


def _run_dask(tasks: list[TrialTask], address: Any) -> Iterator[TrialOutcome]:
    """Run tasks on a Dask distributed cluster (``address``: scheduler address or a Client).

    The shim's random generator is process-global, so two trials must never run at the same time
    in one process: every Dask worker must have a single thread (``dask worker --nthreads 1``).
    """
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is in requirements.txt
        raise CampaignError(
            "--dask needs dask[distributed]: pip install 'dask[distributed]'"
        ) from exc
    own_client = not isinstance(address, Client)
    client = Client(address, timeout="30s") if own_client else address
    try:
        threads = client.nthreads()
        if not threads:
            raise CampaignError(f"Dask scheduler {address!r} has no workers")
        multi = {w: n for w, n in threads.items() if n != 1}
        if multi:
            raise CampaignError(
                f"Dask workers {multi} run several threads; trials share a process-global "
                "simulator RNG, so start workers with one thread each (dask worker --nthreads 1, "
                "LocalCluster(threads_per_worker=1))"
            )
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = client.map(
            execute_trial, tasks, key=[f"trial-{t.index}-{token}" for t in tasks], pure=False
        )
        for future in as_completed(futures):
            yield future.result()
    finally:
        if own_client:
            client.close()


def run_campaign(
    config: ExperimentConfig,
    out: Path | str | None = None,
    workers: int | None = None,
    dask: Any = None,
    retry_failed: bool = False,
    progress: bool = True,
    stream=None,
) -> RunReport:
    """Run (or resume) every unfinished trial of ``config`` and write the summary.

    Args:
        config: A validated config (``experiments.config.load_config``).
        out: Campaign directory (default ``campaigns/<name>`` in the repository).
        workers: Local worker processes (default: every core; 1 = in this process). Ignored
            with ``dask``.
        dask: A Dask scheduler address (``tcp://host:8786``) or a ``distributed.Client``.
        retry_failed: Also rerun trials recorded as failed.
        progress: Draw the progress bar on ``stream``.
        stream: Where the progress bar goes (default ``sys.stderr``).

    Returns:
        A :class:`RunReport` of this session.
    """
    from experiments.summary import write_summary

    path = Path(out) if out is not None else DEFAULT_ROOT / config.campaign.name
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: must be an integer >= 1")
    campaign = Campaign(config, path)
    campaign.prepare()
    tasks = campaign.tasks()
    states = {t.index: campaign.status(t.index) for t in tasks}
    rerun = {"todo", "failed"} if retry_failed else {"todo"}
    todo = [t for t in tasks if states[t.index] in rerun]
    skipped = len(tasks) - len(todo)
    failed_before = 0 if retry_failed else sum(s == "failed" for s in states.values())
    by_index = {t.index: t for t in tasks}

    if dask is not None:
        backend, n_workers = "dask", 0
        outcomes: Iterable[TrialOutcome] = _run_dask(todo, dask)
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
    interrupted = False
    try:
        if todo:
            for outcome in outcomes:
                campaign.save_outcome(outcome, by_index[outcome.index])
                ran += 1
                sim_time += outcome.sim_time
                trial_wall += outcome.wall_time
                failures_now += not outcome.ok
                bar.update(failed=not outcome.ok)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        if isinstance(outcomes, Iterator) and hasattr(outcomes, "close"):
            with contextlib.suppress(Exception):
                outcomes.close()
        wall = time.perf_counter() - start
        campaign.append_session(
            {
                "started": started,
                "wall_time": wall,
                "backend": backend,
                "workers": n_workers,
                "trials_run": ran,
                "failures": failures_now,
                "skipped": skipped,
                "sim_time": sim_time,
                "trial_wall_time": trial_wall,
                "interrupted": interrupted,
                "overrides": list(config.overrides),
            }
        )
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
