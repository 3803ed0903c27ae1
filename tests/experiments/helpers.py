"""Shared settings of the experiments tests: the quick config with very short trials."""

from __future__ import annotations

from pathlib import Path

from experiments.config import load_config

ROOT = Path(__file__).resolve().parents[2]
TRIALS = 4
# Very short trials keep the suite fast; the pipeline is the same as paper_fig3's.
QUICK = ["trial.duration=1.0", f"campaign.trials={TRIALS}"]


def quick_config(*extra: str):
    """The shipped quick config with the test overrides (and ``extra`` ones) applied."""
    return load_config("quick", [*QUICK, *extra])
