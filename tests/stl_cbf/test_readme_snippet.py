"""The README's ~12-line snippet (between the `snippet` markers) runs and prints what it claims."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.stl_cbf._doc_blocks import python_block

README = Path(__file__).resolve().parents[2] / "README.md"


def _snippet() -> str:
    return python_block(README, "snippet")


def test_snippet_is_about_twelve_lines():
    lines = [line for line in _snippet().splitlines() if line.strip()]
    assert len(lines) <= 16


def test_snippet_runs_and_its_comments_are_true(capsys):
    namespace: dict = {}
    exec(compile(_snippet(), str(README), "exec"), namespace)
    out = capsys.readouterr().out
    assert "G[0,4]" in out and "F[4,5]" in out
    # rho: the expert line through the origin with direction (2, 1) passes the obstacle centre
    # (0.5, 0) at distance 0.5 / sqrt(5) (sample t = 2 s, (0.4, 0.2), is the foot), minus 0.15;
    # the goal term is 0.2 (the expert ends on the goal centre), so the min is the obstacle term.
    rho = namespace["spec"].robustness(namespace["expert"], 0)
    assert rho == pytest.approx(0.5 / math.sqrt(5) - 0.15)
    assert namespace["tube"].lipschitz == 1.0
    res = namespace["res"]
    assert res.status.name == "OK"
    # the constraint is active: v solves -2 e_y v sin(1.2) + dh/dt + 2 h = 0 with e = (0, 0.06),
    # dh/dt = 2 * 0.06 * 0.1 (expert velocity (0.2, 0.1)), h = rho^2 - 0.06^2; omega stays 0.
    h = rho**2 - 0.06**2
    v = (2 * 0.06 * 0.1 + 2 * h) / (2 * 0.06 * math.sin(1.2))
    np.testing.assert_allclose(res.u, [v, 0.0], atol=1e-12)
    assert round(v, 2) == 0.14
    assert res.constraint == pytest.approx(0.0, abs=1e-15)
