"""The unicycle tracking law (stl_cbf/tracking.py): hand-computed inputs, exact decay, checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import LyapunovTracker, ScenarioError

# (x, s, s_dot, expected (v, omega)) with gain 2, heading gain 4, d_ref 0.02, each from
# d = s_dot - 2 (x - s), v = h(theta)^T d, omega = 4 wrap(atan2(d) - theta) min(1, |d| / 0.02).
HAND_CASES = [
    # on the reference, aligned, moving at 0.1 m/s: d = (0.1, 0), pure feed-forward
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.1, 0.0)),
    # resting reference 1 m ahead: d = (2, 0) along the heading
    ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, 0.0)),
    # heading +y, reference 1 m to the right moving +y at 0.1: d = (2, 0.1), v = 0.1,
    # omega = 4 (atan2(0.1, 2) - pi/2)
    (
        (0.0, 0.0, math.pi / 2),
        (1.0, 0.0, math.pi / 2),
        (0.0, 0.1, 0.0),
        (0.1, 4 * (math.atan2(0.1, 2.0) - math.pi / 2)),
    ),
    # reference exactly behind: d = (-2, 0), v = -2, wrap(pi) = -pi: turn at -4 pi (never 0)
    ((0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (-2.0, -4 * math.pi)),
    # small d = (0, 0.01) (|d| = d_ref / 2), reference heading 0 = theta:
    # v = 0, omega = 4 (0.5 (pi / 2) + 0.5 * 0) = pi
    ((0.0, 0.0, 0.0), (0.0, 0.005, 0.0), (0.0, 0.0, 0.0), (0.0, math.pi)),
    # the same with reference heading -1: omega = 4 (0.5 (pi / 2) + 0.5 (-1)) = pi - 2
    ((0.0, 0.0, 0.0), (0.0, 0.005, -1.0), (0.0, 0.0, 0.0), (0.0, math.pi - 2.0)),
]


@pytest.mark.parametrize(("x", "s", "s_dot", "expected"), HAND_CASES)
def test_hand_computed_inputs(x, s, s_dot, expected):
    v, omega = LyapunovTracker(gain=2.0, heading_gain=4.0, d_ref=0.02).command(x, s, s_dot)
    assert v == pytest.approx(expected[0], abs=1e-12)
    assert omega == pytest.approx(expected[1], abs=1e-12)


@given(
    theta=st.floats(-math.pi, math.pi),
    px=st.floats(-1.5, 1.5),
    py=st.floats(-0.9, 0.9),
)
def test_robot_on_a_resting_reference_with_its_heading_stays_still(theta, px, py):
    """A robot on its resting reference with the reference's heading gets u_v = 0 exactly."""
    v, omega = LyapunovTracker().command((px, py, theta), (px, py, theta), (0.0, 0.0, 0.0))
    assert (v, omega) == (0.0, 0.0)


def test_resting_reference_turns_the_robot_in_place_to_its_heading():
    # d = 0: v = 0, omega = 4 wrap(s_theta - theta) = 4 (1.0 - 0.25)
    v, omega = LyapunovTracker().command((0.3, 0.2, 0.25), (0.3, 0.2, 1.0), (0.0, 0.0, 0.0))
    assert v == 0.0 and omega == pytest.approx(3.0)


@given(theta=st.floats(-math.pi, math.pi), ex=st.floats(-1, 1), ey=st.floats(-1, 1))
def test_speed_is_the_part_of_d_along_the_heading(theta, ex, ey):
    tracker = LyapunovTracker()
    x, s, s_dot = (ex, ey, theta), (0.0, 0.0, 0.0), (0.05, -0.02, 0.0)
    dx, dy = tracker.desired_velocity(x, s, s_dot)
    v, omega = tracker.command(x, s, s_dot)
    assert v == pytest.approx(math.cos(theta) * dx + math.sin(theta) * dy, abs=1e-12)
    assert abs(omega) <= 4.0 * math.pi + 1e-12


def _rk4(f, x, dt):
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("heading", [0.0, 1.0, -2.5])
def test_lyapunov_decays_at_exactly_rate_two_when_heading_along_d(heading):
    """A straight reference ahead of an aligned robot: d stays along the heading, so
    V(t) = V(0) exp(-2 t) exactly (module docstring)."""
    tracker = LyapunovTracker(gain=2.0)
    speed = 0.15
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])

    def reference(t):
        return np.array([0.0, 0.0, heading]) + (0.2 + speed * t) * direction, speed * direction

    def closed_loop(z):  # z = (px, py, theta, t)
        s, s_dot = reference(z[3])
        v, omega = tracker.command(z[:3], s, s_dot)
        return np.array([v * math.cos(z[2]), v * math.sin(z[2]), omega, 1.0])

    z = np.array([0.0, 0.0, heading, 0.0])
    v0 = tracker.lyapunov(z[:3], reference(0.0)[0])
    dt = 1e-3
    for _ in range(1500):  # 1.5 s
        z = _rk4(closed_loop, z, dt)
    v_end = tracker.lyapunov(z[:3], reference(z[3])[0])
    assert v0 == pytest.approx(0.2)
    assert v_end == pytest.approx(0.2 * math.exp(-2.0 * 1.5), rel=1e-6)


