"""Injected faults and bad input: each test checks the message, the exit status, and that the
results saved before the fault are intact (bit for bit) and the campaign resumes to the reference.

The reference is the quick campaign (4 real 1-s trials, one worker; conftest.py).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from experiments.__main__ import main
from experiments.compare import differences
from experiments.layout import CampaignLayout, trial_name
from experiments.runner import run_campaign
from tests.experiments.helpers import QUICK, ROOT, TRIALS, quick_config


def _args(*extra: str) -> list[str]:
    return [a for s in (*QUICK, *extra) for a in ("--set", s)]


def _copy(reference: Path, tmp_path: Path) -> Path:
    out = tmp_path / "campaign"
    shutil.copytree(reference, out)
    return out


def _snapshot(path: Path) -> dict[str, bytes]:
    """Every trial file's bytes (what 'intact' is checked against)."""
    return {p.name: p.read_bytes() for p in sorted((path / "trials").glob("trial_*"))}


def _same_records_as(path: Path, reference: Path) -> None:
    from stl_cbf.maze.record import TrialRecord

    for k in range(TRIALS):
        ours = TrialRecord.load(CampaignLayout(path).record_path(k))
        theirs = TrialRecord.load(CampaignLayout(reference).record_path(k))
        assert differences(ours, theirs) == [], f"trial {k}"


# --- item 1: campaign integrity -------------------------------------------------------------


def test_every_record_of_a_fresh_campaign_passes_its_check(reference):
    # check_record reads record.metadata["env_seed"] and ["params"] (TrialParameters.to_dict())
    from experiments.layout import Expectation

    layout = CampaignLayout(reference)
    expect = Expectation.from_results_key(quick_config().results_key())
    assert layout.finished_indices() == list(range(TRIALS))
    assert layout.bad_files(expect) == []
    assert layout.check_record(0, Expectation(seed=8, trial=expect.trial)).startswith(
        "holds env seed"
    )
    other = Expectation.from_results_key(quick_config("trial.alpha=3.0").results_key())
    assert layout.check_record(0, other) == ("made with other trial parameters (alpha: 2.0 -> 3.0)")


def test_a_truncated_or_foreign_record_is_named_by_table_and_plot_and_rerun_on_resume(
    reference, tmp_path, capsys
):
    out = _copy(reference, tmp_path)
    layout = CampaignLayout(out)
    truncated = layout.record_path(2)
    truncated.write_bytes(truncated.read_bytes()[:500])  # a copy cut short
    shutil.copy(layout.record_path(1), layout.record_path(3))  # trial 1's record as trial 3's
    good = {k: layout.record_path(k).read_bytes() for k in (0, 1)}

    for command in (["table", str(out)], ["plot", str(out)], ["still", str(out), "--trial", "2"]):
        assert main(command) == 1, command
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: "), err  # one line
        assert "trials/trial_00002.npz unreadable (BadZipFile" in err
        if command[0] != "still":  # still names only the trial it draws
            assert "trials/trial_00003.npz holds env seed" in err
        assert "python -m experiments run quick --out" in err  # config.json names it
    assert main(["still", str(out), "--trial", "0", "--out", str(tmp_path / "s.png")]) == 0
    capsys.readouterr()

    assert main(["run", "quick", "--out", str(out), "--workers", "1", "--no-table", *_args()]) == 0
    err = capsys.readouterr().err
    assert "trials/trial_00002.npz unreadable" in err and "moved to quarantine/" in err
    assert "trials/trial_00003.npz holds env seed" in err
    # moved aside, never deleted: the bad bytes are kept with a note saying why
    kept = sorted(p.name for p in layout.quarantine_dir.iterdir())
    assert kept == [
        "trial_00002.npz",
        "trial_00002.npz.why.json",
        "trial_00003.npz",
        "trial_00003.npz.why.json",
    ]
    assert (layout.quarantine_dir / "trial_00003.npz").read_bytes() == good[1]
    why = json.loads((layout.quarantine_dir / "trial_00002.npz.why.json").read_text())
    assert why["index"] == 2 and "BadZipFile" in why["reason"]
    for k, data in good.items():  # the sound records were not rewritten
        assert layout.record_path(k).read_bytes() == data
    _same_records_as(out, reference)  # the two bad trials were rerun, identical to the reference
    assert main(["table", str(out)]) == 0


