"""Moving obstacles between queries (docs/guarantee.md §3): the two ways to keep OA > 0."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from stl_cbf.errors import ScenarioError
from stl_cbf.obstacle_motion import (
    freeze_radius,
    grown_margin,
    keeps_clear,
    reach,
    retreat_half_angle,
)

DT, PERIOD, MARGIN = 0.033, 0.25, 0.18  # rps TIME_STEP; Section V's re-query period and 0.18 m
N = 8  # held steps per tube (7 * 0.033 < 0.25 <= 8 * 0.033)
V_EGO = 0.198  # the maze's largest |v| (0.99 of the wheel cap)


def test_margins_with_the_maze_numbers():
    assert reach(0.2, PERIOD, DT) == pytest.approx(0.2 * N * DT)  # 5.28 cm
    assert grown_margin(MARGIN, 0.2, PERIOD, DT) == pytest.approx(0.2328)
    assert grown_margin(MARGIN, 0.05, PERIOD, DT) == pytest.approx(0.1932)
    assert freeze_radius(MARGIN, V_EGO, 0.2, PERIOD, DT) == pytest.approx(0.18 + 0.398 * 0.264)
    # the cone at rule 4's 0.2 m stop radius: arccos(0.0523 / 0.2) = 74.8 deg
    assert math.degrees(retreat_half_angle(0.2, V_EGO * N * DT)) == pytest.approx(74.84, abs=0.01)
    assert retreat_half_angle(0.05, 0.06) == 0.0
    with pytest.raises(ScenarioError, match="speed"):
        grown_margin(MARGIN, -0.1, PERIOD, DT)
    with pytest.raises(ScenarioError, match="distance = 0"):
        retreat_half_angle(0.0, 0.01)


def _unit(angle):
    return np.array([math.cos(angle), math.sin(angle)])


@given(
    st.floats(0.0, 0.2),  # v_o
    st.lists(st.floats(-math.pi, math.pi), min_size=N, max_size=N),  # obstacle headings
    st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N),  # obstacle speeds / v_o
    st.floats(0.0, 2 * math.pi),  # direction of the ego from the frozen obstacle
    st.floats(0.0, 0.3),  # extra distance beyond the grown margin
)
def test_grown_margin_keeps_the_true_clearance(v_o, headings, speeds, phi, extra):
    # (a): the tube keeps ||x(t) - o(t_r)|| >= m'; the obstacle then moves N Euler steps.
    o_r = np.zeros(2)
    m_grown = grown_margin(MARGIN, v_o, PERIOD, DT)
    x = o_r + (m_grown + extra) * _unit(phi)  # any post-step ego position the tube allows
    o = o_r.copy()
    for heading, fraction in zip(headings, speeds, strict=True):
        o = o + DT * v_o * fraction * _unit(heading)
        assert np.linalg.norm(x - o) >= MARGIN - 1e-12


#: hypothesis's counterexample to the first form of the retreat-cone property: a step aimed at the
#: exact edge arccos(R_e / d) of the cone (turn = 1), d = 0.25 m, v_o = 0.125 m/s; keeps_clear's
#: floating-point test rejects it (u . n - ||u|| R_e = -8e-20 at bearing 0) -- the edge is decided
#: by rounding. retreat_half_angle now returns a cone inside keeps_clear's (CONE_ROUNDING).
EDGE_CASE = {
    "v_o": 0.125,
    "bearing": 0.0,
    "distance": 0.25,
    "turns": [1.0] * N,
    "speeds": [1.0] * N,
    "travel": 1.0,
    "course": 0.0,
}


@pytest.mark.parametrize("bearing", [0.0, 0.3, 1.0, 2.0, -2.5])
def test_the_cone_edge_is_decided_by_rounding_and_the_half_angle_stays_inside(bearing):
    ego_reach = V_EGO * N * DT
    n = _unit(bearing)
    o_r = 0.25 * n
    exact = math.acos(ego_reach / 0.25)
    half = retreat_half_angle(0.25, ego_reach)
    # the shrink is eta R_e / sqrt(d^2 - R_e^2) = 1e-12 * 0.0523 / 0.2445 = 2.1e-13 rad
    assert exact - half == pytest.approx(1e-12 * ego_reach / math.sqrt(0.25**2 - ego_reach**2), 0.1)
    for side in (1.0, -1.0):
        u = DT * 0.125 * _unit(bearing + side * half)
        assert keeps_clear(u, o_r, np.zeros(2), ego_reach)
        # 1e-9 rad beyond the exact edge is outside: keeps_clear is the exact closed cone
        assert not keeps_clear(
            DT * 0.125 * _unit(bearing + side * (exact + 1e-9)), o_r, [0, 0], ego_reach
        )


@given(
    st.floats(0.0, 0.2),  # v_o
    st.floats(0.0, 2 * math.pi),  # where the obstacle is seen from the ego at the query
    st.floats(MARGIN, 0.4),  # its distance at the query (>= m, else rho < 0 and no tube)
    st.lists(st.floats(-1.0, 1.0), min_size=N, max_size=N),  # its turns within the cone
    st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N),
    st.floats(0.0, 1.0),  # the ego's travel / its reach
    st.floats(-math.pi, math.pi),  # the ego's direction of travel
)
@example(**EDGE_CASE)
def test_obstacles_that_keep_clear_never_come_within_the_margin(
    v_o, bearing, distance, turns, speeds, travel, course
):
    # (b): every ego position with ||x - x_r|| <= R_e and ||x - o_r|| >= m (the tube, paper's m)
    x_r = np.zeros(2)
    n = _unit(bearing)
    o_r = x_r + distance * n
    ego_reach = V_EGO * N * DT
    x = _ego_position(x_r, o_r, ego_reach, travel, course)
    if x is None:
        return  # no such ego position in this direction
    near = distance < freeze_radius(MARGIN, V_EGO, v_o, PERIOD, DT)
    half = retreat_half_angle(distance, ego_reach)
    u = np.zeros(2)  # the displacement since the query: the sum of the steps (not o - o_r,
    for turn, fraction in zip(turns, speeds, strict=True):  # whose rounding has any direction)
        u = u + DT * v_o * fraction * _unit(bearing + turn * (half if near else math.pi))
        if near:
            assert keeps_clear(u, o_r, x_r, ego_reach)
        assert np.linalg.norm(x - (o_r + u)) >= MARGIN - 1e-12


def _ego_position(x_r, o_r, ego_reach, travel, course):
    """A post-step ego position within R_e of x_r and >= m from o_r (None if none that way)."""
    x = x_r + travel * ego_reach * _unit(course)
    if np.linalg.norm(x - o_r) < MARGIN:
        x = o_r + MARGIN * (x - o_r) / max(np.linalg.norm(x - o_r), 1e-12)
        if np.linalg.norm(x - x_r) > ego_reach:
            return None
    return x


@given(
    st.floats(0.0, 0.2),  # v_o
    st.floats(0.0, 2 * math.pi),
    st.floats(MARGIN, 0.3),
    st.lists(st.floats(-math.pi, math.pi), min_size=N, max_size=N),  # any headings
    st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N),
    st.floats(0.0, 1.0),
    st.floats(-math.pi, math.pi),
)
@example(**{**EDGE_CASE, "turns": [math.acos(V_EGO * N * DT / 0.25)] * N})
def test_the_drivers_cut_keeps_any_obstacle_clear(
    v_o, bearing, distance, turns, speeds, travel, course
):
    # the maze's rule (MovingObstacles, obstacles_keep_clear): a near obstacle's step whose
    # cumulative displacement fails keeps_clear is cut to v = 0; any heading otherwise
    x_r = np.zeros(2)
    o_r = x_r + distance * _unit(bearing)
    ego_reach = V_EGO * N * DT
    x = _ego_position(x_r, o_r, ego_reach, travel, course)
    if x is None:
        return
    o = o_r.copy()
    for turn, fraction in zip(turns, speeds, strict=True):
        o_next = o + DT * v_o * fraction * _unit(bearing + turn)
        if keeps_clear(o_next - o_r, o_r, x_r, ego_reach):
            o = o_next
        assert np.linalg.norm(x - o) >= MARGIN - 1e-12