def test_array_call_matches_command():
    tracker = LyapunovTracker()
    x, s, s_dot = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.1, -1.0]), np.array([0.1, -0.1, 0])
    np.testing.assert_array_equal(tracker(x, s, s_dot), np.array(tracker.command(x, s, s_dot)))


@pytest.mark.parametrize(
    "kwargs", [{"gain": 0.0}, {"heading_gain": -0.1}, {"gain": math.nan}, {"d_ref": True}]
)
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ScenarioError, match="must be a finite number > 0"):
        LyapunovTracker(**kwargs)


def test_the_patrol_robots_cases_by_hand():
    """The two cases the patrol's own copy of the law was tested on, now on the library's."""
    tracker = LyapunovTracker(gain=2.0, heading_gain=4.0)
    # on a resting reference 0.1 m ahead: d = -2 (x - s) = (0.2, 0), v = 0.2, no turn
    assert tracker.command(np.zeros(3), np.array([0.1, 0.0, 0.0]), np.zeros(3)) == (
        pytest.approx(0.2),
        0.0,
    )
    # on the reference, facing +y, reference heading 0: v = 0, omega = 4 wrap(0 - pi/2) = -2 pi
    v, omega = tracker.command(np.array([0.0, 0.0, math.pi / 2]), np.zeros(3), np.zeros(3))
    assert v == 0.0 and omega == pytest.approx(-2 * math.pi)


@settings(max_examples=200, deadline=None)
@given(
    px=st.floats(-1.5, 1.5),
    py=st.floats(-0.9, 0.9),
    theta=st.floats(-math.pi, math.pi),
    sx=st.floats(-1.5, 1.5),
    sy=st.floats(-0.9, 0.9),
    vx=st.floats(-0.2, 0.2),
    vy=st.floats(-0.2, 0.2),
)
def test_lyapunov_rate_is_the_projection_and_exactly_minus_two_v_when_aligned(
    px, py, theta, sx, sy, vx, vy
):
    """Along the unicycle (Eq. (22): p_dot = v h(theta)) under u_v, with
    e = p - s and V = ||e||: dV/dt = e^T (v h - ds/dt) / V = e^T (h h^T d - ds/dt) / V (module
    docstring); with the heading along d, v h = d, so dV/dt = e^T (-gain e) / V = -2 V exactly
    (Section V's dV/dt = -2 V)."""
    tracker = LyapunovTracker()
    s, s_dot = (sx, sy, 0.0), (vx, vy, 0.0)
    e = np.array([px - sx, py - sy])
    V = float(np.hypot(*e))
    if V < 1e-3:  # V is not differentiable at e = 0
        return
    ref_rate = np.array([vx, vy])
    d = np.array(tracker.desired_velocity((px, py, theta), s, s_dot))
    v, _ = tracker.command((px, py, theta), s, s_dot)
    h = np.array([math.cos(theta), math.sin(theta)])
    v_dot = float(e @ (v * h - ref_rate)) / V
    assert v_dot == pytest.approx(float(e @ (h * (h @ d) - ref_rate)) / V, abs=1e-12)
    aligned = math.atan2(d[1], d[0])
    v_al, _ = tracker.command((px, py, aligned), s, s_dot)
    h_al = np.array([math.cos(aligned), math.sin(aligned)])
    assert float(e @ (v_al * h_al - ref_rate)) / V == pytest.approx(-2.0 * V, abs=1e-9)


@pytest.mark.parametrize(
    ("name", "bad", "match"),
    [
        ("x", [0.0, 0.0], r"x must be 3 finite numbers .*shape \(2,\)"),
        ("s", [0.0, math.nan, 0.0], r"s must be 3 finite numbers"),
        ("s_dot", "fast", r"s_dot must be 3 numbers"),
        ("x", np.zeros((3, 4)), r"(?s)x must be 3 finite numbers .*shape \(3, 4\).*poses\[:, i\]"),
    ],
)
def test_the_checked_call_names_the_bad_argument(name, bad, match):
    args = {"x": np.zeros(3), "s": np.zeros(3), "s_dot": np.zeros(3), name: bad}
    with pytest.raises(ScenarioError, match=match):
        LyapunovTracker()(args["x"], args["s"], args["s_dot"])


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.array([0.1 + 1e-3j, 0.0, 0.0]), r"x must be 3 numbers .*real dtype.*dtype complex128"),
        (np.array([True, False, True]), r"x must be 3 numbers .*real dtype.*dtype bool"),
        ([True, False, True], r"x must be 3 numbers .*real dtype"),
        ([1j, 0, 0], r"x must be 3 numbers .*real dtype"),
    ],
)
def test_the_checked_call_refuses_complex_and_bool(bad, match):
    """numpy would drop the imaginary part (with only a ComplexWarning) or read bools as 0/1."""
    with pytest.raises(ScenarioError, match=match):
        LyapunovTracker()(bad, np.zeros(3), np.zeros(3))