def test_a_corrupt_failure_report_is_quarantined_and_its_trial_rerun(reference, tmp_path):
    out = _copy(reference, tmp_path)
    layout = CampaignLayout(out)
    layout.record_path(1).unlink()
    layout.failure_path(1).write_text('{"index": 1, "error": ')  # cut short
    report = run_campaign(quick_config(), out=out, workers=1, progress=False)
    assert report.ran == 1 and report.failures == 0
    assert (layout.quarantine_dir / f"{trial_name(1)}.failed.json").exists()
    _same_records_as(out, reference)


def test_without_campaign_json_records_of_another_experiment_are_refused(
    reference, tmp_path, capsys
):
    out = _copy(reference, tmp_path)
    (out / "campaign.json").unlink()
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    trials = _snapshot(out)
    args = ["run", "quick", "--out", str(out), "--workers", "1", "--no-table"]
    assert main([*args, *_args("trial.duration=0.5", "campaign.trials=6")]) == 2
    err = capsys.readouterr().err
    assert "has no campaign.json and holds trials of another experiment" in err
    assert "trial_00000.npz made with other trial parameters (duration: 1.0 -> 0.5)" in err
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before  # nothing was added
    assert _snapshot(out) == trials
    # the config that made them resumes: nothing to run, campaign.json written again
    assert main([*args, *_args()]) == 0
    assert (out / "campaign.json").exists() and _snapshot(out) == trials


def test_duration_and_timeout_have_upper_bounds_naming_the_limit(tmp_path, capsys):
    out = tmp_path / "c"
    for setting, fragment in (
        ("trial.duration=10000", "duration = 10000: larger than its limit 900"),
        ("trial.horizon=1000", "horizon = 1000: larger than its limit 60"),
        ("campaign.trial_timeout=1e9", "trial_timeout = 1000000000.0: must be 0 or a number in"),
        ("campaign.trial_timeout=nan", "trial_timeout = nan: must be 0 or a number in"),
    ):
        assert main(["run", "quick", "--out", str(out), "--set", setting]) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1, err
    assert not out.exists()


def test_the_default_trial_timeout_grows_with_the_duration():
    # 300 s + 5 s per simulated second (experiments.config.DEFAULT_TIMEOUT_*)
    for duration, expected in ((1.0, 305.0), (60.0, 600.0), (900.0, 4800.0)):
        config = quick_config(f"trial.duration={duration}")
        assert config.campaign.timeout_for(config.trial) == expected
    config = quick_config("campaign.trial_timeout=42")
    assert config.campaign.timeout_for(config.trial) == 42.0


def test_a_trial_past_its_timeout_in_process_is_recorded_failed_and_the_campaign_goes_on(
    reference, tmp_path, monkeypatch
):
    import stl_cbf.maze.trial as trial_module
    from experiments.layout import trial_seeds

    real = trial_module.run_trial
    hung_seed = trial_seeds(7, 1)[0]

    def hang_on_trial_1(params, bindings, **kw):
        if params.env_seed == hung_seed:
            time.sleep(3600)  # a hung trial (the alarm interrupts the sleep)
        return real(params, bindings, **kw)

    monkeypatch.setattr(trial_module, "run_trial", hang_on_trial_1)
    start = time.monotonic()
    report = run_campaign(
        quick_config("campaign.trial_timeout=2"), out=tmp_path, workers=1, progress=False
    )
    assert time.monotonic() - start < 60
    assert report.ran == TRIALS and report.failures == 1
    failure = json.loads(CampaignLayout(tmp_path).failure_path(1).read_text())
    assert failure["error"]["type"] == "TrialTimeoutError"
    assert "longer than its wall-clock limit of 2 s" in failure["error"]["message"]
    monkeypatch.setattr(trial_module, "run_trial", real)
    retried = run_campaign(
        quick_config(), out=tmp_path, workers=1, progress=False, retry_failed=True
    )
    assert retried.ran == 1 and retried.failures == 0
    _same_records_as(tmp_path, reference)


