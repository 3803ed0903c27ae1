"""TrialRecord (stl_cbf/maze/record.py): layout, .npy and .npz round trips, atomic writes."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.record import HELD, STEP_FIELDS, TrialRecord


def _filled(k: int = 7, n: int = 5, seed: int = 0) -> TrialRecord:
    rng = np.random.default_rng(seed)
    rec = TrialRecord.empty(k, n)
    for name, (_, dtype) in STEP_FIELDS.items():
        arr = getattr(rec, name)
        if dtype == "f8":
            arr[...] = rng.normal(size=arr.shape)
        elif dtype == "?":
            arr[...] = rng.random(arr.shape) < 0.5
        else:
            arr[...] = rng.integers(-1, 4, size=arr.shape)
    rec.rho[::2] = np.nan  # rho is NaN on non-query steps
    rec.metadata = {
        "params": {"env_seed": 3, "basing": "on_goal"},
        "goal_reached": True,
        "goal_time": 12.5,
        "robotarium_errors": {"collisions": 0, "boundary": 0, "actuator": 0},
        "note": "x" * 1000,  # longer than K * 64 bytes: forces wider metadata chunks
    }
    return rec


def _assert_equal(a: TrialRecord, b: TrialRecord) -> None:
    for name in STEP_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert getattr(a, name).dtype == getattr(b, name).dtype, name
    assert a.metadata == b.metadata


def test_empty_record_fill_values():
    rec = TrialRecord.empty(3, 5)
    assert len(rec) == 3 and rec.n_robots == 5
    assert rec.poses.shape == (3, 3, 5) and rec.commands.shape == (3, 2, 5)
    assert np.isnan(rec.h).all() and np.isnan(rec.rho).all()
    assert (rec.filter_status == HELD).all() and rec.filter_status.dtype == np.int8
    assert not rec.query.any() and not rec.basing.any()


@pytest.mark.parametrize("suffix", [".npy", ".npz"])
def test_round_trip(tmp_path, suffix):
    rec = _filled()
    path = tmp_path / f"trial{suffix}"
    (rec.save_npy if suffix == ".npy" else rec.save_npz)(path)
    _assert_equal(rec, TrialRecord.load(path))


def test_npy_is_one_structured_row_per_step_without_pickle(tmp_path):
    rec = _filled(k=4)
    path = rec.save_npy(tmp_path / "trial.npy")
    arr = np.load(path, allow_pickle=False)
    assert arr.shape == (4,)
    assert set(arr.dtype.names) == {*STEP_FIELDS, "metadata_json"}
    assert arr["poses"].shape == (4, 3, 5)
    np.testing.assert_array_equal(arr["t"], rec.t)
    assert json.loads(b"".join(arr["metadata_json"])) == rec.metadata


def test_load_tells_format_by_content_not_name(tmp_path):
    rec = _filled(k=2)
    rec.save_npz(tmp_path / "a.npz")
    os.replace(tmp_path / "a.npz", tmp_path / "renamed.bin")
    _assert_equal(rec, TrialRecord.load(tmp_path / "renamed.bin"))


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    rec = _filled(k=2)
    path = rec.save_npy(tmp_path / "trial.npy")
    before = path.read_bytes()
    rec.metadata = {"bad": object()}  # not JSON-serializable: the write fails
    with pytest.raises(TypeError):
        rec.save_npy(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.npy"]  # no temp file left


def test_truncate_keeps_prefix():
    rec = _filled(k=6)
    t = rec.t.copy()
    rec.truncate(4)
    assert len(rec) == 4 and rec.poses.shape == (4, 3, 5)
    np.testing.assert_array_equal(rec.t, t[:4])


def test_bad_shapes_raise():
    rec = TrialRecord.empty(3, 5)
    arrays = {name: getattr(rec, name) for name in STEP_FIELDS}
    arrays["h"] = np.zeros(4)
    with pytest.raises(ScenarioError, match=r"TrialRecord.h must have shape \(3,\)"):
        TrialRecord(**arrays)
    with pytest.raises(ScenarioError, match="empty TrialRecord"):
        TrialRecord.empty(0, 5).save_npy("/nonexistent/never-written.npy")


def test_load_rejects_foreign_files(tmp_path):
    np.save(tmp_path / "plain.npy", np.zeros(3))
    with pytest.raises(ScenarioError, match="not a TrialRecord"):
        TrialRecord.load(tmp_path / "plain.npy")
    np.savez(tmp_path / "plain.npz", a=np.zeros(3))
    with pytest.raises(ScenarioError, match="not a TrialRecord"):
        TrialRecord.load(tmp_path / "plain.npz")
