"""Input sets: the paper's box, the GRITSbot wheel limit, their intersection; exact projection."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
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


# ------------------------------------------- m > 2: the exact active-set solve against Clarabel
@functools.cache
def _random_polytope(m: int) -> PolytopeInputSet:
    # [-1, 1]^m cut by three random halfspaces a . u <= b with b > 0: 0 inside, bounded; built
    # once per m (construction lists no vertices, but its LPs take milliseconds)
    rng = np.random.default_rng(100 + m)
    A = np.vstack([np.eye(m), -np.eye(m), rng.normal(size=(3, m))])
    b = np.concatenate([np.ones(2 * m), 0.1 + rng.uniform(0.0, 1.0, 3)])
    return PolytopeInputSet(A, b)


def _clarabel(U: InputSet, w: np.ndarray, a: np.ndarray | None = None, c: float = 0.0):
    cp = pytest.importorskip("cvxpy")
    u = cp.Variable(U.m)
    constraints = [U.A @ u <= U.b] + ([a @ u >= c] if a is not None else [])
    problem = cp.Problem(cp.Minimize(cp.sum_squares(u - w)), constraints)
    # tight tolerances: at Clarabel's defaults (1e-8 on the gap of ||u - w||^2) u can end 5e-5
    # from the optimum when w is far outside
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return np.asarray(u.value)


def _assert_kkt(G: np.ndarray, r: np.ndarray, w: np.ndarray, u: np.ndarray) -> None:
    # optimality of argmin ||u - w||^2 s.t. G u <= r: feasible, and w - u a non-negative
    # combination of the rows tight at u (checked by non-negative least squares)
    from scipy.optimize import nnls

    assert np.all(G @ u - r <= 1e-9)
    tight = np.flatnonzero(G @ u - r >= -1e-7)
    if tight.size == 0:
        np.testing.assert_allclose(u, w, atol=1e-9)
        return
    _, residual = nnls(G[tight].T, w - u)
    assert residual <= 1e-7


@settings(max_examples=60, deadline=None)
@given(
    m=st.integers(3, 8),
    w=st.lists(st.floats(-3, 3), min_size=8, max_size=8),
    a=st.lists(st.floats(-1, 1), min_size=8, max_size=8),
    level=st.floats(0.0, 1.0),
)
def test_projection_and_closed_form_qp_equal_clarabel_for_m_up_to_8(m, w, a, level):
    # the exact dual active-set solve (polynomial in m) against an interior-point solver and
    # the KKT conditions: proj_U(w), and argmin ||u - w|| over U with a . u >= c, c between
    # min_U a . u and max_U a . u (feasible)
    from stl_cbf.filter_backends.closed_form import Backend

    U = _random_polytope(m)
    w = np.array(w[:m])
    a = np.array(a[:m])
    if np.linalg.norm(a) < 1e-3:
        a = np.eye(m)[0]
    a = a / np.linalg.norm(a)
    p = U.project(w)
    np.testing.assert_allclose(p, _clarabel(U, w), atol=1e-6)
    _assert_kkt(U._An, U._bn, w, p)
    lowest, highest = -U.support(-a), U.support(a)  # min and max of a . u over U
    c = float(lowest + level * (highest - lowest))
    u = np.array(Backend(m, U).qp(tuple(w), tuple(a), c))
    np.testing.assert_allclose(u, _clarabel(U, w, a, c), atol=1e-6)
    _assert_kkt(np.vstack([U._An, -a]), np.concatenate([U._bn, [-c]]), w, u)


def test_projection_in_8_dimensions_is_polynomial_not_the_enumeration():
    # m = 8, 19 rows: the enumeration tries up to sum_{j<=8} C(19, j) = 169,765 active sets
    # (seconds); the active-set solve adds and drops at most a few dozen rows. A far point
    # outside a corner of the box (8 box rows active): the box's corner, by hand.
    from stl_cbf.input_sets import nearest_feasible

    U = _random_polytope(8)
    box = BoxInputSet(-np.ones(8), np.ones(8))
    w = np.array([-5.0, 5.0, -5.0, 5.0, -5.0, 5.0, -5.0, 5.0])
    inside = w / 100.0  # near 0, inside U
    np.testing.assert_allclose(U.project(inside), inside, atol=0)
    np.testing.assert_allclose(nearest_feasible(box._An, box._bn, w), np.sign(w), atol=1e-12)
    p = U.project(w)
    np.testing.assert_allclose(p, _clarabel(U, w), atol=1e-6)