@pytest.mark.slow
def test_a_trial_past_its_timeout_on_a_dask_worker_thread_is_failed_and_the_campaign_goes_on(
    reference, tmp_path, monkeypatch
):
    distributed = pytest.importorskip("distributed")
    import stl_cbf.maze.trial as trial_module
    from experiments.layout import trial_seeds

    real = trial_module.run_trial
    hung_seed = trial_seeds(7, 1)[0]

    def spin_on_trial_1(params, bindings, **kw):
        if params.env_seed == hung_seed:  # a trial stuck in a Python loop
            end = time.monotonic() + 120
            while time.monotonic() < end:
                sum(range(100))
            raise AssertionError("the deadline did not stop the trial")
        return real(params, bindings, **kw)

    monkeypatch.setattr(trial_module, "run_trial", spin_on_trial_1)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        start = time.monotonic()
        report = run_campaign(
            quick_config("campaign.trial_timeout=3"),
            out=tmp_path,
            dask=cluster.scheduler_address,
            progress=False,
        )
    assert time.monotonic() - start < 60
    assert report.ran == TRIALS and report.failures == 1
    error = json.loads(CampaignLayout(tmp_path).failure_path(1).read_text())["error"]
    assert error["type"] == "TrialTimeoutError" and "stopped in its worker" in error["message"]
    from stl_cbf.maze.record import TrialRecord

    for k in (0, 2, 3):
        ours = TrialRecord.load(CampaignLayout(tmp_path).record_path(k))
        assert differences(ours, TrialRecord.load(CampaignLayout(reference).record_path(k))) == []


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="POSIX signals")
def test_a_stopped_worker_is_killed_at_the_timeout_and_the_others_finish(reference, tmp_path):
    from experiments.runner import Campaign, _run_processes
    from tests.experiments.helpers import SignalOnceThenRun

    tasks = Campaign(quick_config(), tmp_path).tasks()
    start = time.monotonic()
    outcomes = {
        o.index: o
        for o in _run_processes(
            tasks, 2, function=SignalOnceThenRun(tmp_path / "stopped", signal.SIGSTOP), timeout=15
        )
    }
    assert time.monotonic() - start < 90
    stopped_pid = int((tmp_path / "stopped").read_text())
    assert not _alive(stopped_pid)
    assert sorted(outcomes) == list(range(TRIALS))
    assert outcomes[1].error["type"] == "TrialTimeoutError"
    assert f"its worker process {stopped_pid} was killed" in outcomes[1].error["message"]
    assert all(outcomes[k].ok for k in (0, 2, 3))


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="POSIX signals")
@pytest.mark.parametrize("how", ["sigstop", "c-call"])
def test_a_dask_worker_that_cannot_stop_its_trial_is_restarted_and_the_trial_failed(how, tmp_path):
    # Trial 1 hangs on a Dask worker (with a nanny) where the worker's own deadline cannot stop
    # it: the process SIGSTOPped, or one long C call. The runner sees the trial's start event,
    # and KILL_GRACE (10 s) past the 3-s timeout records it as timed out, cancels it and
    # restarts the worker; the other three trials finish on the restarted worker.
    distributed = pytest.importorskip("distributed")
    from experiments.runner import KILL_GRACE, Campaign, _run_dask
    from tests.experiments.helpers import HangOnceOnDask

    tasks = Campaign(quick_config("campaign.trial_timeout=3"), tmp_path).tasks()
    marker = tmp_path / "hung"
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        first = set(client.nthreads())
        start = time.monotonic()
        outcomes = {
            o.index: o
            for o in _run_dask(
                tasks, client, cluster.scheduler_address, function=HangOnceOnDask(marker, how)
            )
        }
        took = time.monotonic() - start
        now = set(client.nthreads())
    hung_pid = int(marker.read_text())
    assert took < 120
    assert sorted(outcomes) == list(range(TRIALS))
    error = outcomes[1].error
    assert error["type"] == "TrialTimeoutError"
    assert "longer than its wall-clock limit of 3 s ([campaign] trial_timeout)" in error["message"]
    (worker,) = first
    assert f"its Dask worker {worker} did not stop it and was restarted" in error["message"]
    assert 3 + KILL_GRACE <= outcomes[1].wall_time < 3 + KILL_GRACE + 5
    assert all(outcomes[k].ok for k in (0, 2, 3)), {k: o.error for k, o in outcomes.items()}
    assert not _alive(hung_pid)  # the nanny killed the hung process
    assert now and now != first  # a fresh worker took its place


