"""Exact dual active-set solver for min 1/2 ||y||^2 s.t. G y <= r (Goldfarb and Idnani, 1983).

The multi-constraint filter (:mod:`stl_cbf.multi_filter`) maps its QP to this form (y: the
input and slacks scaled by the Cholesky factor of the cost). The method starts at the
unconstrained minimum y = 0 with no active constraint and repeatedly adds the most violated
constraint p, moving y and the multipliers along the step that keeps every active constraint
tight and every multiplier >= 0 (a "partial" step drops the active constraint whose multiplier
reaches 0 first). Each addition strictly increases the dual objective, so no active set repeats and
the method ends after finitely many steps at the exact KKT point (up to rounding), or proves the
constraints infeasible (p is a non-negative combination of the active normals that cannot move).
Only numpy; meant for a handful of variables and constraints (the filter has m + #soft variables).

Two cases have z = 0 in exact arithmetic, and rounding must not make it look non-zero: p is
itself active (rounding left its slack a few ulps below -tol), or d rows are active (they span
R^d, so every n_p is in their span). With an ill-conditioned active set (nearly dependent rows,
e.g. the best effort's shared slack column of 1e-3 next to the input limits) z . n_p can exceed
the zero-step tolerance there, and a full step would add a dependent row (a singular Gram
matrix, then "dependent active rows" or steps that cycle until ``max_iter``). So in these two
cases the full step is never taken: a partial step drops an active row (p itself, in the first
case, whose multiplier moves to lam_p), or no multiplier decreases and p is infeasible.
"""

from __future__ import annotations

import math

import numpy as np

# Left to right from 0.0 (what ``sum`` of floats does on Python 3.10 and 3.11, the server's; 3.12
# made it compensated): one result on every supported Python, and the order of the unrolled d = 3
# loop, so the two loops agree to the bit.
from stl_cbf._sums import left_sum as _sum
from stl_cbf.errors import ActiveSetError

__all__ = ["solve_projection", "solve_projection_lists"]

#: relative tolerance of "violated" (scaled by 1 + |r|) and of a zero step
TOL = 1e-12


def solve_projection(
    G: np.ndarray, r: np.ndarray, max_iter: int = 200
) -> tuple[np.ndarray | None, np.ndarray, list[int]]:
    """argmin 1/2 ||y||^2 s.t. G y <= r.

    Args:
        G: constraint rows, shape (k, d), none zero.
        r: right-hand sides, shape (k,).
        max_iter: bound on additions and drops (never reached on a well-posed problem).

    Raises:
        ActiveSetError: ``max_iter`` steps without an answer.

    Returns:
        ``(y (d,) or None if infeasible, multipliers (k,) >= 0, active indices)``; the KKT
        conditions y = -G^T lam, lam >= 0, G y <= r, lam_i (G y - r)_i = 0 hold at the answer.
    """
    k, d = G.shape
    norms = np.sqrt(np.einsum("ij,ij->i", G, G))
    tol = TOL * (1.0 + np.abs(r))
    y = np.zeros(d)
    active: list[int] = []
    lam = np.zeros(0)
    for _ in range(max_iter):
        slack = (r - G @ y) / norms  # >= 0 feasible; the most negative is the most violated
        p = int(np.argmin(slack + tol / norms))
        if slack[p] >= -tol[p] / norms[p]:
            out = np.zeros(k)
            out[active] = lam
            return y, out, active
        n_p = G[p]
        lam_p = 0.0
        while True:
            if active:
                N = G[active]  # (a, d)
                coeff = np.linalg.solve(N @ N.T, N @ n_p)  # n_p's component in the span of N
                z = n_p - N.T @ coeff
            else:
                coeff = np.zeros(0)
                z = n_p
            zz = float(z @ n_p)
            # full step: makes constraint p tight (y moves along -z, which lowers G_p y)
            t2 = (float(n_p @ y) - r[p]) / zz if zz > TOL * float(n_p @ n_p) else np.inf
            if p in active or len(active) >= d:  # z = 0 exactly: see the module docstring
                t2 = np.inf
            # partial step: the first active multiplier to reach 0 (lam - t coeff)
            t1, drop = np.inf, -1
            for j, c in enumerate(coeff):
                if c > 0.0:
                    ratio = lam[j] / c
                    if ratio < t1:
                        t1, drop = ratio, j
            if t1 == np.inf and t2 == np.inf:  # n_p is a non-negative combination: infeasible
                return None, np.zeros(k), active
            step = min(t1, t2)
            if t2 < np.inf:
                y = y - step * z
            lam = lam - step * coeff
            lam_p += step
            if t2 <= t1:
                active.append(p)
                lam = np.append(lam, lam_p)
                break
            del active[drop]
            lam = np.delete(lam, drop)
    raise _exhausted(max_iter, len(G), len(G[0]))


