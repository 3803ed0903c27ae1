"""docs/scenarios.md's scenario (between the `scenario` markers) runs and prints what it says."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.stl_cbf._doc_blocks import python_block

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "scenarios.md"


def _code() -> str:
    return python_block(PAGE, "scenario")


def test_scenario_is_about_thirty_lines():
    assert len([line for line in _code().splitlines() if line.strip()]) <= 32


def test_scenario_runs_on_the_shim_and_meets_its_spec(tmp_path):
    """Its own process (it installs the rps alias), from the repository root as the page says.

    The robot starts on its straight reference, heading along it: d = s_dot, v = 0.05 m/s,
    omega = 0, so it moves with the demonstration and the last sample (303 dt = 9.999 s) is
    0.05 * 0.001 m short of the disc's centre: rho = 0.1 - 5e-5 (docs/scenarios.md).
    """
    script = tmp_path / "scenario.py"
    script.write_text(_code(), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "No errors or warnings in your simulation!" in run.stdout
    last = run.stdout.strip().splitlines()[-1]
    counts, rho = last.rsplit(" ", 1)
    assert counts == "{'collisions': 0, 'boundary': 0, 'actuator': 0}"
    assert float(rho) == pytest.approx(0.1 - 5e-5, abs=1e-9)
