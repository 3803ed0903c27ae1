"""Exact closed-form backend: halfspace projection and, with input limits, active-set geometry.

For m = 2 (the unicycle) everything is plain float arithmetic:

* ``halfspace``: u = w + max(0, c - a . w) a (a is a unit vector);
* ``qp``: let p = proj_U(w). If a . p >= c, p is optimal (it is optimal over the larger set U).
  Otherwise the halfspace is active at the optimum, which is then the projection of w onto the
  chord U ∩ {a . u = c}: with q the foot of w on the line and d its direction, u = q + t* d with
  t* = clip(0, [t_lo, t_hi]) (Cyrus–Beck clipping of the line by U's edges). This enumerates the
  active sets of the 2-D problem: interior, one edge of U, the line, the line and an edge.

For m = 1, ``qp`` enumerates the active sets (:func:`stl_cbf.input_sets.enumerate_active_sets`,
k + 1 candidates); for m > 2 it is the exact dual active-set solve of
:func:`stl_cbf.input_sets.nearest_feasible` (polynomial in m, where the enumeration's
sum_{j<=m} C(k, j) candidates grow exponentially).
"""

from __future__ import annotations

import numpy as np

from stl_cbf._sums import left_dot
from stl_cbf.input_sets import enumerate_active_sets, nearest_feasible

__all__ = ["Backend"]


class Backend:
    """Closed-form solutions (no solver, no numpy on the 2-D path)."""

    name = "closed_form"

    def __init__(self, m: int, input_set: object) -> None:
        self.m = m
        self.input_set = input_set
        self._planar = m == 2

    def halfspace(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin ||u - w||^2 s.t. a . u >= c: u = w + max(0, c - a . w) a (a unit, (m,))."""
        if self._planar:
            gap = c - (a[0] * w[0] + a[1] * w[1])
            return w if gap <= 0.0 else (w[0] + gap * a[0], w[1] + gap * a[1])
        gap = c - left_dot(a, w)
        if gap <= 0.0:
            return tuple(w)
        return tuple([wi + gap * ai for wi, ai in zip(w, a, strict=True)])

    def project(self, w: tuple) -> tuple:
        """proj_U(w) for w (m,)."""
        if self._planar:
            return self.input_set.project2(w[0], w[1])
        return tuple(float(v) for v in self.input_set.project(np.array(w)))

    def qp(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin_{u in U} ||u - w||^2 s.t. a . u >= c (module docstring); w, a of shape (m,)."""
        U = self.input_set
        if not self._planar:
            G = np.vstack([U._An, -np.array(a)[None, :]])
            r = np.concatenate([U._bn, [-c]])
            wa = np.array(w, dtype=float)
            # m = 1: at most k + 1 one-row candidates, the enumeration is cheap; above,
            # polynomial in m (the enumeration is exponential)
            u = enumerate_active_sets(G, r, wa) if self.m == 1 else nearest_feasible(G, r, wa)
            if u is None:  # only on rounding at the feasibility boundary: take the best vertex
                u = U.support_point(np.array(a))  # m > 2: no vertex list (simplex on vertices)
            return tuple(float(v) for v in u)
        w0, w1 = w
        a0, a1 = a
        p0, p1 = U.project2(w0, w1)
        if a0 * p0 + a1 * p1 >= c:
            return p0, p1
        gap = c - (a0 * w0 + a1 * w1)
        q0, q1 = w0 + gap * a0, w1 + gap * a1
        d0, d1 = -a1, a0
        chord = U.chord2(q0, q1, d0, d1)
        if chord is None:  # only on rounding at the feasibility boundary: take the best vertex
            return max(U._verts, key=lambda v: a0 * v[0] + a1 * v[1])
        lo, hi = chord
        t = 0.0 if lo <= 0.0 <= hi else (lo if lo > 0.0 else hi)
        return q0 + t * d0, q1 + t * d1