@pytest.mark.slow
def test_a_trial_that_kills_its_worker_twice_is_failed_not_fatal(tmp_path):
    from experiments.runner import WORKER_DEATHS_PER_TRIAL, Campaign, _run_processes
    from tests.experiments.helpers import AlwaysDieOn

    tasks = Campaign(quick_config(), tmp_path).tasks()
    outcomes = {o.index: o for o in _run_processes(tasks, 2, function=AlwaysDieOn(2))}
    assert sorted(outcomes) == list(range(TRIALS))
    assert outcomes[2].error["type"] == "WorkerDied"
    assert (
        f"died (killed by SIGKILL) {WORKER_DEATHS_PER_TRIAL} times" in outcomes[2].error["message"]
    )
    assert all(outcomes[k].ok for k in (0, 1, 3))


# --- item 2: reproducible whatever the cluster; no orphans ----------------------------------


def test_a_trial_draws_nothing_from_the_global_random_streams(tmp_path):
    import random

    import numpy as np

    from experiments.layout import trial_seeds
    from experiments.worker import TrialTask, execute_trial
    from stl_cbf.maze.record import TrialRecord

    config = quick_config("campaign.trials=1")
    task = TrialTask(0, *trial_seeds(7, 0), overrides=config.trial.overrides)
    results = []
    for global_seed in (1, 2):
        np.random.seed(global_seed)
        random.seed(global_seed)
        numpy_state, python_state = np.random.get_state(), random.getstate()
        outcome = execute_trial(task)
        assert outcome.ok, outcome.error
        after = np.random.get_state()
        assert all(np.array_equal(a, b) for a, b in zip(after, numpy_state, strict=True))
        assert random.getstate() == python_state  # not advanced, not reseeded
        path = tmp_path / f"{global_seed}.npz"
        path.write_bytes(outcome.npz)
        results.append(TrialRecord.load(path))
    assert differences(results[0], results[1]) == []  # results, timings left out


def test_a_trial_enters_the_shims_rng_scope_with_its_seed_when_the_shim_has_one(monkeypatch):
    # The contract of rps_shim.rng_scope(seed) (the shim's side of issue 11 item 2): a context
    # manager giving the current thread np.random.default_rng(seed) for the block. Here a
    # recording stand-in checks that trial_rng enters it with the trial's seed and leaves the
    # process-global generator alone.
    import contextlib

    import rps_shim
    from experiments.worker import trial_rng

    entered = []

    @contextlib.contextmanager
    def rng_scope(seed):
        entered.append(seed)
        yield

    def no_global_seed(n):
        raise AssertionError("rps_shim.seed called although rng_scope exists")

    monkeypatch.setattr(rps_shim, "rng_scope", rng_scope, raising=False)
    monkeypatch.setattr(rps_shim, "seed", no_global_seed)
    import numpy as np

    with trial_rng(np.uint32(4_000_000_123)):  # a sim seed as trial_seeds' uint32 gives it
        pass
    assert entered == [4_000_000_123] and type(entered[0]) is int


@pytest.mark.slow
def test_dask_workers_with_four_threads_joining_late_match_the_serial_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    config = quick_config("campaign.trials=8")
    serial = run_campaign(config, out=tmp_path / "serial", workers=1, progress=False)
    assert serial.failures == 0
    out = tmp_path / "dask"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=4, processes=False, dashboard_address=None
    ) as cluster:
        result: dict = {}
        runner = threading.Thread(
            target=lambda: result.update(
                report=run_campaign(config, out=out, dask=cluster.scheduler_address, progress=False)
            )
        )
        runner.start()
        deadline = time.monotonic() + 120
        while not list((out / "trials").glob("trial_*.npz")) and time.monotonic() < deadline:
            time.sleep(0.01)
        cluster.scale(2)  # a second 4-thread worker joins mid-campaign
        runner.join(180)
        workers = len(cluster.scheduler_info["workers"])
    assert result["report"].backend == "dask" and result["report"].ran == 8
    assert workers == 2
    from experiments.summary import write_summary

    assert write_summary(out).digest == write_summary(tmp_path / "serial").digest
    from stl_cbf.maze.record import TrialRecord

    for k in range(8):
        a = TrialRecord.load(CampaignLayout(out).record_path(k))
        b = TrialRecord.load(CampaignLayout(tmp_path / "serial").record_path(k))
        assert differences(a, b) == [], f"trial {k}"


