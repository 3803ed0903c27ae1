"""Fixtures for the shim tests: a fresh, seeded shim generator, no headless leakage, and the real
rps 2.1.0 for the cross-checks.

The reference rps is found at ``$RPS_PATH`` (CI: ``RPS_PATH=../shared/reference/rps-2.1.0``, as
.ci/run exports it); relative paths are taken from the working directory, then from the
repository root. Without ``RPS_PATH`` the folder ``../shared/reference/rps-2.1.0`` beside the
repository is used if it is there; otherwise the cross-checks skip, except in CI (``CI`` or
``HYPOTHESIS_PROFILE=ci`` set, as .ci/run sets it), where they fail. ``RPS_PATH`` set to a folder
without ``rps/robotarium.py`` fails every cross-check (a CI misconfiguration must not pass as a
skip).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import rps_shim
from rps_shim import _config

ROOT = Path(__file__).resolve().parents[2]
BESIDE = ROOT.parent / "shared" / "reference" / "rps-2.1.0"


def rps_reference() -> tuple[Path | None, str]:
    """``(folder holding rps/, "")``, or ``(None, why)`` when there is none to use."""
    env = os.environ.get("RPS_PATH", "").strip()
    if env:
        for base in (Path.cwd(), ROOT):
            folder = (base / env).resolve()
            if (folder / "rps" / "robotarium.py").is_file():
                return folder, ""
        return None, (
            f"RPS_PATH={env!r} holds no rps/robotarium.py (looked under {Path.cwd()} and {ROOT}); "
            "point it at the unmodified rps 2.1.0 source (a clone of "
            "github.com/robotarium/robotarium_python_simulator at b23069e)"
        )
    if (BESIDE / "rps" / "robotarium.py").is_file():
        return BESIDE, ""
    return None, ""


@pytest.fixture(scope="session")
def rps_root() -> Path:
    """The folder holding the real ``rps`` package (see the module docstring)."""
    folder, problem = rps_reference()
    if problem:
        pytest.fail(problem)
    if folder is None:
        message = "no rps 2.1.0 reference: set RPS_PATH (CI sets it)"
        if os.environ.get("CI") or os.environ.get("HYPOTHESIS_PROFILE") == "ci":
            pytest.fail(message)  # in CI a missing reference must not pass as a skip
        pytest.skip(message)
    return folder


@pytest.fixture(autouse=True)
def _seeded_shim(monkeypatch):
    """Every test starts from ``rps_shim.seed(0)`` and with the headless override off."""
    rps_shim.seed(0)
    monkeypatch.delenv(_config.HEADLESS_ENV, raising=False)
    monkeypatch.setattr(_config, "_headless", False)
    monkeypatch.setattr(_config, "_keep_figures", False)
    yield
