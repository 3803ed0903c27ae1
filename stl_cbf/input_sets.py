"""Input sets U = {u : A u <= b} for the safety filter, with exact projection and support function.

* :class:`BoxInputSet` — lower <= u <= upper; the paper's U = [-0.2, 0.2] x [-pi/4, pi/4]
  (Section V, after Eq. (30)) is ``BoxInputSet.paper()``.
* :class:`WheelSpeedLimit` — the GRITSbot's per-wheel limit on a unicycle command (v, omega):
  |v +- omega * d / 2| <= r * w_max, i.e. |v +- 0.055 omega| <= 0.2 m/s for w_max = 12.5 rad/s,
  r = 0.016 m, d = 0.11 m. The paper's box breaks it at its corners (v = 0.2, omega = pi/4 needs
  (0.2 + 0.055 pi/4) / 0.016 = 15.2 rad/s on one wheel).
* ``box & wheel`` — a :class:`PolytopeInputSet`, the intersection (here a hexagon).

Every set is a non-empty bounded polytope. Each one answers, exactly:

* ``project(u)`` — argmin_{w in U} ||w - u||;
* ``support(a)`` — max_{w in U} a . w (the filter uses it to decide exactly whether the CBF
  constraint can be met inside U), and ``support_point(a)``, a vertex attaining it;
* ``contains(u, tol)``.

Two-dimensional sets (every unicycle set) keep their vertices in counter-clockwise order and answer
with plain float arithmetic (a few microseconds); m = 1 lists its one or two end points. A box
with m > 2 answers coordinate-wise. A general polytope with m > 2 inputs lists its vertices at
construction only when the enumeration has at most ``InputSet.ENUMERATE_SUBSETS`` (10^4) m-row
subsets to try, C(k, m), and answers ``support`` from them; a larger one lists none (the
enumeration: seconds at m = 8, months at m = 20):

* construction decides validity by two HiGHS LPs (scipy's ``linprog``, imported only then):
  bounded iff rank(A) = m and some y >= 1 has A^T y = 0; non-empty iff the Chebyshev margin
  t* = max {t : A_n u + t <= b_n} (unit rows) is >= -1e-9 (1 + max |b_n|), the tolerance the
  enumeration accepts a vertex with; t* = 0 (no interior, e.g. a box with lower == upper in one
  coordinate) is accepted. Then it finds landmark vertices (the maximizers along +-e_i and 64
  seeded random directions) for the next point;
* ``support(a)`` is the simplex method on U's vertices from the landmark best along a, with
  Bland's rule: the value a . v at a vertex v = solve(A_S, b_S) whose multipliers are
  >= -1e-11 ||a||, so within 1e-11 ||a|| diam(U) plus rounding of the maximum over the points
  with A_n w <= b_n + 1e-9 (1 + max |b_n|) (the enumeration's tolerance: a row within 1e-9 of
  parallel to the tight ones is not pivoted on); a function of U and a only (HiGHS answers, at
  its 1e-7 tolerances, only if rounding defeats the method);
* ``project(u)`` is the exact dual active-set solve (:func:`nearest_feasible`);
* ``vertices`` are enumerated on first access (exact, as for m <= 2), refused with a
  :class:`~stl_cbf.errors.FilterError` when C(k, m) > ``InputSet.MAX_VERTEX_SUBSETS`` (10^6).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from stl_cbf.errors import ActiveSetError, FilterError
from stl_cbf.filter_backends.active_set import solve_projection

__all__ = ["BoxInputSet", "InputSet", "PolytopeInputSet", "WheelSpeedLimit"]

# Relative tolerance for "on the boundary" / "inside" decisions in vertex enumeration.
_GEOMETRY_TOL = 1e-12


def _kind(value: object) -> str:
    """numpy's dtype kind of ``value`` as an array ("O" if numpy cannot make one, e.g. a ragged
    nesting): the real numbers are "iuf"; complex, bool and strings are not converted."""
    try:
        return np.asarray(value).dtype.kind
    except Exception:
        return "O"


def _as_matrix(A: object, b: object) -> tuple[np.ndarray, np.ndarray]:
    for name, value in (("A", A), ("b", b)):
        kind = _kind(value)
        if kind not in "iuf":  # complex, bool, strings, objects: not silently converted
            shown = repr(value)
            raise FilterError(
                f"{name} must hold real numbers; got "
                f"{shown if len(shown) <= 200 else shown[:200] + ' ...'}"
                f"{'' if kind == 'O' else f' (dtype kind {kind!r})'}"
            )
    A = np.array(A, dtype=float, ndmin=2)
    b = np.array(b, dtype=float, ndmin=1)
    if A.ndim == 2 and A.shape[1] == 0:
        raise FilterError(f"A has shape {A.shape}: no inputs; an input set needs m >= 1 columns")
    if A.ndim != 2 or b.ndim != 1 or A.shape[0] != b.shape[0] or A.shape[0] == 0:
        raise FilterError(
            f"A has shape {A.shape} and b has shape {b.shape}; expected A (k, m) and b (k,), k >= 1"
        )
    for name, value in (("A", A), ("b", b)):
        bad = np.argwhere(~np.isfinite(value))
        if bad.size:
            where = tuple(int(i) for i in bad[0])
            raise FilterError(
                f"{name}[{', '.join(map(str, where))}] = {value[where]}: A and b must be finite "
                "(an unbounded side is no row at all; drop it)"
            )
    norms = np.linalg.norm(A, axis=1)
    if np.any(norms == 0.0):
        rows = np.flatnonzero(norms == 0.0).tolist()
        raise FilterError(f"rows {rows} of A are zero; drop them (0 <= b is not a constraint)")
    return A, b


def enumerate_active_sets(
    G: np.ndarray, r: np.ndarray, w: np.ndarray, tol: float = 1e-10
) -> np.ndarray | None:
    """Exact argmin ||u - w||^2 s.t. G u <= r by enumeration of active sets (KKT conditions).

    For every set S of at most m linearly independent rows (smallest first), the candidate
    u = w - G_S^T lam with G_S u = r_S is the optimum iff lam >= 0 and G u <= r. The QP is strictly
    convex, so the first KKT point found is the unique solution. Cost: sum_{j<=m} C(k, j) small
    solves — meant for a handful of constraints.

    Args:
        G: constraint matrix, shape (k, m).
        r: right-hand side, shape (k,).
        w: point to project, shape (m,).
        tol: feasibility / dual-sign tolerance, scaled by the row norms.

    Returns:
        the solution, shape (m,), or None if the constraints are infeasible.
    """
    k, m = G.shape
    scale = 1.0 + float(np.max(np.abs(r))) + float(np.max(np.abs(w)))
    residual = G @ w - r
    if np.all(residual <= tol * scale):
        return w.copy()
    order = range(k)
    for size in range(1, min(m, k) + 1):
        for subset in itertools.combinations(order, size):
            GS = G[list(subset)]
            gram = GS @ GS.T
            if np.linalg.matrix_rank(gram) < size:
                continue
            lam = np.linalg.solve(gram, residual[list(subset)])
            if np.any(lam < -tol * scale):
                continue
            u = w - GS.T @ lam
            if np.all(G @ u - r <= tol * scale):
                return u
    return None


def nearest_feasible(G: np.ndarray, r: np.ndarray, w: np.ndarray) -> np.ndarray | None:
    """Exact argmin ||u - w||^2 s.t. G u <= r in polynomial time (rows of G unit vectors).

    With y = u - w it is the projection of 0 onto {G y <= r - G w}, solved by the exact dual
    active-set method (:func:`stl_cbf.filter_backends.active_set.solve_projection`: each step
    one addition or drop, each a small linear solve; no enumeration of the C(k, m) active sets).
    If that solver ends without an answer (its step bound, on nearly dependent rows), the
    exhaustive :func:`enumerate_active_sets` answers instead.

    Args:
        G: constraint matrix, shape (k, m), unit rows.
        r: right-hand side, shape (k,).
        w: point to project, shape (m,).

    Returns:
        the solution, shape (m,), or None if the constraints are infeasible.
    """
    try:
        y, _, _ = solve_projection(G, r - G @ w)
    except ActiveSetError:
        return enumerate_active_sets(G, r, w)
    return None if y is None else w + y


class InputSet:
    """A non-empty bounded polytope U = {u in R^m : A u <= b}.

    Args:
        A: constraint normals, shape (k, m).
        b: offsets, shape (k,).

    Raises:
        FilterError: if the shapes disagree, an entry is not finite, a row of A is zero, or the
            polytope is empty or unbounded.
    """

    #: vertices of an m > 2 polytope are listed (on first access) only if the enumeration has at
    #: most this many m-row subsets to try, C(k, m) (~30 us each: 10^6 is about half a minute)
    MAX_VERTEX_SUBSETS = 10**6

    #: an m > 2 polytope with at most this many m-row subsets, C(k, m), lists its vertices at
    #: construction (~25 us a subset: ~0.25 s at this size) and answers support() from them (a
    #: product and a max, ~5 us); a larger one lists none and answers by the simplex method
    #: (~20-200 us a call, benchmarks/input_sets.py), so that construction never grows as
    #: C(k, m) while a set the enumeration handles quickly keeps the cheaper calls
    ENUMERATE_SUBSETS = 10_000
    _listed = False  # an m > 2 set whose vertices were listed at construction

    def __init__(self, A: object, b: object) -> None:
        self.A, self.b = _as_matrix(A, b)
        self.m = self.A.shape[1]
        # Normalized rows (unit normals) for geometry.
        norms = np.linalg.norm(self.A, axis=1)
        self._An = self.A / norms[:, None]
        self._bn = self.b / norms
        if self.m <= 2:
            self._vertices = self._compute_vertices()  # (p, m)
            if self.m == 2:
                self._setup_planar()
        else:
            # a row repeated (the same unit normal) is one constraint, its smallest offset: the
            # geometry below reads each once (a repeated row made C(k, m) count it again and
            # left the simplex method degenerate bases); A and b stay as given
            first: dict[bytes, int] = {}
            for i, row in enumerate(self._An):
                j = first.setdefault(row.tobytes(), i)
                if self._bn[i] < self._bn[j]:
                    self._bn[j] = self._bn[i]
            if len(first) < len(self._An):
                keep = sorted(first.values())
                self._An, self._bn = self._An[keep], self._bn[keep]
            # validity by two LPs; the vertices now only if they are few (C(k, m) solves:
            # seconds at m = 8), else on request
            self._check_by_lp()
            self._listed = math.comb(self._An.shape[0], self.m) <= self.ENUMERATE_SUBSETS
            if self._listed:
                self._vertices = self._enumerate_vertices()
            else:
                self._vertices = None
                self._landmarks()

    @property
    def vertices(self) -> np.ndarray:
        """U's vertices, shape (p, m) (counter-clockwise for m = 2).

        For m > 2 they are enumerated on first access (every m-row subset: C(k, m) solves) and
        kept.

        Raises:
            FilterError: for m > 2, if C(k, m) exceeds :attr:`MAX_VERTEX_SUBSETS`.
        """
        if self._vertices is None:
            self._vertices = self._lazy_vertices()
        return self._vertices

    def _lazy_vertices(self) -> np.ndarray:
        k, m = self._An.shape
        subsets = math.comb(k, m)
        if subsets > self.MAX_VERTEX_SUBSETS:
            raise FilterError(
                f"listing the vertices of {self!r} tries C({k}, {m}) = {subsets} row subsets; "
                f"refused above MAX_VERTEX_SUBSETS = {self.MAX_VERTEX_SUBSETS} (support(), "
                "support_point(), project() and the filter need none)"
            )
        return self._enumerate_vertices()

    # ----------------------------------------------------------------------------- geometry
    def _compute_vertices(self) -> np.ndarray:
        A, b, m = self._An, self._bn, self.m
        scale = 1.0 + float(np.max(np.abs(b)))
        if m == 1:
            upper = [bi / ai for ai, bi in zip(A[:, 0], b, strict=False) if ai > 0]
            lower = [bi / ai for ai, bi in zip(A[:, 0], b, strict=False) if ai < 0]
            if not upper or not lower:
                raise FilterError(f"input set {self!r} is unbounded; add lower and upper limits")
            lo, hi = max(lower), min(upper)
            if lo > hi + _GEOMETRY_TOL * scale:
                raise FilterError(f"input set {self!r} is empty: lower {lo} > upper {hi}")
            return np.array([[lo], [hi]]) if hi > lo else np.array([[lo]])
        if not self._is_bounded():
            raise FilterError(
                f"input set {self!r} is unbounded; add constraints that limit every direction"
            )
        return self._enumerate_vertices()

    def _enumerate_vertices(self) -> np.ndarray:
        """Every feasible solution of m rows held with equality (m >= 2), duplicates merged."""
        A, b, m = self._An, self._bn, self.m
        scale = 1.0 + float(np.max(np.abs(b)))
        points = []
        for subset in itertools.combinations(range(A.shape[0]), m):
            AS = A[list(subset)]
            if abs(np.linalg.det(AS)) < 1e-12:
                continue
            p = np.linalg.solve(AS, b[list(subset)])
            if np.all(A @ p <= b + 1e-9 * scale):
                points.append(p)
        if not points:
            raise FilterError(f"input set {self!r} is empty: no point satisfies A u <= b")
        # Points closer than `merge` are one vertex solved from several row subsets (rounding:
        # ~1e-16 |p| cond(A_S)). 1e-9 (1 + max |b_n|), but at most 1e-3 of the set's extent,
        # so that a set narrower than 1e-9 (1 + max |b_n|) (tiny, or narrow far from the
        # origin) keeps its distinct vertices; and not below 1e-14 of the largest coordinate
        # (~50 ulp, the rounding of the solve: a set that is one point, or one narrower than
        # that, is one vertex)
        cloud = np.array(points)
        extent = float(np.max(np.ptp(cloud, axis=0)))
        merge = min(1e-9 * scale, max(1e-3 * extent, 1e-14 * float(np.max(np.abs(cloud)))))
        unique: list[np.ndarray] = []
        for p in points:
            if all(np.max(np.abs(p - q)) > merge for q in unique):
                unique.append(p)
        vertices = np.array(unique)
        if m == 2 and len(vertices) > 2:
            center = vertices.mean(axis=0)
            angles = np.arctan2(vertices[:, 1] - center[1], vertices[:, 0] - center[0])
            vertices = vertices[np.argsort(angles)]
        return vertices

    def _is_bounded(self) -> bool:
        """True iff {d : A d <= 0} = {0}, i.e. the unit normals positively span R^m (m = 2)."""
        A = self._An
        angles = np.sort(np.arctan2(A[:, 1], A[:, 0]))
        gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * math.pi]))
        return bool(np.max(gaps) < math.pi - 1e-12)

    def _check_by_lp(self) -> None:
        """Bounded and non-empty (m > 2), by two HiGHS LPs; sets the Chebyshev centre.

        Bounded iff {d : A d <= 0} = {0}, i.e. the unit normals positively span R^m: rank m and
        some y >= 1 with A^T y = 0 (then A d <= 0 gives 0 = y . A d <= sum_i (A d)_i <= 0, so
        A d = 0 and d = 0). Non-empty iff the largest ball margin
        t* = max {t : A_n u + t <= b_n} is >= -1e-9 (1 + max |b_n|), the tolerance the vertex
        enumeration accepts a vertex with; t* = 0 is a set without interior (a box with one
        lower == upper), accepted as the enumeration accepts it.

        Raises:
            FilterError: if U is unbounded or empty (or HiGHS fails on it).
        """
        from scipy.optimize import linprog  # local import: only m > 2 polytopes need an LP

        A, b, m = self._An, self._bn, self.m
        k = A.shape[0]
        bounded = np.linalg.matrix_rank(A) == m
        if bounded:
            res = linprog(np.zeros(k), A_eq=A.T, b_eq=np.zeros(m), bounds=(1, None), method="highs")
            if res.status not in (0, 2):  # pragma: no cover - HiGHS settles a feasibility LP
                raise FilterError(
                    f"input set {self!r}: HiGHS could not decide whether it is bounded "
                    f"({res.message}); rescale A and b"
                )
            bounded = res.status == 0  # 2: no such y, some direction d != 0 has A d <= 0
        if not bounded:
            raise FilterError(
                f"input set {self!r} is unbounded; add constraints that limit every direction"
            )
        cost = np.zeros(m + 1)
        cost[m] = -1.0
        res = linprog(
            cost, A_ub=np.hstack([A, np.ones((k, 1))]), b_ub=b, bounds=(None, None), method="highs"
        )
        if res.status != 0:  # pragma: no cover - bounded, so the margin LP has a finite optimum
            raise FilterError(
                f"input set {self!r}: HiGHS could not decide whether it is empty ({res.message}); "
                "rescale A and b"
            )
        margin = float(res.x[m])
        scale = 1.0 + float(np.max(np.abs(b)))
        if margin < -1e-9 * scale:
            raise FilterError(
                f"input set {self!r} is empty: no point satisfies A u <= b (every point violates "
                f"a row by at least {-margin:.3g} after normalizing the rows); loosen b or drop "
                "the conflicting rows"
            )
        self._centre = res.x[:m].copy()
        self._bn_loose = b + 1e-9 * scale  # the enumeration's acceptance bound (_feasible)

    def _first_basis(self) -> list[int] | None:
        """m independent rows tight at one vertex, found from the centre (m > 2).

        From the Chebyshev centre, move inside the rows already tight along a direction that
        keeps them tight until another row becomes tight; after m moves the m rows define a
        vertex (U is bounded, so every direction meets a row). None if rounding defeats this
        (then :meth:`support` asks HiGHS).
        """
        A, b, m = self._An, self._bn, self.m
        x = self._centre.copy()
        basis: list[int] = []
        try:
            for _ in range(m):
                if basis:  # the first direction orthogonal to the tight rows (complete QR)
                    d = np.linalg.qr(A[basis].T, mode="complete")[0][:, len(basis)]
                else:
                    d = np.eye(m)[0]
                hit = self._ratio_test(x, d, basis)
                if hit is None:
                    d = -d
                    hit = self._ratio_test(x, d, basis)
                if hit is None:  # pragma: no cover - bounded: one of +-d meets a row
                    return None
                i, t = hit
                x = x + t * d
                basis.append(i)
            basis.sort()
            v = np.linalg.solve(A[basis], b[basis])
        except np.linalg.LinAlgError:  # pragma: no cover - the pivot bound keeps rows independent
            return None
        return basis if self._feasible(v) else None

    def _feasible(self, v: np.ndarray) -> bool:
        """A_n v <= b_n + 1e-9 (1 + max |b_n|): the vertex enumeration's acceptance test."""
        return bool(np.all(self._An @ v <= self._bn_loose))

    #: landmark directions: +-e_i and this many fixed random ones (seed LANDMARK_SEED); more
    #: landmarks, fewer pivots per support() call (m = 8, 19 rows: 5.6 pivots from the +-e_i
    #: landmarks alone, 1.8 with 64 random ones) and a longer construction
    LANDMARK_DIRECTIONS = 64
    LANDMARK_SEED = 0

    def _landmarks(self) -> None:
        """Start vertices of :meth:`support`: U's maximizers along fixed directions.

        The directions are +-e_i and LANDMARK_DIRECTIONS normal vectors drawn with
        LANDMARK_SEED; each is solved from the landmarks found before it, and every
        :meth:`support` call starts from the landmark best along its own direction, so the
        simplex method needs a pivot or two, and the answer is a function of U and a only.
        """
        m = self.m
        first = self._first_basis()
        # per landmark: its rows, its vertex solve(A_S, b_S) and A_S^{-1} (a call whose start is
        # already optimal costs a product, an argmax and one multiplier check)
        self._starts: list[tuple[int, ...]] = []
        self._start_vertices = np.empty((0, m))
        self._start_inverses = np.empty((0, m, m))
        if first is None:  # pragma: no cover - rounding defeated the walk to a vertex
            return
        rng = np.random.default_rng(self.LANDMARK_SEED)
        directions = np.vstack(
            [np.eye(m), -np.eye(m), rng.normal(size=(self.LANDMARK_DIRECTIONS, m))]
        )
        vertices, inverses = [], []
        basis: list[int] | None = first
        for e in [None, *directions]:
            if e is not None:
                _, _, basis = self._support_vertex(e)
            if basis is None or tuple(basis) in self._starts:
                continue
            try:
                inverses.append(np.linalg.inv(self._An[basis]))
            except np.linalg.LinAlgError:  # pragma: no cover - a basis is regular
                continue
            self._starts.append(tuple(basis))
            vertices.append(np.linalg.solve(self._An[basis], self._bn[basis]))
            self._start_vertices = np.array(vertices)
            self._start_inverses = np.array(inverses)

    def _ratio_test(
        self, x: np.ndarray, d: np.ndarray, basis: list[int]
    ) -> tuple[int, float] | None:
        """First row met on x + t d, t >= 0: (row, t), the smallest row on ties; None if none."""
        rate = self._An @ d
        rate[basis] = 0.0
        # rows nearly parallel to the tight ones (|rate| <= 1e-9 |d|) are not pivoted on: they
        # would make the next basis nearly singular, and a step t breaks them by at most 1e-9 t |d|
        ahead = rate > 1e-9 * float(np.linalg.norm(d))
        if not ahead.any():
            return None
        room = np.maximum(self._bn - self._An @ x, 0.0)
        steps = np.where(ahead, room / np.where(ahead, rate, 1.0), np.inf)
        row = int(np.argmin(steps))  # the first minimum: the smallest row on ties (Bland)
        return row, float(steps[row])

    #: a vertex is optimal for support(a) when its multipliers are >= -SUPPORT_DUAL_TOL ||a||
    SUPPORT_DUAL_TOL = 1e-11

    def _support_vertex(self, a: np.ndarray) -> tuple[float, np.ndarray, list[int] | None]:
        """(max_{w in U} a . w, a maximizer, its rows) for m > 2: the simplex method on vertices.

        Start at the landmark vertex (:meth:`_landmarks`) with the largest a . v, rows S tight
        (A_S v = b_S). The multipliers lam = A_S^{-T} a say whether v is optimal (lam >= 0: a is
        in the cone of the tight normals) or which row to leave (lam_j < 0: moving off row j
        raises a . w); the ratio test picks the row met first. Bland's rule (the smallest row
        index both times) rules out cycling on degenerate vertices. The maximizer is
        v = solve(A_S, b_S), as the enumeration computes it, and a . v is within
        SUPPORT_DUAL_TOL ||a|| diam(U) (plus rounding) of the maximum. If rounding defeats the
        method (no start vertex, a singular basis, the step bound), HiGHS answers instead
        (scipy's linprog at its default tolerances, 1e-7 on feasibility and on the multipliers;
        rows None).
        """
        A, b, m = self._An, self._bn, self.m
        tol = self.SUPPORT_DUAL_TOL * float(np.linalg.norm(a))
        if self._starts:  # the landmark vertex best along a (the first on ties)
            j = int(np.argmax(self._start_vertices @ a))
            if np.all(self._start_inverses[j].T @ a >= -tol):  # optimal already
                return (
                    float(a @ self._start_vertices[j]),
                    self._start_vertices[j].copy(),
                    [*self._starts[j]],
                )
            basis = list(self._starts[j])
            inverse = self._start_inverses[j]
            steps = 50 * (A.shape[0] + m)
        else:  # rounding left no start vertex: HiGHS answers
            basis, inverse, steps = [], None, 0
        for _ in range(steps):
            if inverse is None:  # a new basis (the landmark's inverse is kept)
                try:
                    inverse = np.linalg.inv(A[basis])
                except np.linalg.LinAlgError:  # pragma: no cover - pivots keep it regular
                    break
            lam = inverse.T @ a
            negative = np.flatnonzero(lam < -tol)
            if negative.size == 0:
                v = np.linalg.solve(A[basis], b[basis])
                if not self._feasible(v):  # pragma: no cover - rounding on an ill-posed U
                    break
                return float(a @ v), v, basis
            pos = int(negative[0])  # basis is sorted: the smallest row index (Bland)
            d = -inverse[:, pos]  # A_S d = -e_pos: row basis[pos] loosens, the others stay tight
            hit = self._ratio_test(inverse @ b[basis], d, basis)
            if hit is None:  # pragma: no cover - U is bounded
                break
            basis[pos] = hit[0]
            basis.sort()
            inverse = None
        from scipy.optimize import linprog  # local import: only on this rare path

        res = linprog(-a, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        if res.status != 0:  # pragma: no cover - U is non-empty and bounded
            raise FilterError(f"support of {self!r} along {a.tolist()}: HiGHS {res.message}")
        return float(-res.fun), np.asarray(res.x, dtype=float), None

    def _setup_planar(self) -> None:
        """Float tuples for the fast 2-D routines: halfspaces and counter-clockwise edges.

        Rows that hold fewer than two vertices are redundant for a polygon (e.g. the box's
        v <= 0.2 in box & wheels only touches the vertex (0.2, 0)) and are left out here.
        """
        verts = [(float(p[0]), float(p[1])) for p in self.vertices]
        tol = 1e-9 * (1.0 + float(np.max(np.abs(self.vertices))))
        rows = []
        for (a0, a1), bb in zip(self._An, self._bn, strict=True):
            on_row = sum(1 for x, y in verts if abs(a0 * x + a1 * y - bb) <= tol)
            if on_row >= 2 or len(verts) < 3:
                rows.append((float(a0), float(a1), float(bb)))
        self._half = tuple(rows)
        edges = []
        count = len(verts)
        for i in range(count if count > 2 else count - 1):
            x0, y0 = verts[i]
            x1, y1 = verts[(i + 1) % count]
            ex, ey = x1 - x0, y1 - y0
            length2 = ex * ex + ey * ey
            if length2 > 0.0:
                edges.append((x0, y0, ex, ey, 1.0 / length2))
        self._edges = tuple(edges)
        self._verts = tuple(verts)
        self._scale = 1.0 + max(abs(c) for p in verts for c in p)

    # ----------------------------------------------------------------------------- queries
    def irredundant(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit-normal rows describing U (what the solver backends use).

        Returns:
            ``(A_n (k', m), b_n (k',))`` with U = {u : A_n u <= b_n}; for m = 2 without the rows
            that hold fewer than two vertices.
        """
        if self.m == 2:
            rows = np.array(self._half, dtype=float)
            return rows[:, :2].copy(), rows[:, 2].copy()
        return self._An.copy(), self._bn.copy()

    def contains(self, u: Sequence[float] | np.ndarray, tol: float = 1e-9) -> bool:
        """True iff A u <= b + tol (row-normalized, i.e. tol is a distance in input units).

        Args:
            u: input, shape (m,).
            tol: allowed violation, in input units.
        """
        u = self._direction(u, "point")
        return bool(np.all(self._An @ u - self._bn <= tol))

    def support(self, a: Sequence[float] | np.ndarray) -> float:
        """Support function max_{w in U} a . w (attained at a vertex).

        m <= 2: the maximum over the vertices. m > 2: the simplex method on U's vertices from a
        landmark vertex (no vertex list; :meth:`_support_vertex`): the value a . v at a vertex v
        whose multipliers are >= -1e-11 ||a||, i.e. within 1e-11 ||a|| diam(U) plus rounding of
        the maximum (over A_n w <= b_n + 1e-9 (1 + max |b_n|), the enumeration's tolerance); a
        function of U and a only.

        Args:
            a: direction, shape (m,).

        Returns:
            the maximum of a . w over U.
        """
        a = self._direction(a)
        if self.m == 2:
            return self.support2(float(a[0]), float(a[1]))
        if self.m == 1:
            return float(np.max(self.vertices @ a))
        if self._listed:  # listed at construction (not on a later access: the same answers)
            return float(np.max(self._vertices @ a))
        return self._support_vertex(a)[0]

    def support_point(self, a: Sequence[float] | np.ndarray) -> np.ndarray:
        """A point of U attaining :meth:`support` (a vertex), shape (m,).

        Args:
            a: direction, shape (m,).
        """
        a = self._direction(a)
        if self.m <= 2 or self._listed:  # the first vertex of the list with the largest a . v
            return self.vertices[int(np.argmax(self.vertices @ a))]
        return self._support_vertex(a)[1]

    def _direction(self, a: Sequence[float] | np.ndarray, what: str = "direction") -> np.ndarray:
        """``a`` as a finite float vector of shape (m,): the argument of :meth:`support`,
        :meth:`support_point`, :meth:`project` and :meth:`contains`.

        Raises:
            FilterError: naming ``a`` if it is not m real finite numbers (a NaN direction would
                give -inf or NaN, a NaN point a NaN projection, a wrong length a numpy error).
        """
        try:
            raw = np.asarray(a)
        except Exception:  # e.g. a ragged nesting numpy cannot make an array of
            raw = None
        if raw is None or raw.dtype.kind not in "iuf" or raw.shape != (self.m,):
            raise FilterError(
                f"{what} {a!r} must be {self.m} real numbers (one per input of U), shape "
                f"({self.m},)"
            )
        v = raw.astype(float)
        if not np.all(np.isfinite(v)):
            raise FilterError(f"{what} {v.tolist()} must be finite (no NaN or inf)")
        return v

    def inner_point(self) -> np.ndarray:
        """A point of U away from its boundary where U has an interior, shape (m,).

        The mean of the vertices if they were listed at construction (every m <= 2 set, and
        m > 2 sets with at most :attr:`ENUMERATE_SUBSETS` row subsets), else the Chebyshev
        centre (the centre of the largest ball in U, from the construction's LP; on U's affine
        hull if U has no interior).
        """
        if self.m <= 2 or self._listed:
            return np.mean(self._vertices, axis=0)
        return self._centre.copy()

    def support_range2(self, a0: float, a1: float) -> tuple[float, float]:
        """(min, max) of a . w over U for m = 2 (one pass over the vertices)."""
        lo, hi = math.inf, -math.inf
        for x, y in self._verts:
            value = a0 * x + a1 * y
            if value > hi:
                hi = value
            if value < lo:
                lo = value
        return lo, hi

    def support2(self, a0: float, a1: float) -> float:
        """:meth:`support` for m = 2 with float arguments (no numpy)."""
        best = -math.inf
        for x, y in self._verts:
            value = a0 * x + a1 * y
            if value > best:
                best = value
        return best

    def project(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """Euclidean projection argmin_{w in U} ||w - u||, exact.

        Args:
            u: point, shape (m,).

        Returns:
            the closest point of U, shape (m,).
        """
        w = self._direction(u, "point")
        if self.m == 2:
            return np.array(self.project2(float(w[0]), float(w[1])))
        if self.m == 1:  # k candidate sets of one row: the enumeration is the cheap exact way
            result = enumerate_active_sets(self._An, self._bn, w)
        else:  # polynomial in m (the enumeration is exponential)
            result = nearest_feasible(self._An, self._bn, w)
        if result is None:  # pragma: no cover - the set was checked non-empty on construction
            raise FilterError(f"input set {self!r} is empty")
        return result

    def project2(self, u0: float, u1: float) -> tuple[float, float]:
        """:meth:`project` for m = 2 with float arguments: inside test, else nearest edge point."""
        tol = 1e-12 * self._scale
        for a0, a1, bb in self._half:
            if a0 * u0 + a1 * u1 - bb > tol:
                break
        else:
            return u0, u1
        best = (math.inf, u0, u1)
        for x0, y0, ex, ey, inv in self._edges:
            s = ((u0 - x0) * ex + (u1 - y0) * ey) * inv
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            px, py = x0 + s * ex, y0 + s * ey
            d = (px - u0) * (px - u0) + (py - u1) * (py - u1)
            if d < best[0]:
                best = (d, px, py)
        if not self._edges:  # a single point
            return self._verts[0]
        return best[1], best[2]

    def chord2(self, p0: float, p1: float, d0: float, d1: float) -> tuple[float, float] | None:
        """Interval [t_lo, t_hi] of the line p + t d inside U (m = 2), or None if it misses U.

        Cyrus–Beck clipping against every halfspace.

        Args:
            p0, p1: a point of the line.
            d0, d1: its direction.
        """
        lo, hi = -math.inf, math.inf
        tol = 1e-12 * self._scale
        for a0, a1, bb in self._half:
            rate = a0 * d0 + a1 * d1
            room = bb - (a0 * p0 + a1 * p1)
            if -1e-15 <= rate <= 1e-15:
                if room < -tol:
                    return None
                continue
            t = room / rate
            if rate > 0.0:
                if t < hi:
                    hi = t
            elif t > lo:
                lo = t
        if lo > hi:
            if lo - hi <= tol:
                mid = 0.5 * (lo + hi)
                return mid, mid
            return None
        return lo, hi

    # ----------------------------------------------------------------------------- algebra
    def __and__(self, other: InputSet) -> InputSet:
        """Intersection U1 & U2 = {u : A1 u <= b1, A2 u <= b2}."""
        if not isinstance(other, InputSet):
            # not NotImplemented: numpy's reflected & would then try the set element-wise and
            # raise a TypeError about floats
            raise FilterError(
                f"cannot intersect {self!r} with a {type(other).__name__}; make it an input set "
                "first, e.g. InputSet(A, b)"
            )
        if other.m != self.m:
            raise FilterError(
                f"cannot intersect input sets of dimension {self.m} and {other.m}; "
                "both must constrain the same input vector"
            )
        return PolytopeInputSet(np.vstack([self.A, other.A]), np.concatenate([self.b, other.b]))

    def __repr__(self) -> str:
        k, m = self.A.shape
        if k * (m + 1) <= 40:  # small sets in full (every m <= 2 set of the paper)
            return f"{type(self).__name__}(A={self.A.tolist()}, b={self.b.tolist()})"
        # larger ones by shape and their first rows, so that an error message stays readable
        return (
            f"{type(self).__name__}(A={self.A[:3].tolist()} ... ({k} rows, m = {m}), "
            f"b={self.b[:3].tolist()} ...)"
        )


class PolytopeInputSet(InputSet):
    """A general polytope {u : A u <= b}; the type of an intersection ``U1 & U2``."""


class BoxInputSet(InputSet):
    """Box lower <= u <= upper.

    Args:
        lower: lower bounds, shape (m,).
        upper: upper bounds, shape (m,), each >= the lower bound.

    Raises:
        FilterError: if the shapes disagree, a bound is not finite, or lower > upper.
    """

    def __init__(self, lower: Sequence[float], upper: Sequence[float]) -> None:
        for name, value in (("lower", lower), ("upper", upper)):
            if _kind(value) not in "iuf":
                raise FilterError(f"box {name} {value!r} must be real numbers")
        lo = np.array(lower, dtype=float, ndmin=1)
        hi = np.array(upper, dtype=float, ndmin=1)
        if lo.ndim != 1 or lo.shape != hi.shape:
            raise FilterError(f"lower {lo.shape} and upper {hi.shape} must both have shape (m,)")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise FilterError(f"box bounds must be finite; got lower={lo}, upper={hi}")
        if np.any(lo > hi):
            raise FilterError(f"box lower {lo.tolist()} exceeds upper {hi.tolist()}; swap them")
        if lo.shape[0] == 0:
            raise FilterError("lower and upper are empty; a box needs at least one input (m >= 1)")
        self.lower = lo
        self.upper = hi
        m = lo.shape[0]
        eye = np.eye(m)
        if m <= 2:
            super().__init__(np.vstack([eye, -eye]), np.concatenate([hi, -lo]))
        else:
            # Non-empty and bounded by construction; its 2^m vertices are listed only if asked
            # (the generic enumeration tries C(2m, m) row subsets: minutes at m = 13). Support
            # and projection are coordinate-wise, so the filter never needs them.
            self.A, self.b = np.vstack([eye, -eye]), np.concatenate([hi, -lo])
            self.m = m
            self._An, self._bn = self.A, self.b
            self._vertices = None
        self._lo = tuple(float(v) for v in lo)
        self._hi = tuple(float(v) for v in hi)

    #: a box with more inputs lists no vertices (2^m of them)
    MAX_VERTEX_DIMENSION = 16

    def _lazy_vertices(self) -> np.ndarray:
        if self.m > self.MAX_VERTEX_DIMENSION:
            raise FilterError(
                f"{self!r} has 2^{self.m} vertices; listing them is refused above m = "
                f"{self.MAX_VERTEX_DIMENSION} (support() and project() need none)"
            )
        corners = itertools.product(*zip(self.lower.tolist(), self.upper.tolist(), strict=True))
        return np.unique(np.array(list(corners), dtype=float), axis=0)

    @classmethod
    def paper(cls) -> BoxInputSet:
        """The paper's U = [-0.2, 0.2] x [-pi/4, pi/4] (v [m/s], omega [rad/s])."""
        return cls([-0.2, -math.pi / 4], [0.2, math.pi / 4])

    def support(self, a: Sequence[float] | np.ndarray) -> float:
        a = self._direction(a)
        return float(np.sum(np.where(a > 0, a * self.upper, a * self.lower)))

    def support_point(self, a: Sequence[float] | np.ndarray) -> np.ndarray:
        if self.m <= 2:
            return super().support_point(a)
        # the corner taking upper where a_i > 0, else lower (the first of the sorted corners)
        return np.where(self._direction(a) > 0, self.upper, self.lower)

    def inner_point(self) -> np.ndarray:
        if self.m <= 2:
            return super().inner_point()
        return 0.5 * (self.lower + self.upper)

    def support2(self, a0: float, a1: float) -> float:
        lo, hi = self._lo, self._hi
        return (a0 * hi[0] if a0 > 0 else a0 * lo[0]) + (a1 * hi[1] if a1 > 0 else a1 * lo[1])

    def project(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        return np.clip(self._direction(u, "point"), self.lower, self.upper)

    def project2(self, u0: float, u1: float) -> tuple[float, float]:
        lo, hi = self._lo, self._hi
        return (
            lo[0] if u0 < lo[0] else (hi[0] if u0 > hi[0] else u0),
            lo[1] if u1 < lo[1] else (hi[1] if u1 > hi[1] else u1),
        )

    def __and__(self, other: InputSet) -> InputSet:
        if isinstance(other, BoxInputSet) and other.m == self.m:
            lo = np.maximum(self.lower, other.lower)
            hi = np.minimum(self.upper, other.upper)
            if np.any(lo > hi):
                raise FilterError(f"the boxes {self!r} and {other!r} do not intersect")
            return BoxInputSet(lo, hi)
        return super().__and__(other)

    def __repr__(self) -> str:
        if self.m <= 8:
            return f"BoxInputSet(lower={self.lower.tolist()}, upper={self.upper.tolist()})"
        return (
            f"BoxInputSet(lower={self.lower[:3].tolist()} ..., upper={self.upper[:3].tolist()}"
            f" ... (m = {self.m}))"
        )


class WheelSpeedLimit(InputSet):
    """Per-wheel speed limit of a differential-drive robot, on unicycle commands u = (v, omega).

    Wheel speeds are (v +- omega d / 2) / r, so the set is |v +- omega d / 2| <= r w_max
    (a rhombus in the (v, omega) plane).

    Args:
        max_wheel_speed: w_max [rad/s]; default 12.5, the GRITSbot's.
        wheel_radius: r [m]; default 0.016.
        base_length: d, distance between the wheels [m]; default 0.11 (rps 2.1.0).

    Raises:
        FilterError: if a parameter is not a finite number > 0.
    """

    def __init__(
        self,
        max_wheel_speed: float = 12.5,  # [rad/s]
        wheel_radius: float = 0.016,  # [m]
        base_length: float = 0.11,  # [m]
    ) -> None:
        for name, value in (
            ("max_wheel_speed", max_wheel_speed),
            ("wheel_radius", wheel_radius),
            ("base_length", base_length),
        ):
            if not (
                isinstance(value, (int, float))
                and not isinstance(value, bool)  # True is an int, not a speed
                and math.isfinite(value)
                and value > 0
            ):
                raise FilterError(f"{name} = {value!r}: must be a finite number > 0")
        self.max_wheel_speed = float(max_wheel_speed)
        self.wheel_radius = float(wheel_radius)
        self.base_length = float(base_length)
        half = self.base_length / 2.0
        v_max = self.wheel_radius * self.max_wheel_speed  # [m/s]
        A = [[1.0, half], [1.0, -half], [-1.0, -half], [-1.0, half]]
        super().__init__(A, [v_max] * 4)

    def wheel_speeds(self, u: Sequence[float]) -> tuple[float, float]:
        """(right, left) wheel speeds [rad/s] of the command u = (v, omega)."""
        v, omega = float(u[0]), float(u[1])
        half = self.base_length / 2.0
        return (v + omega * half) / self.wheel_radius, (v - omega * half) / self.wheel_radius

    def __repr__(self) -> str:
        return (
            f"WheelSpeedLimit(max_wheel_speed={self.max_wheel_speed}, "
            f"wheel_radius={self.wheel_radius}, base_length={self.base_length})"
        )
