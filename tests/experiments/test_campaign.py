"""Campaigns of the REAL trial (quick config): layout, 1 vs 2 workers, SIGKILL resume, Dask.

Faults (corrupt files, hung workers, orphans, disk full, lost scheduler) are in test_faults.py.

Every campaign here runs stl_cbf.maze.trial.run_trial in the shim. The reference campaign (one
worker, in this process, uninterrupted; tests/experiments/conftest.py) is run once per session;
the other runs are compared with it bit for bit (experiments.compare: every result array and
the metadata, timings left out).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments.compare import differences, result_digest
from experiments.runner import CampaignError, run_campaign, trial_name, trial_seeds
from experiments.summary import write_summary
from tests.experiments.helpers import QUICK, ROOT, TRIALS, quick_config

pytestmark = pytest.mark.slow


_config = quick_config


def _records(path: Path):
    from stl_cbf.maze.record import TrialRecord

    files = sorted((path / "trials").glob("trial_*.npz"))
    return {int(p.stem[6:]): TrialRecord.load(p) for p in files}


def _assert_same_results(path: Path, reference: Path) -> None:
    ours, theirs = _records(path), _records(reference)
    assert sorted(ours) == sorted(theirs) == list(range(TRIALS))
    for k in theirs:
        assert differences(ours[k], theirs[k]) == [], f"trial {k}"
        assert result_digest(ours[k]) == result_digest(theirs[k])


def test_quick_campaign_directory_layout(reference):
    for name in (
        "campaign.json",
        "config.json",
        "versions.json",
        "seeds.json",
        "sessions.json",
        "summary.json",
        "summary.csv",
        "summary.md",
    ):
        assert (reference / name).is_file(), name
    assert not list(reference.rglob(".tmp-*"))
    seeds = json.loads((reference / "seeds.json").read_text())
    records = _records(reference)
    for entry in seeds["trials"]:
        k = entry["index"]
        assert (entry["env_seed"], entry["sim_seed"]) == trial_seeds(7, k)  # quick.toml: seed = 7
        # the trial really ran with its derived env seed, headless, for 1 s of 0.033 s steps
        assert records[k].metadata["env_seed"] == entry["env_seed"]
        assert records[k].metadata["params"]["show_figure"] is False
        assert len(records[k]) <= int(1.0 / 0.033) + 1
    versions = json.loads((reference / "versions.json").read_text())
    assert versions["packages"]["numpy"] == np.__version__
    config = json.loads((reference / "config.json").read_text())
    assert config["trial"]["duration"] == 1.0 and config["campaign"]["trials"] == TRIALS


def test_trial_seeds_depend_only_on_campaign_seed_and_index():
    # SeedSequence([seed, k]).generate_state(2): fixed by numpy's documented algorithm.
    env, sim = trial_seeds(7, 2)
    state = np.random.SeedSequence([7, 2]).generate_state(2, np.uint32)
    assert (env, sim) == (int(state[0]), int(state[1]))
    assert len({trial_seeds(7, k) for k in range(100)}) == 100
    assert trial_seeds(7, 2) != trial_seeds(8, 2)


def test_summary_counts_and_bounds_are_consistent(reference):
    from experiments.stats import clopper_pearson_upper

    summary = write_summary(reference)
    assert summary.trials == TRIALS and summary.errored == 0
    for row in summary.rows:
        assert row["satisfied"] + row["failures"] == TRIALS
        assert row["upper_bound"] == clopper_pearson_upper(row["failures"], TRIALS)
    table = (reference / "summary.md").read_text()
    assert "95% upper bound" in table and f"/{TRIALS}" in table
    csv_rows = (reference / "summary.csv").read_text().splitlines()
    assert csv_rows[0].startswith("criterion,trials,satisfied")


def test_one_and_two_workers_give_identical_results(reference, tmp_path):
    report = run_campaign(_config(), out=tmp_path, workers=2, progress=False)
    assert report.backend == "processes" and report.ran == TRIALS
    _assert_same_results(tmp_path, reference)
    assert write_summary(tmp_path).digest == write_summary(reference).digest


def test_rerun_skips_finished_trials_and_a_grown_campaign_matches(reference, tmp_path):
    first = run_campaign(
        _config(f"campaign.trials={TRIALS - 2}"), out=tmp_path, workers=1, progress=False
    )
    assert first.ran == TRIALS - 2
    again = run_campaign(_config(), out=tmp_path, workers=1, progress=False)
    assert (again.skipped, again.ran) == (TRIALS - 2, 2)
    assert run_campaign(_config(), out=tmp_path, workers=1, progress=False).ran == 0
    _assert_same_results(tmp_path, reference)


def test_a_directory_of_another_experiment_is_refused(reference):
    with pytest.raises(CampaignError, match="different seed, \\[trial\\]"):
        run_campaign(_config("trial.duration=0.5"), out=reference, workers=1, progress=False)


def test_sigkill_mid_campaign_then_resume_is_bit_identical(reference, tmp_path):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "experiments",
        "run",
        "quick",
        "--workers",
        "2",
        "--out",
        str(out),
        "--no-table",
        *[a for s in QUICK for a in ("--set", s)],
    ]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    try:
        while not list((out / "trials").glob("trial_*.npz")):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no trial finished in 120 s"
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the runner and its worker processes, mid-campaign
        proc.wait()
    done = sorted((out / "trials").glob("trial_*.npz"))
    assert 1 <= len(done) < TRIALS, "the kill must land mid-campaign"
    # A half-written file left by the kill (as a crash inside a write would leave) never counts.
    (out / "trials" / f".tmp-{trial_name(TRIALS - 1)}.npz").write_bytes(b"PK\x03\x04 half")
    report = run_campaign(_config(), out=out, workers=2, progress=False)
    assert report.skipped == len(done) and report.ran == TRIALS - len(done)
    assert not list(out.rglob(".tmp-*"))
    _assert_same_results(out, reference)
    sessions = json.loads((out / "sessions.json").read_text())
    assert sessions[-1]["trials_run"] == TRIALS - len(done)


def test_dask_local_cluster_gives_identical_results(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        report = run_campaign(
            _config(), out=tmp_path, dask=cluster.scheduler_address, progress=False
        )
    assert report.backend == "dask" and report.ran == TRIALS
    _assert_same_results(tmp_path, reference)


def test_a_trial_that_raises_is_recorded_counted_and_skipped_on_rerun(tmp_path, monkeypatch):
    # Stand-in for this infrastructure test only: trial 1 raises, the others are the real trial.
    import stl_cbf.maze.trial as trial_module

    real = trial_module.run_trial
    seed_of_1 = trial_seeds(7, 1)[0]

    def flaky(params, bindings, **kw):
        if params.env_seed == seed_of_1:
            raise RuntimeError("boom in trial 1")
        return real(params, bindings, **kw)

    monkeypatch.setattr(trial_module, "run_trial", flaky)
    config = _config("campaign.trials=2", "trial.duration=0.2")
    report = run_campaign(config, out=tmp_path, workers=1, progress=False)
    assert report.ran == 2 and report.failures == 1
    failure = json.loads((tmp_path / "trials" / f"{trial_name(1)}.failed.json").read_text())
    assert failure["error"]["type"] == "RuntimeError"
    assert "boom in trial 1" in failure["error"]["traceback"]
    summary = write_summary(tmp_path)
    assert summary.errored == 1 and all(row["failures"] >= 1 for row in summary.rows)
    assert run_campaign(config, out=tmp_path, workers=1, progress=False).ran == 0
    monkeypatch.setattr(trial_module, "run_trial", real)
    retried = run_campaign(config, out=tmp_path, workers=1, progress=False, retry_failed=True)
    assert retried.ran == 1 and retried.failures == 0
    assert not (tmp_path / "trials" / f"{trial_name(1)}.failed.json").exists()


def test_a_killed_pool_worker_is_replaced_and_its_trial_redone(reference, tmp_path):
    from experiments.runner import Campaign, _run_processes
    from tests.experiments.helpers import SignalOnceThenRun

    tasks = Campaign(_config(), tmp_path).tasks()
    function = SignalOnceThenRun(tmp_path / "died", signal.SIGKILL)
    outcomes = {o.index: o for o in _run_processes(tasks, 2, function=function)}
    assert (tmp_path / "died").exists()  # a worker really was SIGKILLed
    assert sorted(outcomes) == list(range(TRIALS)) and all(o.ok for o in outcomes.values())
    from stl_cbf.maze.record import TrialRecord

    for k, outcome in outcomes.items():
        path = tmp_path / f"{k}.npz"
        path.write_bytes(outcome.npz)
        expected = TrialRecord.load(reference / "trials" / f"{trial_name(k)}.npz")
        assert differences(TrialRecord.load(path), expected) == []


def test_an_in_process_trial_leaves_the_headless_override_off():
    # A one-worker campaign runs trials in the calling process; the override used for the trial
    # must not leak into later Robotariums (a figure-mode run after a campaign, in one session).
    import rps_shim
    from experiments.worker import TrialTask, execute_trial

    config = quick_config("campaign.trials=1")
    task = TrialTask(0, *trial_seeds(config.campaign.seed, 0), overrides=config.trial.overrides)
    assert not rps_shim.is_headless()
    outcome = execute_trial(task)
    assert outcome.ok, outcome.error
    assert not rps_shim.is_headless()
