"""Patrol records (file round trip, verdicts by hand) and whole trials in the shim (seeded)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import stat

import numpy as np
import pytest

import rps_shim
import rps_shim.robotarium
from stl_cbf import ScenarioError
from stl_cbf.patrol.parameters import PatrolParameters
from stl_cbf.patrol.record import PatrolRecord
from stl_cbf.patrol.trial import feasible_instance, run_patrol_trial


def small_record() -> PatrolRecord:
    record = PatrolRecord.empty(3, 2)
    record.t[:] = [0.0, 0.033, 0.066]
    record.poses[:] = 0.0
    record.h[:] = [[0.01, 0.01], [0.004, 0.002], [0.001, 0.003]]
    record.min_distance[:] = [0.5, 0.4, 0.45]
    record.metadata.update(
        {
            "executed_rho": [0.05, 0.02],
            "final_h": [0.002, -1e-6],
            "robotarium": {"collisions": 0, "boundary": 0, "actuator": 0},
        }
    )
    return record


def test_verdicts_by_hand(tmp_path):
    record = small_record()
    v = record.verdicts()
    # post-step h: rows 1-2 and the final h; -1e-6 fails h >= 0; rho 0.02 >= 0 passes
    assert v["spec_ok"] and not v["h_ok"] and v["no_events"]
    assert v["min_h"] == -1e-6 and v["min_rho"] == 0.02 and v["min_distance"] == 0.4
    record.h_outgoing[1, 0] = -0.5  # a re-plan's outgoing tube is judged too
    assert record.verdicts()["min_h"] == -0.5
    path = record.save_npz(tmp_path / "r.npz")
    loaded = PatrolRecord.load(path)
    assert loaded.metadata == record.metadata
    for name in ("t", "poses", "h", "h_outgoing", "min_distance", "status", "replan"):
        assert np.array_equal(getattr(loaded, name), getattr(record, name), equal_nan=True)


def test_a_maze_file_is_not_a_patrol_record(tmp_path):
    np.savez(tmp_path / "x.npz", t=np.zeros(2))
    with pytest.raises(ScenarioError, match="not a patrol record"):
        PatrolRecord.load(tmp_path / "x.npz")


def run(seed: int, **changes) -> PatrolRecord:
    params = PatrolParameters(instance_seed=seed, skip_initialization=True, **changes)
    with (
        rps_shim.headless(True),
        rps_shim.rng_scope(seed),
        contextlib.redirect_stdout(io.StringIO()),
    ):
        return run_patrol_trial(params, rps_shim.robotarium)


def test_a_trial_in_the_shim_meets_every_criterion_and_is_bit_identical():
    a, b = run(3), run(3)
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.commands, b.commands)
    v = a.verdicts()
    assert v["spec_ok"] and v["h_ok"] and v["no_events"], v
    assert a.metadata["robotarium"] == {"collisions": 0, "boundary": 0, "actuator": 0}
    assert len(a.metadata["executed_rho"]) == 4 and a.metadata["rps"] == "rps_shim"
    # the defaults plan at the poses (plan_requested_starts off), every pair 0.3 m apart
    step0 = a.metadata["step0_plan"]
    assert step0["led_in"] is False and step0["closest_pair"] >= 0.3


def test_crowded_instances_run_safely():
    # 6 robots: the generator keeps draws whose demonstrations may meet (strict_separation off);
    # whatever the specs do, the barriers keep the robots from colliding
    record = run(1, n_robots=6, n_discs=2, strict_separation=False, window_b=(20.0, 24.0))
    assert record.verdicts()["collisions"] == 0 and record.verdicts()["actuator"] == 0


def test_feasible_instance_retries_draws():
    instance, attempt = feasible_instance(PatrolParameters(instance_seed=0))
    assert instance.n_robots == 4 and attempt >= 0
    assert feasible_instance(PatrolParameters(instance_seed=0)) == (instance, attempt)


def test_npy_record_round_trips(tmp_path):
    # patrol.py's .npy: one 0-d structured array; every field and the metadata come back
    record = run(3)
    path = record.save_npy(tmp_path / "r.npy")
    back = PatrolRecord.load(path)
    for name in ("t", "poses", "commands", "h", "status", "replan", "rho", "min_distance"):
        assert np.array_equal(getattr(back, name), getattr(record, name), equal_nan=True), name
    assert back.metadata == json.loads(json.dumps(record.metadata))
    assert back.verdicts() == record.verdicts()


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_records_get_the_usual_permissions(tmp_path, umask):
    # a file created by open() gets 0o666 & ~umask: 0o644 for umask 022, 0o600 for 077
    record = small_record()
    old = os.umask(umask)
    try:
        paths = [record.save_npz(tmp_path / "r.npz"), record.save_npy(tmp_path / "r.npy")]
    finally:
        os.umask(old)
    for path in paths:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path
