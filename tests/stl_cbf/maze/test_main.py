"""main.py, the Robotarium script: a short headless run through ``main(argv)``."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

from stl_cbf.maze.record import STEP_FIELDS, TrialRecord


@pytest.fixture(scope="module")
def main_module():
    """Import main.py (it installs the rps alias when rps is missing) and undo the alias after."""
    import rps_shim

    module = importlib.import_module("main")
    yield module
    rps_shim.uninstall_rps_alias()


def test_headless_run_writes_the_record(main_module, tmp_path, capsys):
    out = tmp_path / "trial.npy"
    status = main_module.main(
        ["--headless", "--duration", "8", "--seed", "2", "--skip-init", "--out", str(out)]
    )
    printed = capsys.readouterr().out
    assert status == 0
    assert "No errors or warnings in your simulation!" in printed
    assert f"record saved to {out}" in printed
    arr = np.load(out, allow_pickle=False)  # the documented layout: one row per step
    assert set(arr.dtype.names) == {*STEP_FIELDS, "metadata_json"}
    meta = json.loads(b"".join(arr["metadata_json"]))
    assert meta["params"]["env_seed"] == 2 and meta["params"]["show_figure"] is False
    assert meta["robotarium"] == {"collisions": 0, "boundary": 0, "actuator": 0}
    rec = TrialRecord.load(out)
    assert len(rec) == arr.shape[0] < 242  # fewer than 8 s of 0.033 s steps: the goal came
    assert rec.poses.shape[1:] == (3, 5) and rec.query[0]
    # seed 2 reaches its goal, then a home cell, in about 5.3 s (checked by running it)
    assert meta["goal_reached"] and meta["basing_time"] is not None


def test_flags_are_documented(main_module):
    """Every command-line flag appears in the module docstring."""
    parser_flags = ["--headless", "--seed", "--duration", "--backend", "--mode", "--basing"]
    parser_flags += ["--basing-time", "--skip-init", "--out"]
    for flag in parser_flags:
        assert flag in main_module.__doc__, flag
    args = main_module.parse_args([])
    assert (args.headless, args.seed, args.duration, args.backend) == (
        False,
        0,
        60.0,
        "closed_form",
    )