def _exhausted(max_iter: int, k: int, d: int) -> ActiveSetError:
    return ActiveSetError(
        f"active-set solver: no answer after max_iter = {max_iter} steps ({k} rows, {d} "
        "variables); a well-posed problem ends in fewer: pass a larger max_iter, or check for "
        "nearly parallel rows of tiny gradient"
    )


def _dependent(k: int, d: int) -> ActiveSetError:
    return ActiveSetError(
        f"active-set solver: dependent active rows ({k} rows, {d} variables): nearly parallel "
        "rows of tiny gradient; check the barriers' gradients and scaling"
    )


def _solve_small(M: list, b: list) -> list | None:
    """x with M x = b for a small square list-of-lists M (Gaussian elimination, partial pivoting);
    None if M is singular to rounding."""
    n = len(b)
    if n == 1:
        return None if M[0][0] <= 1e-300 else [b[0] / M[0][0]]
    if n == 2:  # Cramer's rule (the planar filter's usual case)
        det = M[0][0] * M[1][1] - M[0][1] * M[1][0]
        if abs(det) <= 1e-300:
            return None
        return [(b[0] * M[1][1] - M[0][1] * b[1]) / det, (M[0][0] * b[1] - M[1][0] * b[0]) / det]
    if n == 3:  # Cramer's rule with cofactors (the planar filter with one slack)
        (a, b_, c), (d, e, f), (g, h, i) = M
        co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * co0 + b_ * co1 + c * co2
        if abs(det) <= 1e-300:
            return None
        r0, r1, r2 = b
        return [
            (r0 * co0 + b_ * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det,
            (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det,
            (a * (e * r2 - r1 * h) + b_ * (r1 * g - d * r2) + r0 * co2) / det,
        ]
    A = [[*row, bi] for row, bi in zip(M, b, strict=True)]
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(A[i][col]))
        if abs(A[piv][col]) <= 1e-300:
            return None
        A[col], A[piv] = A[piv], A[col]
        inv = 1.0 / A[col][col]
        for i in range(col + 1, n):
            f = A[i][col] * inv
            if f != 0.0:
                Ai, Ac = A[i], A[col]
                for j in range(col, n + 1):
                    Ai[j] -= f * Ac[j]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        s = A[i][n] - _sum([A[i][j] * x[j] for j in range(i + 1, n)])
        x[i] = s / A[i][i]
    return x


def _partial_step(lam: list, coeff: list) -> tuple[float, int]:
    """(t1, drop): the step at which the first active multiplier lam_j - t coeff_j reaches 0,
    and its position (inf, -1 if none decreases)."""
    t1, drop = math.inf, -1
    for j, c in enumerate(coeff):
        if c > 0.0:
            ratio = lam[j] / c
            if ratio < t1:
                t1, drop = ratio, j
    return t1, drop


def _add_active(
    active: list, lam: list, gram: list, p: int, lam_p: float, rhs: list, npnp: float
) -> None:
    """Row p joins the active set with multiplier lam_p; the Gram matrix G_A G_A^T grows by
    its products with the active rows (rhs) and its squared norm (npnp)."""
    active.append(p)
    lam.append(lam_p)
    for row, value in zip(gram, rhs, strict=True):
        row.append(value)
    gram.append([*rhs, npnp])


def _drop_active(active: list, lam: list, gram: list, drop: int) -> None:
    """The active row at position ``drop`` leaves (with its multiplier, Gram row and column)."""
    del active[drop]
    del lam[drop]
    del gram[drop]
    for row in gram:
        del row[drop]


def _projection_3(G: list, r: list, norms: list | None, max_iter: int) -> list | None:
    """:func:`solve_projection_lists` for d = 3 (the planar filter with one slack: its best
    effort's phase 1), unrolled on plain floats: the same steps and the same floating-point
    operations in the same order, so the same answer to the bit."""
    rows3 = []
    scan = []  # per row: g0, g1, g2, r_i, 1 / ||g_i||, TOL (1 + |r_i|) / ||g_i||
    computed = norms is None
    if computed:
        norms = []
    sqrt = math.sqrt
    for row, nr, ri in zip(G, G if computed else norms, r, strict=True):
        g0, g1, g2 = row
        rows3.append((g0, g1, g2))
        if computed:  # _sum([v * v for v in row]), unrolled
            nr = sqrt(0.0 + g0 * g0 + g1 * g1 + g2 * g2)
            norms.append(nr)
        iv = 1.0 / nr
        scan.append((g0, g1, g2, ri, iv, TOL * (1.0 + abs(ri)) * iv))
    y0 = y1 = y2 = 0.0
    active: list[int] = []
    lam: list[float] = []
    gram: list[list[float]] = []  # G_A G_A^T, kept in step with ``active``
    for _ in range(max_iter):
        p, worst = -1, 0.0
        for i, (g0, g1, g2, ri, iv, tol) in enumerate(scan):
            s = (ri - g0 * y0 - g1 * y1 - g2 * y2) * iv + tol
            if s < worst:
                p, worst = i, s
        if p < 0:
            return [y0, y1, y2]
        n0, n1, n2 = rows3[p]
        npnp = norms[p] * norms[p]
        lam_p = 0.0
        rp = r[p]
        while True:
            if active:
                N, rhs = [], []
                for j in active:
                    u0, u1, u2 = u = rows3[j]
                    N.append(u)
                    rhs.append(u0 * n0 + u1 * n1 + u2 * n2)
                coeff = _solve_small(gram, rhs)
                if coeff is None:  # pragma: no cover - the active rows stay independent
                    raise _dependent(len(G), len(G[0]))
                z0, z1, z2 = n0, n1, n2
                for cj, (u0, u1, u2) in zip(coeff, N, strict=True):
                    z0 -= cj * u0
                    z1 -= cj * u1
                    z2 -= cj * u2
                zz = z0 * n0 + z1 * n1 + z2 * n2
            else:
                coeff = rhs = []
                z0, z1, z2 = n0, n1, n2
                zz = npnp
            t2 = (n0 * y0 + n1 * y1 + n2 * y2 - rp) / zz if zz > TOL * npnp else math.inf
            if p in active or len(active) == 3:  # z = 0 exactly (see the module docstring)
                t2 = math.inf
            t1, drop = math.inf, -1  # _partial_step, inline
            for j, cj in enumerate(coeff):
                if cj > 0.0:
                    ratio = lam[j] / cj
                    if ratio < t1:
                        t1, drop = ratio, j
            if t1 == math.inf and t2 == math.inf:
                return None
            step = t1 if t1 < t2 else t2
            if t2 < math.inf:
                y0, y1, y2 = y0 - step * z0, y1 - step * z1, y2 - step * z2
            for j, cj in enumerate(coeff):
                lam[j] -= step * cj
            lam_p += step
            if t2 <= t1:  # _add_active, inline
                active.append(p)
                lam.append(lam_p)
                for row, value in zip(gram, rhs, strict=True):
                    row.append(value)
                gram.append([*rhs, npnp])
                break
            _drop_active(active, lam, gram, drop)
    raise _exhausted(max_iter, len(G), len(G[0]))


def solve_projection_lists(
    G: list, r: list, norms: list | None = None, max_iter: int = 200
) -> list | None:
    """:func:`solve_projection` in plain floats (no numpy): for a handful of rows and variables.

    Args:
        G: k rows, each a list of d floats (none zero).
        r: k floats.
        norms: the rows' Euclidean norms (None: computed here).
        max_iter: bound on additions and drops (never reached on a well-posed problem).

    Returns:
        y (d floats), or None if the constraints are infeasible.

    Raises:
        ActiveSetError: ``max_iter`` steps without an answer, or dependent active rows.
    """
    if len(G[0]) == 3:
        return _projection_3(G, r, norms, max_iter)
    return _projection_any(G, r, norms, max_iter)


def _projection_any(G: list, r: list, norms: list | None, max_iter: int) -> list | None:
    """:func:`solve_projection_lists` for any d (generic loops; d = 2 unrolled in the scan)."""
    d = len(G[0])
    if norms is None:
        norms = [math.sqrt(_sum([v * v for v in row])) for row in G]
    inv = [1.0 / nr for nr in norms]
    tols = [TOL * (1.0 + abs(ri)) * iv for ri, iv in zip(r, inv, strict=True)]
    planar = d == 2
    y = [0.0] * d
    active: list[int] = []
    lam: list[float] = []
    gram: list[list[float]] = []  # G_A G_A^T, kept in step with ``active``
    rows = range(len(G))
    for _ in range(max_iter):
        # the most violated row at y (normalized slack below -tol)
        p, worst = -1, 0.0
        if planar:
            y0, y1 = y
            for i in rows:
                row = G[i]
                s = (r[i] - row[0] * y0 - row[1] * y1) * inv[i] + tols[i]
                if s < worst:
                    p, worst = i, s
        elif d == 3:  # the planar filter with one slack (best effort, or one soft row)
            y0, y1, y2 = y
            for i in rows:
                row = G[i]
                s = (r[i] - row[0] * y0 - row[1] * y1 - row[2] * y2) * inv[i] + tols[i]
                if s < worst:
                    p, worst = i, s
        else:
            for i in rows:
                s = (r[i] - _sum([a * b for a, b in zip(G[i], y, strict=False)])) * inv[i] + tols[i]
                if s < worst:
                    p, worst = i, s
        if p < 0:
            return y
        n_p = G[p]
        npnp = norms[p] * norms[p]
        lam_p = 0.0
        while True:
            if active:
                N = [G[j] for j in active]
                rhs = [_sum([a * b for a, b in zip(u, n_p, strict=False)]) for u in N]
                coeff = _solve_small(gram, rhs)
                if coeff is None:  # pragma: no cover - the active rows stay independent
                    raise _dependent(len(G), len(G[0]))
                z = list(n_p)
                for cj, u in zip(coeff, N, strict=False):
                    for i in range(d):
                        z[i] -= cj * u[i]
                zz = _sum([a * b for a, b in zip(z, n_p, strict=False)])
            else:
                coeff = rhs = []
                z = n_p
                zz = npnp
            t2 = (
                (_sum([a * b for a, b in zip(n_p, y, strict=False)]) - r[p]) / zz
                # p active or d active rows: z = 0 exactly (see the module docstring)
                if zz > TOL * npnp and p not in active and len(active) < d
                else math.inf
            )
            t1, drop = _partial_step(lam, coeff)
            if t1 == math.inf and t2 == math.inf:
                return None
            step = t1 if t1 < t2 else t2
            if t2 < math.inf:
                y = [yi - step * zi for yi, zi in zip(y, z, strict=False)]
            if coeff:
                lam = [lj - step * cj for lj, cj in zip(lam, coeff, strict=False)]
            lam_p += step
            if t2 <= t1:
                _add_active(active, lam, gram, p, lam_p, rhs, npnp)
                break
            _drop_active(active, lam, gram, drop)
    raise _exhausted(max_iter, len(G), len(G[0]))


def clip_polygon(polygon: list, a0: float, a1: float, c: float) -> list:
    """The part of a convex polygon (vertices in order) where a0 u0 + a1 u1 >= c.

    One Sutherland-Hodgman pass: keeps the vertices on the kept side, adds the crossing point of
    every edge whose ends lie on different sides. Also for a segment (2 vertices) or a point.

    Returns:
        the clipped polygon's vertices in the same order (empty if nothing is kept).
    """
    count = len(polygon)
    if count == 1:
        x, y = polygon[0]
        return polygon if a0 * x + a1 * y >= c else []
    for x, y in polygon:
        if a0 * x + a1 * y - c < 0.0:
            break
    else:  # the whole polygon is kept: no crossing (the pass would copy it)
        return polygon
    values = [a0 * x + a1 * y - c for x, y in polygon]
    out = []
    if count == 2:  # a segment: both ends, and the crossing point between them
        (x0, y0), (x1, y1) = polygon
        f0, f1 = values
        if f0 >= 0.0:
            out.append(polygon[0])
        if (f0 >= 0.0) != (f1 >= 0.0):
            s = f0 / (f0 - f1)
            out.append((x0 + s * (x1 - x0), y0 + s * (y1 - y0)))
        if f1 >= 0.0:
            out.append(polygon[1])
        return out
    # edge k -> j = k + 1 (mod count): vertex k if kept, then the crossing if the sides differ
    k, j = 0, 1
    for f0 in values:
        if j == count:
            j = 0
        f1 = values[j]
        if f0 >= 0.0:
            out.append(polygon[k])
            crossing = f1 < 0.0
        else:
            crossing = f1 >= 0.0
        if crossing:
            x0, y0 = polygon[k]
            x1, y1 = polygon[j]
            s = f0 / (f0 - f1)
            out.append((x0 + s * (x1 - x0), y0 + s * (y1 - y0)))
        k = j
        j += 1
    return out


def nearest_on_boundary(polygon: list, w0: float, w1: float) -> tuple[float, float]:
    """The point of a convex polygon's boundary nearest (w0, w1) (its projection if outside)."""
    count = len(polygon)
    if count == 1:
        return polygon[0]
    x0, y0 = polygon[0]
    best, bx, by = math.inf, x0, y0
    # edge k runs from vertex k to vertex k + 1 (mod count); a segment has one edge
    ends = [*polygon[1:], polygon[0]] if count > 2 else [polygon[1]]
    for x1, y1 in ends:
        ex, ey = x1 - x0, y1 - y0
        length2 = ex * ex + ey * ey
        s = ((w0 - x0) * ex + (w1 - y0) * ey) / length2 if length2 > 0.0 else 0.0
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        px, py = x0 + s * ex, y0 + s * ey
        d = (px - w0) * (px - w0) + (py - w1) * (py - w1)
        if d < best:
            best, bx, by = d, px, py
        x0, y0 = x1, y1
    return bx, by
