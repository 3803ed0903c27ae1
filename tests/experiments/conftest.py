"""The reference quick campaign (real trials), run once per test session and shared."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.runner import run_campaign
from tests.experiments.helpers import TRIALS, quick_config


@pytest.fixture(scope="session")
def reference(tmp_path_factory) -> Path:
    """The quick campaign, one worker (in this process), uninterrupted."""
    out = tmp_path_factory.mktemp("reference")
    report = run_campaign(quick_config(), out=out, workers=1, progress=False)
    assert report.ran == TRIALS and report.backend == "serial"
    failed = sorted(p.read_text()[:2000] for p in (out / "trials").glob("*.failed.json"))
    assert not failed, failed[0]
    return out