def _proc_stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()  # fields after "pid (comm)"


def _alive(pid: int) -> bool:
    """True if ``pid`` runs (a zombie, state Z, has exited)."""
    if Path("/proc").is_dir():
        stat = _proc_stat(pid)
        return stat is not None and stat[0] != "Z"
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


def _cpu_seconds(pid: int) -> float:
    stat = _proc_stat(pid)  # utime, stime: fields 14 and 15 of /proc/PID/stat, in clock ticks
    return (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK") if stat else 0.0


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _proc_stat(int(entry.name))) is not None:
            children.setdefault(int(stat[1]), []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_sigkill_of_the_runner_leaves_no_worker_or_helper_process(tmp_path):
    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "experiments", "run", "quick", "--workers", "2"]
    cmd += ["--out", str(out), "--no-progress"]
    cmd += _args("trial.duration=600", "trial.stop_at_final_goal=false")
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    helpers: set[int] = set()
    started_at: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 60
        while len(_descendants(proc.pid)) < 3:  # two workers + the resource tracker
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        helpers = _descendants(proc.pid)
        started_at.update({p: (_proc_stat(p) or [""] * 20)[19] for p in helpers})
        workers = [p for p in helpers if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()]
        assert len(workers) == 2, helpers
        while min(_cpu_seconds(p) for p in workers) < 3.0:  # imports done: inside the trials
            assert proc.poll() is None and time.monotonic() < deadline + 60
            time.sleep(0.1)
        os.kill(workers[0], signal.SIGSTOP)  # a stopped worker must go too
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 20
        while any(_alive(p) for p in helpers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in helpers if _alive(p)], "processes outlived the runner"
    finally:  # whatever the outcome, leave nothing running (the same processes: start times)
        for pid, started in started_at.items():
            if _alive(pid) and (_proc_stat(pid) or [""] * 20)[19] == started:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()


# --- item 3: one-line errors ----------------------------------------------------------------


def test_disk_full_mid_campaign_loses_nothing_and_resumes(reference, tmp_path, capsys, monkeypatch):
    out = tmp_path / "c"
    real_fsync = os.fsync
    written = []

    def fsync_until_full(fd):
        name = os.readlink(f"/proc/self/fd/{fd}") if Path("/proc/self/fd").is_dir() else ""
        if name.endswith(".npz"):
            if len(written) >= 2:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            written.append(name)
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync_until_full)
    args = ["run", "quick", "--out", str(out), "--workers", "1", "--no-table", *_args()]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"error: {out / 'trials' / 'trial_00002.npz'}: No space left on device")
    assert "(disk full): free space there or choose another --out" in err
    assert "the files saved before are intact" in err
    assert sorted(_snapshot(out)) == ["trial_00000.npz", "trial_00001.npz"]
    assert not list(out.rglob(".tmp-*"))  # nothing half-written
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert main(args) == 0
    _same_records_as(out, reference)


def _read_only(monkeypatch, folder: Path) -> None:
    """Writes into ``folder`` fail as on a read-only filesystem (EROFS)."""
    import tempfile

    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and Path(dir).resolve().is_relative_to(folder.resolve()):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dir))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


