"""The Lyapunov tracker u_v (stl_cbf/maze/tracking.py): hand-computed inputs and the exact decay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.tracking import LyapunovTracker

# (x, s, s_dot, offset, expected (v, omega)); each worked out by hand from
# u = M(theta)^-1 (s_dot_xy - 2 (p - p*)), p = x + l h(theta), p* = s + l h(s_theta).
HAND_CASES = [
    # on the reference, aligned, moving at 0.1 m/s: pure feed-forward, e = 0
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), 0.1, (0.1, 0.0)),
    # resting reference 1 m ahead (robot heading used for p*): e = (-1, 0), dp/dt = (2, 0)
    ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1, (2.0, 0.0)),
    # heading +y, reference 1 m to the right heading +y at 0.1 m/s: p = (0, 0.1), p* = (1, 0.1),
    # e = (-1, 0), a = (2, 0.1): v = cos*2 + sin*0.1 = 0.1, omega = (cos*0.1 - sin*2)/0.1 = -20
    ((0.0, 0.0, math.pi / 2), (1.0, 0.0, math.pi / 2), (0.0, 0.1, 0.0), 0.1, (0.1, -20.0)),
    # heading 0, reference 0.5 m to the left (+y) at rest, l = 0.25: e = (0, -0.5), a = (0, 1):
    # v = 0, omega = 1 / 0.25 = 4
    ((0.0, 0.0, 0.0), (0.0, 0.5, 1.0), (0.0, 0.0, 0.0), 0.25, (0.0, 4.0)),
]


@pytest.mark.parametrize(("x", "s", "s_dot", "offset", "expected"), HAND_CASES)
def test_hand_computed_inputs(x, s, s_dot, offset, expected):
    v, omega = LyapunovTracker(gain=2.0, offset=offset).command(x, s, s_dot)
    assert v == pytest.approx(expected[0], abs=1e-12)
    assert omega == pytest.approx(expected[1], abs=1e-12)


@given(
    theta=st.floats(-math.pi, math.pi),
    px=st.floats(-1.5, 1.5),
    py=st.floats(-0.9, 0.9),
)
def test_robot_on_a_resting_reference_stays_still(theta, px, py):
    """A robot on its resting reference (any reference heading) gets u_v = 0 exactly."""
    v, omega = LyapunovTracker().command((px, py, theta), (px, py, 2.0), (0.0, 0.0, 0.0))
    assert (v, omega) == (0.0, 0.0)


def _rk4(f, x, dt):
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("heading", [0.0, 1.0, -2.5])
def test_lyapunov_decays_at_exactly_rate_two(heading):
    """Closed loop with a straight reference (constant s_theta): V_p(t) = V_p(0) exp(-2 t).

    Theory: de/dt = -2 e for e = p - p*, so V_p = ||e|| decays at rate 2 (module docstring).
    """
    tracker = LyapunovTracker(gain=2.0, offset=0.1)
    speed = 0.15
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])

    def reference(t):
        return np.array([0.2, -0.1, heading]) + speed * t * direction, speed * direction

    def closed_loop(z):  # z = (px, py, theta, t)
        s, s_dot = reference(z[3])
        v, omega = tracker.command(z[:3], s, s_dot)
        return np.array([v * math.cos(z[2]), v * math.sin(z[2]), omega, 1.0])

    z = np.array([0.0, 0.0, 0.3, 0.0])
    v0 = tracker.lyapunov(z[:3], *reference(0.0))
    dt = 1e-3
    for _ in range(1500):  # 1.5 s
        z = _rk4(closed_loop, z, dt)
    v_end = tracker.lyapunov(z[:3], *reference(z[3]))
    assert v_end == pytest.approx(v0 * math.exp(-2.0 * 1.5), rel=1e-6)


def test_array_call_matches_command():
    tracker = LyapunovTracker(offset=0.05)
    x, s, s_dot = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.1, -1.0]), np.array([0.1, -0.1, 0])
    np.testing.assert_array_equal(tracker(x, s, s_dot), np.array(tracker.command(x, s, s_dot)))


@pytest.mark.parametrize("kwargs", [{"gain": 0.0}, {"offset": -0.1}, {"gain": math.nan}])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ScenarioError, match="must be a finite number > 0"):
        LyapunovTracker(**kwargs)
