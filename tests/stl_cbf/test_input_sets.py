"""Input sets: the paper's box, the GRITSbot wheel limit, their intersection; exact projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf import BoxInputSet, FilterError, InputSet, PolytopeInputSet, WheelSpeedLimit

PAPER_BOX = BoxInputSet.paper()
WHEELS = WheelSpeedLimit()
ROBOTARIUM = PAPER_BOX & WHEELS

point = st.tuples(st.floats(-1, 1), st.floats(-4, 4))


def test_paper_box_bounds():
    # Section V: U = [-0.2, 0.2] x [-pi/4, pi/4].
    np.testing.assert_allclose(PAPER_BOX.lower, [-0.2, -math.pi / 4])
    np.testing.assert_allclose(PAPER_BOX.upper, [0.2, math.pi / 4])


def test_box_corner_breaks_the_wheel_limit():
    # (0.2 + (pi/4) * 0.11 / 2) / 0.016 = 15.20 rad/s > 12.5 rad/s (issue 3).
    right, _ = WHEELS.wheel_speeds([0.2, math.pi / 4])
    assert right == pytest.approx((0.2 + math.pi / 4 * 0.055) / 0.016)
    assert right > 12.5
    assert PAPER_BOX.contains([0.2, math.pi / 4])
    assert not WHEELS.contains([0.2, math.pi / 4])


def test_intersection_is_the_hexagon_computed_by_hand():
    # |v +- 0.055 omega| <= 0.2 cuts the box at omega = +-pi/4: |v| <= 0.2 - 0.055 pi / 4.
    v_top = 0.2 - 0.055 * math.pi / 4
    expected = {
        (0.2, 0.0),
        (v_top, math.pi / 4),
        (-v_top, math.pi / 4),
        (-0.2, 0.0),
        (-v_top, -math.pi / 4),
        (v_top, -math.pi / 4),
    }
    assert isinstance(ROBOTARIUM, PolytopeInputSet)
    got = {(round(v, 12) + 0.0, round(w, 12) + 0.0) for v, w in ROBOTARIUM.vertices}
    assert got == {(round(v, 12) + 0.0, round(w, 12) + 0.0) for v, w in expected}
    # counter-clockwise: positive signed area 2 * (1/2) * 2 * v_top... shoelace formula
    verts = ROBOTARIUM.vertices
    area = 0.5 * sum(
        verts[i - 1][0] * verts[i][1] - verts[i][0] * verts[i - 1][1] for i in range(len(verts))
    )
    # hexagon = box minus 4 corner triangles with legs (0.055 pi/4) and pi/4: 0.4 * pi/2 - 4 * ...
    leg = 0.055 * math.pi / 4
    assert area == pytest.approx(0.4 * math.pi / 2 - 4 * 0.5 * leg * (math.pi / 4))


def test_box_and_box_is_a_box():
    both = BoxInputSet([-1, -1], [1, 1]) & BoxInputSet([0, -2], [2, 0.5])
    assert isinstance(both, BoxInputSet)
    np.testing.assert_allclose(both.lower, [0, -1])
    np.testing.assert_allclose(both.upper, [1, 0.5])


@pytest.mark.parametrize(
    "u, expected",
    [
        ((0.0, 0.0), (0.0, 0.0)),  # inside
        ((1.0, 0.0), (0.2, 0.0)),  # beyond the right vertex
        ((0.0, 5.0), (0.0, math.pi / 4)),  # above the top edge: straight down
        # beyond the slanted edge v + 0.055 w = 0.2 near (0.19, 0.3): foot of the perpendicular
        ((0.3, 0.3), None),
    ],
)
def test_projection_onto_the_hexagon_by_hand(u, expected):
    got = ROBOTARIUM.project(u)
    if expected is None:
        # foot on the line n . p = 0.2 with n = (1, 0.055): p = u - (n . u - 0.2) n / |n|^2
        n = np.array([1.0, 0.055])
        expected = np.array(u) - (n @ np.array(u) - 0.2) * n / (n @ n)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def _brute_force_projection(U: InputSet, u: np.ndarray) -> np.ndarray:
    """Projection by dense sampling of the boundary (independent of the edge code)."""
    best, best_d = None, math.inf
    verts = U.vertices
    for i in range(len(verts)):
        p, q = verts[i], verts[(i + 1) % len(verts)]
        s = np.linspace(0.0, 1.0, 2001)[:, None]
        pts = p + s * (q - p)
        d = np.sum((pts - u) ** 2, axis=1)
        j = int(np.argmin(d))
        if d[j] < best_d:
            best, best_d = pts[j], d[j]
    return best


@given(point)
def test_projection_is_the_nearest_point(u):
    u = np.array(u)
    for U in (PAPER_BOX, WHEELS, ROBOTARIUM):
        p = U.project(u)
        assert U.contains(p, tol=1e-12)
        if U.contains(u, tol=0.0):
            np.testing.assert_array_equal(p, u)
        else:
            ref = _brute_force_projection(U, u)
            # sampling step <= 2 * 0.79 / 2000: the true nearest point is no farther than ref
            assert np.linalg.norm(p - u) <= np.linalg.norm(ref - u) + 1e-12
            assert np.linalg.norm(p - ref) <= 2e-3


@given(st.tuples(st.floats(-3, 3), st.floats(-3, 3)))
def test_support_is_max_over_vertices(a):
    for U in (PAPER_BOX, WHEELS, ROBOTARIUM):
        assert U.support(a) == pytest.approx(max(U.vertices @ np.array(a)), abs=1e-12)
    # box support in closed form: 0.2 |a0| + (pi/4) |a1|
    assert PAPER_BOX.support(a) == pytest.approx(0.2 * abs(a[0]) + math.pi / 4 * abs(a[1]))


def test_three_dimensional_polytope_projection_and_support():
    # unit cube cut by u0 + u1 + u2 <= 1.5: projection of (1, 1, 1) is onto that plane:
    # (1, 1, 1) - (3 - 1.5) / 3 (1, 1, 1) = (0.5, 0.5, 0.5).
    eye = np.eye(3)
    U = PolytopeInputSet(np.vstack([eye, -eye, [[1.0, 1.0, 1.0]]]), [1, 1, 1, 0, 0, 0, 1.5])
    np.testing.assert_allclose(U.project([1.0, 1.0, 1.0]), [0.5, 0.5, 0.5])
    # (2, 0.2, 0.2): only the face u0 = 1 is active (1 + 0.4 <= 1.5) -> (1, 0.2, 0.2)
    np.testing.assert_allclose(U.project([2.0, 0.2, 0.2]), [1.0, 0.2, 0.2])
    # (2, 0.5, 0.5): u0 = 1 and the plane are active -> (1, 0.25, 0.25); KKT multipliers
    # w - u = (1, 0.25, 0.25) = 0.75 e0 + 0.25 (1, 1, 1), both >= 0.
    np.testing.assert_allclose(U.project([2.0, 0.5, 0.5]), [1.0, 0.25, 0.25])
    assert U.support([1.0, 1.0, 1.0]) == pytest.approx(1.5)
    assert U.support([1.0, 0.0, 0.0]) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: BoxInputSet([0.2, 0], [-0.2, 1]), "exceeds upper"),
        (lambda: BoxInputSet([0, 0], [1, np.inf]), "finite"),
        (lambda: BoxInputSet([0, 0], [1, 1, 1]), "shape"),
        (lambda: InputSet([[1.0, 0.0]], [1.0]), "unbounded"),
        (lambda: InputSet([[1.0, 0.0], [-1.0, 0.0], [0, 1], [0, -1]], [-1, -1, 1, 1]), "empty"),
        (lambda: InputSet([[0.0, 0.0]], [1.0]), "zero"),
        (lambda: WheelSpeedLimit(max_wheel_speed=-1), "max_wheel_speed = -1"),
        (lambda: PAPER_BOX & BoxInputSet([0], [1]), "dimension"),
    ],
)
def test_bad_input_sets_raise(call, match):
    with pytest.raises(FilterError, match=match):
        call()
