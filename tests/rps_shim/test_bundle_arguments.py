"""``python -m rps_shim bundle`` argument checks: a bad value is one line, exit status 2, and
nothing is written (the limits: 1-20 robots and up to 900 s, the Robotarium user guide)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rps_shim.bundle import BundleUsageError, build_bundle, main

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--robots", "-1"], "--robots -1: the Robotarium runs 1 to 20 robots"),
        (["--robots", "0"], "--robots 0: the Robotarium runs 1 to 20 robots"),
        (["--robots", "21"], "--robots 21: the Robotarium runs 1 to 20 robots"),
        (["--duration", "nan"], "--duration nan: must be a number of seconds in (0, 900]"),
        (["--duration", "inf"], "--duration inf: must be a number of seconds in (0, 900]"),
        (["--duration", "-5"], "--duration -5.0: must be a number of seconds in (0, 900]"),
        (["--duration", "901"], "--duration 901.0: must be a number of seconds in (0, 900]"),
        (["--include", "no_such_file.npy"], "--include no_such_file.npy: does not exist"),
        (["--include", "stl_cbf"], "--include stl_cbf: is a folder"),
    ],
)
def test_a_bad_argument_is_one_line_exit_2_and_writes_nothing(
    args, fragment, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(ROOT)  # the --include paths are relative to the repository
    out = tmp_path / "upload"
    assert main([str(ROOT / "main.py"), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bundle: error: {fragment}") and err.count("\n") == 1, err
    assert not out.exists()


def test_the_api_refuses_nan_before_it_reaches_the_manifest(tmp_path):
    with pytest.raises(BundleUsageError, match="--duration nan"):
        build_bundle(ROOT / "main.py", tmp_path / "upload", duration=math.nan)
    assert not (tmp_path / "upload").exists()


def test_the_limits_themselves_are_accepted(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    manifest = build_bundle(ROOT / "main.py", tmp_path / "upload", robots=20, duration=900.0)
    assert manifest["number_of_robots"] == 20 and manifest["declared_duration"] == 900.0
