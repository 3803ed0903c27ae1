"""The initialization phase: charger poses, the drive to the initial conditions, the messages."""

from __future__ import annotations

import numpy as np
import pytest

import rps_shim
from rps_shim.robotarium import Robotarium
from rps_shim.utilities.misc import generate_initial_poses, generate_random_poses


def heading_error(a, b):
    return np.abs(np.arctan2(np.sin(a - b), np.cos(a - b)))


@pytest.mark.parametrize(("seed", "n"), [(0, 1), (1, 3), (2, 5), (3, 7), (4, 10)])
def test_initialization_reaches_5cm_and_0_2rad(capsys, seed, n):
    rps_shim.seed(seed)
    ic = generate_random_poses(n, spacing=0.5, width=2.75, height=1.75)
    r = Robotarium(number_of_robots=n, initial_conditions=ic, sim_in_real_time=False)
    x = r.get_poses()
    # rps tests convergence on the pose before the last step; one more step of ≤ 0.2 m/s ×
    # 0.033 s and ≤ 3.64 rad/s × 0.033 s can move a robot by ≤ 6.6 mm / 0.12 rad, but converged
    # robots are commanded zero, so the final pose is within the tolerance itself.
    assert np.all(np.hypot(x[0] - ic[0], x[1] - ic[1]) <= 0.05)
    assert np.all(heading_error(x[2], ic[2]) <= 0.2)
    out = capsys.readouterr().out
    assert out == (
        f"Initializing {n} robots to initial conditions...\n"
        "At initial conditions... Starting Experiment\n"
    )
    assert r._iteration > 0 and r.initializing is False
    assert r._errors == {}


def test_robots_start_on_the_chargers():
    # Charger slots: x on an 11-point linspace over ±(3.2 − 0.11)/2, y = ±(2 − 0.11)/2,
    # heading +π/2 on the lower wall and −π/2 on the upper one.
    poses = generate_initial_poses(22, width=3.2 - 0.11, height=2 - 0.11)
    xs = np.linspace(-1.545, 1.545, 11)
    assert sorted(map(tuple, np.round(poses.T, 12))) == sorted(
        (round(x, 12), round(y, 12), round(np.pi / 2 if y < 0 else -np.pi / 2, 12))
        for x in xs
        for y in (-0.945, 0.945)
    )


def test_initialization_starts_from_chargers_and_counts_its_steps(monkeypatch):
    seen = {}
    original = Robotarium.initialize

    def spy(self, initial_conditions):
        seen["start"] = self._poses.copy()
        original(self, initial_conditions)

    monkeypatch.setattr(Robotarium, "initialize", spy)
    r = Robotarium(number_of_robots=3, sim_in_real_time=False)
    assert np.allclose(np.abs(seen["start"][1]), 0.945)
    assert np.allclose(np.abs(seen["start"][2]), np.pi / 2)
    assert r._iteration > 10


def test_random_initial_conditions_cannot_fit_20_robots():
    with pytest.raises(AssertionError, match=r"Cannot fit 20 poses with spacing 0\.50 m"):
        Robotarium(number_of_robots=20, sim_in_real_time=False)
