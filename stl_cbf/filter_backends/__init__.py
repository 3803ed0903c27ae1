"""Solvers for the safety filter's three small problems (see :mod:`stl_cbf.safety_filter`).

Every backend answers, for a unit vector ``a`` (m,), a level ``c`` and a point ``w`` (m,):

* ``halfspace(w, a, c)`` = argmin_u ||u - w||^2 s.t. a . u >= c      (the QP without limits);
* ``project(w)``         = argmin_{u in U} ||u - w||^2                (projection onto U);
* ``qp(w, a, c)``        = argmin_{u in U} ||u - w||^2 s.t. a . u >= c (limits inside the QP;
  called only when it is feasible).

Points are tuples of m floats. ``closed_form`` is exact and dependency-free; ``cvxopt`` and
``cvxpy`` (Clarabel) import their solver lazily, on first construction.

Interior-point solutions converge like sqrt(tolerance) on degenerate problems (an active
constraint with a zero multiplier, e.g. u_nom on the extension of a box edge), so both solver
backends :func:`polish` their answer: among the projections of u_nom onto the affine hulls of
subsets of the constraints the solver found (nearly) active, the closest feasible one is the exact
optimum (as OSQP's polishing does).
"""

from __future__ import annotations

import importlib
import math
from itertools import combinations

import numpy as np

from stl_cbf.errors import FilterError, STLCBFError

__all__ = ["BACKENDS", "BackendSolveError", "build", "make_backend", "polish"]

#: slack below which polish() treats a constraint as near-active, relative to the problem's
#: size 1 + max(|r|, |u|)  [input units at size 1]: a solver's accuracy is relative, so sets
#: with inputs of thousands need a proportionally wider band (a wider band costs only subsets)
ACTIVE_TOL = 1e-5

#: backend name -> module (imported only when that backend is constructed)
BACKENDS = {
    "closed_form": "stl_cbf.filter_backends.closed_form",
    "cvxopt": "stl_cbf.filter_backends.cvxopt_backend",
    "cvxpy": "stl_cbf.filter_backends.cvxpy_backend",
}


class BackendSolveError(STLCBFError, RuntimeError):
    """A numerical backend returned no usable solution (the filter then falls back)."""


def make_backend(name: str, m: int, input_set: object):
    """Construct backend ``name`` for inputs of dimension ``m`` and the set ``input_set`` (or None).

    Raises:
        FilterError: for an unknown name.
        BackendUnavailableError: if the backend's solver is not installed.
    """
    if name not in BACKENDS:
        raise FilterError(f"backend {name!r} is unknown; choose one of {sorted(BACKENDS)}")
    module = importlib.import_module(BACKENDS[name])
    return build(module.Backend, name, m, input_set)


def build(factory, name: str, *args):
    """``factory(*args)``, with any error that is not an STLCBFError (e.g. a solver's own
    exception while canonicalising) raised as BackendSolveError naming the backend."""
    try:
        return factory(*args)
    except STLCBFError:
        raise
    except Exception as error:  # a solver library's own exception type
        raise BackendSolveError(f"backend {name!r} could not be built: {error!r}") from error


def polish(
    G: np.ndarray, r: np.ndarray, w: np.ndarray, u: np.ndarray, max_rows: int = 4
) -> np.ndarray:
    """Refine a solver's argmin ||u - w||^2 s.t. G u <= r on its near-active set (unit-norm rows).

    Let S be the rows with slack <= ACTIVE_TOL (1 + max(|r|, |u|)) at the solver's u. Every
    constraint active at the optimum u* is in S (if |u - u*| is below that band), and u* is the
    projection of w onto the affine
    hull of some subset of S; u* is also the closest feasible point to w. So the closest feasible
    point among the projections onto the subsets of S is u*. If S has more than ``max_rows``
    rows (a degenerate vertex, where many rows meet), the subsets are not listed: the exact dual
    active-set method projects w onto {G_S u <= r_S} (a relaxation of the problem, so its
    answer, if feasible for every row, is u*). If no candidate is feasible, the solver's u is
    returned unchanged.

    Args:
        G: constraint rows, shape (k, m), unit norm.
        r: right-hand sides, shape (k,).
        w: the point projected, shape (m,).
        u: the solver's solution, shape (m,).
        max_rows: the largest S whose subsets are all tried (2^|S| projections).

    Returns:
        the polished point, shape (m,).
    """
    size = 1.0 + max(float(np.max(np.abs(r))), float(np.max(np.abs(u))))
    active = np.flatnonzero(r - G @ u <= ACTIVE_TOL * size)
    tol = 1e-12 * (1.0 + float(np.max(np.abs(r))))
    best, best_distance = u, math.inf
    if len(active) <= max_rows:
        subsets = [list(c) for size in range(len(active) + 1) for c in combinations(active, size)]
    else:
        subsets = []
        from stl_cbf.errors import ActiveSetError
        from stl_cbf.filter_backends.active_set import solve_projection

        GS = G[active]
        try:
            y, _, _ = solve_projection(GS, r[active] - GS @ w)
        except ActiveSetError:
            y = None
        if y is not None and np.all(G @ (w + y) - r <= tol):
            best = w + y
            best_distance = float(np.sum(y**2))
        else:  # the projection onto the affine hull of S, as for few rows
            subsets = [list(active)]
    for subset in subsets:
        if subset:
            GS = G[subset]
            lam, *_ = np.linalg.lstsq(GS @ GS.T, GS @ w - r[subset], rcond=None)
            candidate = w - GS.T @ lam
        else:
            candidate = w
        if np.all(G @ candidate - r <= tol):
            distance = float(np.sum((candidate - w) ** 2))
            if distance < best_distance:
                best, best_distance = candidate, distance
    return best
