"""Input sets with m > 2: validity by LP, lazy vertices, support by the simplex method on vertices.

Hand values are stated at each test; the support function is checked against the vertex
enumeration (its definition: max over the vertices) and against HiGHS on random polytopes whose
integer normals make many degenerate vertices (several rows through one vertex).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    BoxInputSet,
    CBFFilter,
    FilterError,
    FilterStatus,
    HalfspaceBarrier,
    InputSet,
    PolytopeInputSet,
    SafetyFilter,
    SingleIntegrator,
    WheelSpeedLimit,
)


class SimplexPath(PolytopeInputSet):
    """The path of an m > 2 set with more than ``InputSet.ENUMERATE_SUBSETS`` row subsets (no
    vertex list, support by the simplex method), taken here at every size: these tests' sets
    are small enough to list their vertices by default."""

    ENUMERATE_SUBSETS = 0


EYE3 = np.eye(3)
#: the simplex {u >= 0, u0 + u1 + u2 <= 1}: vertices 0, e0, e1, e2
SIMPLEX = SimplexPath(np.vstack([-EYE3, [[1.0, 1.0, 1.0]]]), [0.0, 0.0, 0.0, 1.0])
#: the cube [-1, 1]^3 as a general polytope (not a BoxInputSet, which answers coordinate-wise)
CUBE = SimplexPath(np.vstack([EYE3, -EYE3]), np.ones(6))


# ------------------------------------------------------------------------------- hand values
@pytest.mark.parametrize(
    "U, a, value",
    [
        (SIMPLEX, (1.0, 1.0, 1.0), 1.0),  # every point of the face u0 + u1 + u2 = 1
        (SIMPLEX, (1.0, 2.0, 3.0), 3.0),  # at e2
        (SIMPLEX, (-1.0, -1.0, -1.0), 0.0),  # at the origin
        (SIMPLEX, (-1.0, 0.5, -2.0), 0.5),  # at e1
        (CUBE, (1.0, 1.0, 1.0), 3.0),  # at (1, 1, 1)
        (CUBE, (1.0, -2.0, 0.5), 3.5),  # at (1, -1, 1): 1 + 2 + 0.5
        (CUBE, (0.0, 0.0, -4.0), 4.0),  # on the face u2 = -1
    ],
)
def test_support_by_hand(U, a, value):
    assert U.support(a) == pytest.approx(value, abs=1e-15)
    p = U.support_point(a)
    assert U.contains(p, tol=0.0) and float(np.dot(a, p)) == pytest.approx(value, abs=1e-15)


def test_support_points_are_the_vertices_by_hand():
    np.testing.assert_array_equal(SIMPLEX.support_point([1.0, 2.0, 3.0]), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(CUBE.support_point([1.0, -2.0, 0.5]), [1.0, -1.0, 1.0])
    np.testing.assert_array_equal(CUBE.support_point([-1.0, -1.0, -1.0]), [-1.0, -1.0, -1.0])


def test_a_degenerate_apex_with_twelve_rows_through_it():
    # a 12-sided pyramid: (cos t_j, sin t_j, 1) . u <= 1 for t_j = 2 pi j / 12, and u2 >= -1.
    # All 12 slanted rows hold at the apex (0, 0, 1) (3 would define it): Bland's rule must not
    # cycle there. Along a = (0.1, 0, 1) the apex is optimal: a = 0.55 (1, 0, 1) + 0.45 (-1, 0, 1)
    # (the normals at 0 and 180 deg, weights >= 0), a . apex = 1, while the base's corners
    # (radius 2 / cos 15 deg = 2.07 at u2 = -1) give at most 0.207 - 1 < 1; along (0, -0.2, 0.7):
    # 0.25 (0, 1, 1) + 0.45 (0, -1, 1) (90 and 270 deg).
    angles = 2 * math.pi * np.arange(12) / 12
    A = np.vstack([np.column_stack([np.cos(angles), np.sin(angles), np.ones(12)]), [0, 0, -1]])
    U = SimplexPath(A, np.ones(13))
    for a in ([0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, -0.2, 0.7]):
        assert U.support(a) == pytest.approx(a[2], abs=1e-14)
        np.testing.assert_allclose(U.support_point(a), [0.0, 0.0, 1.0], atol=1e-15)
    # along (1, 0, 0): the base's edge on row j = 0 (u0 = 1 - u2 = 2 at u2 = -1, its corners at
    # +-15 deg), by hand, and the vertex maximum
    assert U.support([1.0, 0.0, 0.0]) == pytest.approx(2.0, abs=1e-14)
    assert U.support([1.0, 0.0, 0.0]) == pytest.approx(max(U.vertices @ [1, 0, 0]), abs=1e-14)


def test_duplicated_and_nearly_parallel_rows():
    # the cube cut by r . u <= 0.2 three times: once exactly repeated and once with r tilted by
    # ~1e-10. Pivoting on the tilted copy made a nearly singular basis (LinAlgError while finding
    # the first vertex); rows that close to parallel to the tight ones are not pivoted on now.
    from scipy.optimize import linprog

    r = np.array([1.5, 1.0, -0.3])
    A = np.vstack([EYE3, -EYE3, r, r + np.array([-1.4e-10, 1e-11, 1.5e-10]), r])
    b = [1.0] * 6 + [0.2] * 3
    U = SimplexPath(A, b)
    for a in ([1.0, 2.0, 3.0], [-1.0, 0.5, 0.0], r, -r):
        expected = float(np.max(U.vertices @ a))
        assert U.support(a) == pytest.approx(expected, abs=1e-9)
        res = linprog(-np.array(a), A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        assert U.support(a) == pytest.approx(-res.fun, abs=1e-7)
    assert U.support(r) == pytest.approx(0.2, abs=1e-9)  # the cut itself (r . u <= 0.2)


def test_without_a_start_vertex_highs_answers(monkeypatch):
    # if rounding defeats the walk to a first vertex, support() asks HiGHS (tolerance 1e-7)
    monkeypatch.setattr(InputSet, "_first_basis", lambda self: None)
    U = SimplexPath(np.vstack([EYE3, -EYE3]), np.ones(6))
    assert U._starts == []
    assert U.support([1.0, -2.0, 0.5]) == pytest.approx(3.5, abs=1e-7)
    np.testing.assert_allclose(U.support_point([1.0, -2.0, 0.5]), [1, -1, 1], atol=1e-7)


@pytest.mark.parametrize(
    "a, match",
    [
        ([1.0, 2.0], r"must be 3 real numbers .* shape \(3,\)"),
        ([1.0, math.nan, 0.0], r"must be finite \(no NaN or inf\)"),
        ([math.inf, 0.0, 0.0], r"must be finite"),
    ],
)
def test_a_bad_direction_is_an_error_not_nan(a, match):
    with pytest.raises(FilterError, match=match):
        CUBE.support(a)
    with pytest.raises(FilterError, match=match):
        CUBE.support_point(a)


# ------------------------------------------------------------------------ validity by LP
@pytest.mark.parametrize(
    "A, b, match",
    [
        # the cube without u2 >= -1: unbounded along -e2
        (np.vstack([EYE3, -EYE3[:2]]), np.ones(5), "is unbounded; add constraints that limit"),
        # a slab |u0| <= 1 in R^3: rank 1, unbounded along e1 and e2
        ([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], [1.0, 1.0], "is unbounded"),
        # u0 <= 1 and u0 >= 2: the best point (u0 = 1.5) violates both rows by 0.5 (by hand)
        (np.vstack([EYE3, -EYE3]), [1, 1, 1, -2, 1, 1], r"is empty: .* at least 0\.5 .* loosen b"),
        # the simplex cut by u0 + u1 + u2 >= 1.3: the planes sum = 1 and 1.3 are 0.3 / sqrt(3)
        # apart, so the best point (between them) violates both by 0.15 / sqrt(3)
        (
            np.vstack([-EYE3, [[1, 1, 1]], [[-1, -1, -1]]]),
            [0, 0, 0, 1, -1.3],
            rf"is empty: .* at least {0.15 / math.sqrt(3):.3g} ",
        ),
    ],
)
@pytest.mark.parametrize("cls", [PolytopeInputSet, SimplexPath])
def test_unbounded_and_empty_sets_are_refused_with_the_reason(A, b, match, cls):
    with pytest.raises(FilterError, match=match) as info:
        cls(A, b)
    assert f"{cls.__name__}(A=" in str(info.value)  # names the set


def test_a_set_without_interior_is_accepted():
    # the cube with u1 = 0 (lower == upper): a square in the plane u1 = 0, vertices (+-1, 0, +-1)
    U = SimplexPath(np.vstack([EYE3, -EYE3]), [1, 0, 1, 1, 0, 1])
    assert U.support([1.0, 1.0, 1.0]) == pytest.approx(2.0, abs=1e-15)
    assert U.support([0.0, -1.0, 0.0]) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(U.project([2.0, 3.0, 0.5]), [1.0, 0.0, 0.5], atol=1e-12)
    assert abs(U.inner_point()[1]) <= 1e-9 and U.contains(U.inner_point())
    assert sorted(map(tuple, U.vertices.tolist())) == [
        (-1, 0, -1),
        (-1, 0, 1),
        (1, 0, -1),
        (1, 0, 1),
    ]
    # a single point (all bounds equal), and a segment
    point = SimplexPath(np.vstack([EYE3, -EYE3]), [0.5, 0.25, -1.0, -0.5, -0.25, 1.0])
    assert point.support([1.0, 2.0, 3.0]) == pytest.approx(0.5 + 0.5 - 3.0, abs=1e-15)
    np.testing.assert_allclose(point.support_point([-1, 1, 1]), [0.5, 0.25, -1.0], atol=1e-15)
    segment = SimplexPath(np.vstack([EYE3, -EYE3]), [1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    assert segment.support([-3.0, 1.0, 1.0]) == pytest.approx(3.0, abs=1e-15)
    # and the filter runs on it: u0 >= 0.5 (h = -0.25, alpha(h) = 2 h) with u_nom = 0 -> (0.5, 0, 0)
    filt = CBFFilter(SingleIntegrator(3), input_set=U, mode="qp")
    result = filt.filter([0, 0, 0], [0, 0, 0], -0.25, [1, 0, 0], 0.0)
    assert result.status is FilterStatus.OK
    np.testing.assert_allclose(result.u, [0.5, 0.0, 0.0], atol=1e-12)


def test_a_barely_empty_set_follows_the_enumerations_tolerance():
    # u0 <= 1 and u0 >= 1 + d: accepted for d up to 1e-9 (1 + max |b|) = 4e-9 (max |b| = 3 here)
    # as the vertex enumeration accepts a vertex that far outside; refused beyond
    A = np.vstack([EYE3, -EYE3])
    SimplexPath(A, [1, 1, 1, -(1 + 3e-9), 1, 3])
    with pytest.raises(FilterError, match="is empty"):
        SimplexPath(A, [1, 1, 1, -(1 + 1e-8), 1, 3])


# ------------------------------------------------------- few row subsets: vertices listed
def test_a_set_with_few_row_subsets_lists_its_vertices_at_construction():
    # the cube cut by u0 + u1 + u2 <= 2.5: 7 rows, C(7, 3) = 35 <= ENUMERATE_SUBSETS, so its 10
    # vertices (below) are listed now and support() is their maximum, to the bit
    A, b = np.vstack([EYE3, -EYE3, [[1, 1, 1]]]), [1, 1, 1, 1, 1, 1, 2.5]
    U = PolytopeInputSet(A, b)
    assert U._listed and len(U._vertices) == 10
    rng = np.random.default_rng(5)
    for a in rng.normal(size=(20, 3)):
        assert U.support(a) == float(np.max(U._vertices @ a))
        assert U.support(a) == pytest.approx(SimplexPath(A, b).support(a), abs=1e-12)
    # along (1, 1, 1) the cut: 2.5 (by hand); support_point a listed vertex on the cut
    assert U.support([1.0, 1.0, 1.0]) == pytest.approx(2.5, abs=1e-15)
    assert float(np.sum(U.support_point([1.0, 1.0, 1.0]))) == pytest.approx(2.5, abs=1e-15)
    np.testing.assert_array_equal(U.inner_point(), np.mean(U._vertices, axis=0))
    with pytest.raises(FilterError, match="must be finite"):
        U.support([1.0, math.nan, 0.0])


def test_the_subset_count_chooses_the_path():
    # m = 6 with 2m + 2 = 14 rows: C(14, 6) = 3003 subsets, listed; with 2m + 5 = 17 rows:
    # C(17, 6) = 12376 > 10^4, not listed (support by the simplex method)
    assert math.comb(14, 6) == 3003 and math.comb(17, 6) == 12376
    eye = np.eye(6)
    cuts = eye[:5] + eye[1:]  # u_i + u_(i+1) <= 1.5, five distinct rows
    few = PolytopeInputSet(np.vstack([eye, -eye, cuts[:2]]), np.r_[np.ones(12), 1.5, 1.5])
    many = PolytopeInputSet(np.vstack([eye, -eye, cuts]), np.r_[np.ones(12), [1.5] * 5])
    assert few._listed and few._vertices is not None
    assert not many._listed and many._vertices is None
    assert InputSet.ENUMERATE_SUBSETS == 10_000


# ----------------------------------------------------------------------------- lazy vertices
def test_vertices_are_listed_on_first_access_only():
    U = SimplexPath(np.vstack([EYE3, -EYE3, [[1, 1, 1]]]), [1, 1, 1, 1, 1, 1, 2.5])
    assert U._vertices is None  # construction lists none
    U.support([1.0, 2.0, 3.0])
    U.project([3.0, 3.0, 3.0])
    assert U._vertices is None  # neither do support() and project()
    # the cube's 8 corners less (1, 1, 1), which is cut off by u0 + u1 + u2 <= 2.5, plus the
    # cut's three points (1, 1, 0.5), (1, 0.5, 1), (0.5, 1, 1): 10 vertices
    assert len(U.vertices) == 10 and U._vertices is not None


def test_listing_vertices_is_refused_above_the_subset_limit():
    # m = 20, k = 41 rows: C(41, 20) = 269,128,937,220 subsets (months at ~30 us each); the
    # filter needs none
    m = 20
    U = SimplexPath(np.vstack([np.ones((1, m)), np.eye(m), -np.eye(m)]), np.r_[5.0, np.ones(2 * m)])
    with pytest.raises(FilterError, match=r"C\(41, 20\) = 269128937220 row subsets; refused"):
        _ = U.vertices
    # support by hand: along 1 the cut u . 1 <= 5 (5 coordinates at 1); along -1 the corner -1: 20
    assert U.support(np.ones(m)) == pytest.approx(5.0, abs=1e-12)
    assert U.support(-np.ones(m)) == pytest.approx(20.0, abs=1e-12)


# ------------------------------------------------ support against the enumeration and HiGHS
@st.composite
def polytopes(draw):
    # [-c, c]-style boxes with integer bounds (some lower == upper) cut by rows with integer
    # entries in [-2, 2]: many rows through one vertex (degenerate), and duplicated rows
    m = draw(st.integers(3, 6))
    lower = np.array(draw(st.lists(st.integers(-2, 0), min_size=m, max_size=m)), dtype=float)
    upper = np.array(draw(st.lists(st.integers(0, 2), min_size=m, max_size=m)), dtype=float)
    rows = draw(
        st.lists(st.lists(st.integers(-2, 2), min_size=m, max_size=m), min_size=0, max_size=5)
    )
    rows = [r for r in rows if any(r)]
    offsets = draw(st.lists(st.integers(0, 3), min_size=len(rows), max_size=len(rows)))
    A = np.vstack([np.eye(m), -np.eye(m), *([np.array(rows, dtype=float)] if rows else [])])
    b = np.concatenate([upper, -lower, np.array(offsets, dtype=float)])
    return SimplexPath(A, b)  # 0 is in it: non-empty


directions = st.lists(st.floats(-3, 3), min_size=6, max_size=6)
integer_directions = st.lists(st.integers(-2, 2), min_size=6, max_size=6)


@settings(max_examples=150, deadline=None)
@given(U=polytopes(), a=st.one_of(directions, integer_directions))
def test_support_equals_the_maximum_over_the_enumerated_vertices(U, a):
    # stated tolerance: 1e-9 (1 + ||a|| max |v|); seen: a few 1e-15
    a = np.array(a[: U.m], dtype=float)
    vertices = U.vertices
    expected = float(np.max(vertices @ a))
    tol = 1e-9 * (1.0 + float(np.linalg.norm(a)) * float(np.max(np.abs(vertices))))
    assert abs(U.support(a) - expected) <= tol
    p = U.support_point(a)
    assert U.contains(p, tol=1e-12) and abs(float(a @ p) - U.support(a)) <= 1e-12
    # its maximizer is one of the enumerated vertices
    assert np.min(np.max(np.abs(vertices - p), axis=1)) <= 1e-9


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 6))
def test_support_equals_highs_on_random_polytopes(seed, m):
    # random normals and offsets around the origin; HiGHS at its default tolerances (1e-7)
    from scipy.optimize import linprog

    rng = np.random.default_rng(seed)
    A = np.vstack([np.eye(m), -np.eye(m), rng.normal(size=(int(rng.integers(1, 8)), m))])
    b = np.concatenate([rng.uniform(0.1, 2.0, 2 * m), rng.uniform(0.05, 1.0, len(A) - 2 * m)])
    U = SimplexPath(A, b)
    for _ in range(5):
        a = rng.normal(size=m)
        res = linprog(-a, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        assert U.support(a) == pytest.approx(-res.fun, abs=1e-7)
        assert U.support(a) == pytest.approx(float(np.max(U.vertices @ a)), abs=1e-12)


# ---------------------------------------------------------------- the filter with m = 8
M8_ROWS = np.array(
    [
        [1, 1, 1, 1, 0, 0, 0, 0],
        [0, 0, 0, 0, 1, 1, 1, 1],
        [1, -1, 1, -1, 1, -1, 1, -1],
        [-1, -1, -1, -1, -1, -1, -1, -1],
    ],
    dtype=float,
)
#: [-1, 1]^8 cut by four halfspaces: 20 rows, C(20, 8) = 125,970 subsets for the enumeration
M8 = SimplexPath(np.vstack([np.eye(8), -np.eye(8), M8_ROWS]), [*[1] * 16, 2, 2, 3, 2])


def test_an_m8_polytope_support_by_hand():
    # along (1, ..., 1): the first two rows cap u0..u3 and u4..u7 at 2 each: 4 (e.g. the point
    # (1, 1, 0, 0, 1, 1, 0, 0) meets every row); along -(1, ..., 1): the last row caps it at 2
    assert M8.support(np.ones(8)) == pytest.approx(4.0, abs=1e-12)
    assert M8.support(-np.ones(8)) == pytest.approx(2.0, abs=1e-12)
    # along e0: 1 (the box; (1, 0, ..., 0) meets every row)
    assert M8.support(np.eye(8)[0]) == pytest.approx(1.0, abs=1e-12)
    assert M8._vertices is None


@pytest.mark.parametrize("mode", ["qp", "project"])
def test_cbf_filter_with_an_m8_polytope_agrees_across_backends(mode):
    # lg . u >= c with lg = (1, 2, 0, -1, 0.5, 0, 1, 0), c = 1.5 + alpha(h) with h = -0.75
    pytest.importorskip("cvxpy")
    pytest.importorskip("cvxopt")
    lg = [1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 1.0, 0.0]
    w = [0.5, -0.5, 0.9, 0.2, -0.3, 0.4, 0.0, -0.8]
    results = {
        b: CBFFilter(SingleIntegrator(8), input_set=M8, mode=mode, backend=b).filter(
            np.zeros(8), w, -0.75, lg, 0.0
        )
        for b in ("closed_form", "cvxopt", "cvxpy")
    }
    for name, result in results.items():
        assert not result.fallback, name
        assert result.status is results["cvxpy"].status, name
        assert M8.contains(result.u, tol=1e-9), name
        # lg . u + alpha(h) >= 0 with alpha(h) = 2 h = -1.5: lg . u >= 1.5 (qp: feasible, OK)
        assert mode == "project" or result.status is FilterStatus.OK
        if result.status is FilterStatus.OK:
            assert float(np.dot(lg, result.u)) >= 1.5 - 1e-9, name
        np.testing.assert_allclose(result.u, results["cvxpy"].u, atol=1e-6, err_msg=name)


def test_cbf_filter_with_an_m8_polytope_relaxes_beyond_the_support():
    # lg = e0 + e1 + e2 + e3: max lg . u over M8 is 2 (the first row); asking lg . u >= 2.5
    # (h = -1.25) is infeasible: RELAXED, the level lowered to max_U a . u - RELAX_MARGIN for the
    # unit a = lg / 2, which the answer (nearest to u_nom = 0) meets with equality
    from stl_cbf.safety_filter import RELAX_MARGIN

    lg = [1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    filt = CBFFilter(SingleIntegrator(8), input_set=M8, mode="qp")
    result = filt.filter(np.zeros(8), np.zeros(8), -1.25, lg, 0.0)
    assert result.status is FilterStatus.RELAXED
    assert M8.contains(result.u, tol=1e-9)
    assert float(np.dot(lg, result.u)) / 2.0 == pytest.approx(1.0 - RELAX_MARGIN, abs=1e-9)


@pytest.mark.parametrize("count", [1, 2])
def test_safety_filter_with_an_m8_polytope_agrees_across_backends(count):
    # one row: the numpy backend's closed form after U's support check; two: its general solve
    pytest.importorskip("cvxpy")
    pytest.importorskip("cvxopt")
    bars = [
        HalfspaceBarrier([1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.5, coords=range(8)),
        HalfspaceBarrier([0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 1.0], 0.2, coords=range(8)),
    ][:count]
    x = np.zeros(8)
    w = [-0.4, -0.2, 0.3, 0.1, -0.5, 0.5, 0.0, 0.0]
    results = {
        b: SafetyFilter(SingleIntegrator(8), bars, input_set=M8, backend=b).filter(x, 0.0, w)
        for b in ("numpy", "cvxopt", "cvxpy")
    }
    for name, result in results.items():
        assert result.status is results["numpy"].status, name
        assert M8.contains(result.u, tol=1e-9), name
        # h = -0.5 and -0.2 at x = 0, alpha(h) = h (the barriers' default): u0 + u1 >= 0.5 and
        # u4 - u5 + u7 >= 0.2
        assert result.u[0] + result.u[1] >= 0.5 - 1e-9, name
        assert count == 1 or result.u[4] - result.u[5] + result.u[7] >= 0.2 - 1e-9, name
        np.testing.assert_allclose(result.u, results["numpy"].u, atol=1e-6, err_msg=name)


def test_cvxpy_backend_builds_for_an_m3_polytope_away_from_the_origin():
    # its self-check draws points around U's Chebyshev centre, not 0 (0 is not in U here)
    pytest.importorskip("cvxpy")
    U = SimplexPath(np.vstack([EYE3, -EYE3, [[1, 1, 1]]]), [1, 1, 1, -0.5, -0.5, -0.5, 2.5])
    # the centre c (1, 1, 1) of the largest ball: c - 0.5 = (2.5 - 3 c) / sqrt(3) (the faces
    # u_i = 0.5 and the cut), c = (2.5 + 0.5 sqrt(3)) / (3 + sqrt(3)) = 0.7113 (1 - c = 0.289 more)
    c = (2.5 + 0.5 * math.sqrt(3)) / (3 + math.sqrt(3))
    np.testing.assert_allclose(U.inner_point(), [c, c, c], atol=1e-9)
    filt = CBFFilter(SingleIntegrator(3), input_set=U, mode="qp", backend="cvxpy")
    result = filt.filter(np.zeros(3), [0.0, 0.0, 0.0], -0.5, [1.0, 0.0, 0.0], 0.0)
    # u0 >= 1 at the box's face u0 <= 1; nearest point to 0 with u >= 0.5: (1, 0.5, 0.5)
    np.testing.assert_allclose(result.u, [1.0, 0.5, 0.5], atol=1e-6)


def test_closed_form_rounding_fallback_takes_the_support_point():
    # a . u >= c with c above max_U a . u: the exact solve finds no point and the closed form
    # returns the maximizer of a . u over U (the filter only asks this after its support check,
    # when rounding makes the level sit just above the maximum)
    from stl_cbf.filter_backends.closed_form import Backend

    a = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    u = Backend(3, SIMPLEX).qp((0.0, 0.0, 0.0), tuple(a), SIMPLEX.support(a) + 1e-6)
    np.testing.assert_allclose(u, [0.0, 0.0, 1.0], atol=1e-15)


# --------------------------------------------------------------------------------- imports
def test_import_and_planar_filters_load_no_scipy_optimize():
    # scipy.optimize is imported only when an m > 2 polytope is built (its two LPs)
    code = (
        "import json, sys, numpy as np, stl_cbf as s\n"
        "U = s.BoxInputSet.paper() & s.WheelSpeedLimit()\n"
        "f = s.CBFFilter(s.Unicycle(), input_set=U, mode='qp')\n"
        "f.filter(np.zeros(3), [0.1, 0.0], -0.1, [1.0, 0.0, 0.0], 0.0)\n"
        "before = 'scipy.optimize' in sys.modules\n"
        "s.PolytopeInputSet(np.vstack([np.eye(3), -np.eye(3)]), np.ones(6))\n"
        "print(json.dumps([before, 'scipy.optimize' in sys.modules]))"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [False, True]


# ------------------------------------------- backends at degenerate vertices (many rows meet)
@pytest.mark.parametrize("h", [-(8 - 1e-6 * math.sqrt(30)) / 2, -5.0])
def test_backends_agree_at_a_vertex_where_five_rows_meet(h):
    # docs/filter.md's U4 (four inputs in [-1, 1], budget sum <= 2) along a = (1, 2, 3, 4): the
    # support 8 is at (-1, 1, 1, 1), where five rows hold (u0 >= -1, u1, u2, u3 <= 1, the
    # budget). Asking a . u >= 8 - 1e-6 |a| (h above; |a| = sqrt(30)) or more (h = -5: RELAXED to
    # that level) puts the answer within 1e-5 of that vertex, where the solvers' near-active set
    # has five rows: polish() then projects exactly (dual active set) instead of returning the
    # solver's u, which was 5e-6 off the closed form's exact answer.
    U4 = PolytopeInputSet(np.vstack([np.eye(4), -np.eye(4), np.ones((1, 4))]), [1.0] * 8 + [2.0])
    a = np.array([1.0, 2.0, 3.0, 4.0])
    answers = {
        backend: CBFFilter(SingleIntegrator(4), input_set=U4, mode="qp", backend=backend).filter(
            np.zeros(4), np.zeros(4), h, a, 0.0
        )
        for backend in ("closed_form", "cvxopt", "cvxpy")
    }
    exact = answers["closed_form"].u
    for result in answers.values():
        assert result.status is answers["closed_form"].status
        np.testing.assert_allclose(result.u, exact, atol=1e-9)
    # by hand: both levels are 8 - e, e = 1e-6 sqrt(30) (h = -5 is RELAXED to support - 1e-6 |a|);
    # with u2 = u3 = 1, a . u = u0 + 2 u1 + 7 >= 8 - e and the budget u0 + u1 <= 0 leave the
    # nearest point to 0 at u0 = -u1, u1 = 1 - e: (-(1 - e), 1 - e, 1, 1)
    e = 1e-6 * math.sqrt(30)
    np.testing.assert_allclose(exact, [-(1 - e), 1 - e, 1.0, 1.0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.sampled_from([4, 5, 8]))
def test_backends_agree_near_degenerate_vertices(seed, m):
    # [-1, 1]^m with a budget sum <= m / 2 (vertices where m + 1 rows meet), levels just inside
    # and beyond the support along random directions
    rng = np.random.default_rng(seed)
    eye = np.eye(m)
    U = PolytopeInputSet(np.vstack([eye, -eye, np.ones((1, m))]), np.r_[np.ones(2 * m), m / 2])
    a = rng.normal(size=m)
    level = U.support(a) + rng.choice([-1e-6, -1e-7, 0.5]) * np.linalg.norm(a)
    u_nom = rng.uniform(-1.5, 1.5, m)
    answers = [
        CBFFilter(SingleIntegrator(m), input_set=U, mode="qp", backend=backend).filter(
            np.zeros(m), u_nom, -level / 2, a, 0.0
        )
        for backend in ("closed_form", "cvxopt", "cvxpy")
    ]
    for result in answers[1:]:
        assert result.status is answers[0].status
        np.testing.assert_allclose(result.u, answers[0].u, atol=1e-8)


# ------------------------------------------------------------- tiny and narrow listed sets
@pytest.mark.parametrize(
    "A, b, count, a, value",
    [
        # the square [-1e-10, 1e-10]^2: 4 corners; along (-1, -1) the corner (-1e-10, -1e-10)
        (np.vstack([np.eye(2), -np.eye(2)]), np.full(4, 1e-10), 4, [-1.0, -1.0], 2e-10),
        # the box [1e6, 1e6 + 1e-4]^3: 8 corners; along -e0 the face u0 = 1e6
        (
            np.vstack([EYE3, -EYE3]),
            np.r_[[1e6 + 1e-4] * 3, [-1e6] * 3],
            8,
            [-1.0, 0.0, 0.0],
            -1e6,
        ),
        # the point (0.5, 0.25, -1): one vertex
        (np.vstack([EYE3, -EYE3]), [0.5, 0.25, -1.0, -0.5, -0.25, 1.0], 1, [1.0, 2.0, 3.0], -2.0),
    ],
)
def test_tiny_narrow_and_one_point_sets_keep_their_vertices(A, b, count, a, value):
    # duplicates are merged within 1e-9 (1 + max |b_n|) but at most 1e-3 of the set's extent:
    # with the plain 1e-9 (1 + max |b_n|) the square and the box above collapsed to one vertex
    U = PolytopeInputSet(A, b)
    assert len(U.vertices) == count
    assert U.support(a) == pytest.approx(value, rel=1e-12, abs=1e-22)


def test_a_tiny_square_is_filtered_as_feasible():
    # a . u >= c with a = (-1, -1), c = 1e-10 (h = -0.5e-10, alpha(h) = 2 h) inside the square of
    # half-width 1e-10: feasible (support 2e-10), nearest to 0 on the line: (-5e-11, -5e-11)
    U = PolytopeInputSet(np.vstack([np.eye(2), -np.eye(2)]), np.full(4, 1e-10))
    result = CBFFilter(SingleIntegrator(2), input_set=U, mode="qp").filter(
        np.zeros(2), np.zeros(2), -0.5e-10, [-1.0, -1.0], 0.0
    )
    assert result.status is FilterStatus.OK
    np.testing.assert_allclose(result.u, [-5e-11, -5e-11], rtol=1e-9, atol=1e-24)


# ---------------------------------------------------------------- bad arguments, every kind
_P2 = PolytopeInputSet(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))
_B1 = BoxInputSet([-1.0], [1.0])
_B3 = BoxInputSet([-1.0] * 3, [1.0] * 3)
_P3 = PolytopeInputSet(np.vstack([EYE3, -EYE3]), np.ones(6))
_P3_SIMPLEX = SimplexPath(np.vstack([EYE3, -EYE3]), np.ones(6))


@pytest.mark.parametrize("U", [_P2, _B1, _B3, _P3, _P3_SIMPLEX], ids=repr)
@pytest.mark.parametrize("method", ["support", "support_point", "project", "contains"])
def test_every_set_refuses_a_bad_argument_by_name(U, method):
    # a NaN direction gave -inf or NaN (m = 2, boxes), a NaN point a NaN projection or an
    # IndexError (m = 3), a wrong length was ignored (m = 2) or broadcast (boxes)
    m = U.m
    what = "direction" if method.startswith("support") else "point"
    for bad in ([math.nan] * m, [0.0] * (m - 1) + [math.inf], [1.0] * (m + 1), 1.0, ["a"] * m):
        with pytest.raises(FilterError, match=what):
            getattr(U, method)(bad)
    with pytest.raises(FilterError, match="real numbers"):
        getattr(U, method)([1 + 1j] + [0.0] * (m - 1))


@pytest.mark.parametrize(
    "A, b, match",
    [
        (np.vstack([EYE3, -EYE3]) + 1j, np.ones(6), "A must hold real numbers"),  # was a warning
        (np.eye(2, dtype=bool), [1, 1], "A must hold real numbers"),
        ([["a", 1.0], [1.0, 1.0]], [1, 1], "A must hold real numbers"),
        (np.vstack([EYE3, -EYE3]), ["1"] * 6, "b must hold real numbers"),
        (np.ones((6, 0)), np.ones(6), r"no inputs; an input set needs m >= 1"),  # was "zero rows"
    ],
)
def test_non_real_matrices_are_refused(A, b, match):
    with pytest.raises(FilterError, match=match):
        InputSet(A, b)


def test_box_bounds_must_be_real_and_long_sets_print_short():
    with pytest.raises(FilterError, match="box lower"):
        BoxInputSet([True, False], [1.0, 1.0])
    # m = 12, 25 rows: the repr (hence every error message naming the set) shows 3 rows
    m = 12
    U = SimplexPath(np.vstack([np.eye(m), -np.eye(m), np.ones((1, m))]), np.r_[np.ones(2 * m), 3])
    assert len(repr(U)) < 400 and "(25 rows, m = 12)" in repr(U)


def test_repeated_rows_count_once():
    # the cube's six rows, each ten times (the copies of u0 <= 1 also as 2 u0 <= 2 and one as
    # u0 <= 0.5, the tightest): C(60, 3) = 34220 subsets would take the simplex path, where the
    # repeated rows made every basis degenerate (HiGHS answered each call); the six distinct
    # rows list their 8 corners (u0 <= 0.5 cuts the cube: support along e0 is 0.5 by hand)
    rows = np.vstack([EYE3, -EYE3])
    A = np.vstack([rows] * 5 + [2 * rows] * 4 + [rows])
    b = np.r_[np.ones(30), 2 * np.ones(24), [0.5], np.ones(5)]
    U = PolytopeInputSet(A, b)
    assert U._listed and len(U.vertices) == 8 and U.A.shape == (60, 3)
    assert U.support([1.0, 0.0, 0.0]) == pytest.approx(0.5, abs=1e-15)
    assert U.support([-1.0, 1.0, 1.0]) == pytest.approx(3.0, abs=1e-15)


def test_review_findings_on_scaled_sets_wheel_limits_and_intersections():
    # the docs' U4 shifted by 3 and scaled by 1000 (inputs of thousands): cvxopt and cvxpy were
    # 9e-4 and 5e-5 off the closed form (polish's near-active band was absolute, 1e-5)
    A = np.vstack([np.eye(4), -np.eye(4), np.ones((1, 4))])
    a = np.array([1.0, 2.0, 3.0, 4.0])
    U = PolytopeInputSet(A, 1000.0 * (np.r_[[1.0] * 8, 2.0] + A @ np.full(4, 3.0)))
    h = -(U.support(a) - 1e-3) / 2
    answers = [
        CBFFilter(SingleIntegrator(4), input_set=U, mode="qp", backend=backend).filter(
            np.zeros(4), np.zeros(4), h, a, 0.0
        )
        for backend in ("closed_form", "cvxopt", "cvxpy")
    ]
    for result in answers[1:]:
        assert result.status is answers[0].status
        np.testing.assert_allclose(result.u, answers[0].u, atol=1e-6 * 4000)
    # a square 2e-15 wide at the origin keeps its 4 corners (the merge floor is relative to
    # the coordinates, 1e-14 of the largest)
    E2 = np.vstack([np.eye(2), -np.eye(2)])
    tiny = PolytopeInputSet(E2, np.full(4, 1e-15))
    assert len(tiny.vertices) == 4 and tiny.support([-1.0, -1.0]) == pytest.approx(2e-15)
    with pytest.raises(FilterError, match=r"max_wheel_speed = True"):
        WheelSpeedLimit(max_wheel_speed=True)
    with pytest.raises(FilterError, match=r"cannot intersect .* with a ndarray"):
        BoxInputSet([0.0, 0.0], [1.0, 1.0]) & np.ones(2)
    with pytest.raises(FilterError, match=r"b\[1\] = nan"):
        InputSet(E2, [1.0, math.nan, 1.0, 1.0])
    assert "(m = 500)" in repr(BoxInputSet(np.zeros(500), np.ones(500)))