def test_table_prints_where_it_cannot_write(reference, tmp_path, capsys, monkeypatch):
    out = _copy(reference, tmp_path)
    for name in ("summary.json", "summary.csv", "summary.md"):
        (out / name).unlink()
    _read_only(monkeypatch, out)
    assert main(["table", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"Trials: {TRIALS} finished of {TRIALS}" in captured.out
    assert "warning: the summary files were not saved" in captured.err
    assert "Read-only file system (a read-only folder?)" in captured.err
    assert not (out / "summary.md").exists()
    args = ["run", "quick", "--out", str(out), "--workers", "1", *_args()]
    assert main(args) == 1
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error")]
    assert len(errors) == 1  # (a "started with code ..." warning may come first: dirty tree)
    assert "Read-only file system" in errors[0] and "another --out" in errors[0]
    _same_records_as(out, reference)


def test_a_non_utf8_config_is_a_one_line_usage_error(tmp_path, capsys):
    config = tmp_path / "latin1.toml"
    config.write_bytes(b'[campaign]\nname = "caf\xe9"\nreproduces = "x"\ntrials = 1\n')
    assert main(["run", str(config), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {config}: not UTF-8 text (byte 0xe9 on line 2); TOML files must be UTF-8: "
        "save the file as UTF-8\n"
    )
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:99999", "nosuch://host:1", "tcp://host:port", "two words"]
)
def test_a_malformed_dask_address_is_a_usage_error_and_creates_nothing(address, tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["run", "quick", "--out", str(out), "--dask", address]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --dask {address!r} is not a scheduler address")
    assert "e.g. tcp://127.0.0.1:8786" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("address", "full"),
    [
        ("localhost", "tcp://localhost:8786"),
        ("127.0.0.1", "tcp://127.0.0.1:8786"),
        ("tcp://localhost", "tcp://localhost:8786"),
        ("[::1]", "tcp://[::1]:8786"),
        ("localhost:9000", "tcp://localhost:9000"),
        ("inproc://x", "inproc://x"),
    ],
)
def test_a_dask_address_without_a_port_gets_the_scheduler_default_8786(address, full):
    from experiments.runner import check_dask_address

    assert check_dask_address(address) == full  # 8786: `dask scheduler`'s default port


def test_a_portless_dask_host_is_tried_on_8786_not_an_unexpected_error(tmp_path, capsys):
    import socket

    with socket.socket() as s:
        if s.connect_ex(("127.0.0.1", 8786)) == 0:
            pytest.skip("a Dask scheduler (or something else) listens on 127.0.0.1:8786")
    out = tmp_path / "c"
    assert (
        main(["run", "quick", "--out", str(out), "--dask", "127.0.0.1", "--dask-timeout", "1"]) == 1
    )
    err = capsys.readouterr().err
    assert err.startswith("error: --dask tcp://127.0.0.1:8786: no Dask scheduler answered")
    assert err.count("\n") == 1 and not out.exists()


def test_an_unreachable_dask_scheduler_is_a_runtime_error_and_creates_nothing(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "c"
    args = ["run", "quick", "--out", str(out), "--dask", f"tcp://127.0.0.1:{port}"]
    assert main([*args, "--dask-timeout", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: --dask tcp://127.0.0.1:{port}: no Dask scheduler answered")
    assert "start one (`dask scheduler`" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.slow
def test_a_lost_dask_scheduler_is_one_line_and_keeps_the_saved_trials(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "c"
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    )
    status: dict = {}

    def run() -> None:
        args = ["run", "quick", "--out", str(out), "--dask", cluster.scheduler_address]
        status["code"] = main([*args, "--no-table", *_args("campaign.trials=40")])

    runner = threading.Thread(target=run)
    runner.start()
    deadline = time.monotonic() + 120
    while len(list((out / "trials").glob("trial_*.npz"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    saved = _snapshot(out)
    cluster.close()  # the scheduler goes away mid-campaign
    runner.join(120)
    assert not runner.is_alive()
    assert status["code"] == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"error: lost the Dask scheduler {cluster.scheduler_address}")
    assert "the trials saved so far are kept" in err
    after = _snapshot(out)
    assert {k: after[k] for k in saved} == saved and len(after) < 40


def test_an_unexpected_error_is_one_line_and_the_trace_is_available(reference, capsys, monkeypatch):
    import experiments.__main__ as cli

    def broken(args):
        raise RuntimeError("something inside\nsecond line")

    monkeypatch.setitem(cli._COMMANDS, "table", broken)
    assert main(["table", str(reference)]) == 1
    err = capsys.readouterr().err
    assert err == (
        "error: unexpected RuntimeError: something inside second line; rerun with --traceback (or "
        "STL_CBF_TRACEBACK=1) for the full trace\n"
    )
    for argv, env in ((["--traceback", "table", str(reference)], None), (["table", "-"], "1")):
        if env:
            monkeypatch.setenv("STL_CBF_TRACEBACK", env)
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.startswith("Traceback (most recent call last):") and "second line" in err
    monkeypatch.delenv("STL_CBF_TRACEBACK")
    assert main(["table", str(reference), "--traceback"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_table_and_plot_refuse_a_folder_that_is_not_a_campaign(tmp_path, capsys):
    # A folder with neither campaign.json nor trials/ (e.g. a config folder): one line, exit 2,
    # and nothing written into it (table wrote an empty summary there before).
    from experiments.__main__ import main

    (tmp_path / "notes.txt").write_text("not a campaign\n", encoding="utf-8")
    for command in ("table", "plot"):
        assert main([command, str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert "not a campaign folder" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def _hardware_cases(record) -> dict:
    """name -> (writer of a bad .npy, words its one-line message must hold)."""
    import numpy as np
    from numpy.lib import recfunctions

    good = record.to_structured()

    def changed(**fields):
        def write(path):
            arr = good.copy()
            for name, edit in fields.items():
                edit(arr[name])
            np.save(path, arr)

        return write

    def retyped(path):  # poses stored as float32
        dtype = [
            (n, "f4" if n == "poses" else good.dtype[n].base, good.dtype[n].shape)
            for n in good.dtype.names
        ]
        arr = np.zeros(good.shape, dtype=dtype)
        for name in good.dtype.names:
            arr[name] = good[name]
        np.save(path, arr)

    def truncated(path):
        np.save(path, good)
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])

    return {
        "not_npy": (lambda p: p.write_text("x,y\n1,2\n"), "not a NumPy .npy file"),
        "truncated": (truncated, "unreadable .npy"),
        "pickled": (
            lambda p: np.save(p, np.array([{"t": 0}], dtype=object), allow_pickle=True),
            "holds Python objects",
        ),
        "plain": (lambda p: np.save(p, np.zeros((10, 3))), "holds a plain float64 array"),
        "no_commands": (
            lambda p: np.save(p, recfunctions.drop_fields(good, ["commands"], usemask=False)),
            "fields ['commands'] missing",
        ),
        "poses_f4": (retyped, "field 'poses' is <f4 (3, 5) per step; main.py writes <f8 (3, 5)"),
        "empty": (lambda p: np.save(p, good[:0]), "has shape (0,); a record is (K,) with K >= 1"),
        "nan_t": (
            changed(t=lambda t: t.__setitem__(4, np.nan)),
            "t has 1 non-finite values (first: step 4)",
        ),
        "t_backwards": (
            changed(t=lambda t: t.__setitem__(6, 0.0)),
            "t is not >= 0 and strictly increasing (step 6",
        ),
        "nan_pose": (
            changed(poses=lambda q: q.__setitem__((3, 0, 1), np.nan)),
            "poses has non-finite values (first: step 3, robot 1)",
        ),
        "centimetres": (
            changed(poses=lambda q: q.__setitem__((slice(None), slice(0, 2)), q[:, :2] * 100)),
            "outside the arena",
        ),
        "degrees": (
            changed(poses=lambda q: q.__setitem__((2, 2, 0), 90.0)),
            "robot 0 at step 2 has heading 90, outside [-pi, pi] rad",
        ),
        "bad_metadata": (
            changed(metadata_json=lambda m: m.__setitem__(0, b"\xff{not json")),
            "metadata_json is not UTF-8 JSON",
        ),
    }


def test_bad_hardware_files_are_named_in_one_line_and_nothing_is_drawn(reference, tmp_path, capsys):
    # Every bad file main.py could not have written (catalogue above) given to plot --hardware:
    # exit status 2, one line naming the file and what is wrong, no traceback, no figure. A
    # sound record beside it (written first by file name) is never the one blamed.
    from experiments.plotting import campaign_records

    record = campaign_records(reference)[0]
    stem = tmp_path / "fig"
    for name, (write, words) in _hardware_cases(record).items():
        folder = tmp_path / name
        folder.mkdir()
        record.save_npy(folder / "a_sound.npy")
        bad = folder / "b_returned.npy"
        write(bad)
        before = _snapshot(reference)
        status = main(["plot", str(reference), "--hardware", str(folder), "--out", str(stem)])
        err = capsys.readouterr().err
        assert status == 2, (name, err)
        assert err.count("\n") == 1 and "Traceback" not in err, (name, err)
        assert err.startswith(f"error: --hardware file {bad}: "), (name, err)
        assert words in err, (name, err)
        assert not list(tmp_path.glob("fig.*")), name
        assert _snapshot(reference) == before
    no_records = tmp_path / "no_records"
    no_records.mkdir()
    assert main(["plot", str(reference), "--hardware", str(no_records)]) == 2
    assert "no .npy records in it" in capsys.readouterr().err
    assert main(["plot", str(reference), "--hardware", str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err
