"""Fixtures for the shim tests: a fresh, seeded shim generator and no headless leakage."""

from __future__ import annotations

import pytest

import rps_shim
from rps_shim import _config


@pytest.fixture(autouse=True)
def _seeded_shim(monkeypatch):
    """Every test starts from ``rps_shim.seed(0)`` and with the headless override off."""
    rps_shim.seed(0)
    monkeypatch.delenv(_config.HEADLESS_ENV, raising=False)
    monkeypatch.setattr(_config, "_headless", False)
    yield
