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
backends :func:`polish` their answer: project u_nom onto the affine hull of the constraints the
solver found active, and keep that point only if it is feasible and no farther from u_nom (then it
is at least as close to the optimum as the solver's, by strong convexity).
"""

from __future__ import annotations

import importlib

import numpy as np

from stl_cbf.errors import FilterError

__all__ = ["BACKENDS", "BackendSolveError", "make_backend", "polish"]

#: slack below which polish() treats a constraint as active  [input units]
ACTIVE_TOL = 1e-6

#: backend name -> module (imported only when that backend is constructed)
BACKENDS = {
    "closed_form": "stl_cbf.filter_backends.closed_form",
    "cvxopt": "stl_cbf.filter_backends.cvxopt_backend",
    "cvxpy": "stl_cbf.filter_backends.cvxpy_backend",
}


class BackendSolveError(RuntimeError):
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
    return module.Backend(m, input_set)


def polish(G: np.ndarray, r: np.ndarray, w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Refine a solver's argmin ||u - w||^2 s.t. G u <= r on its active set (unit-norm rows).

    Args:
        G: constraint rows, shape (k, m), unit norm.
        r: right-hand sides, shape (k,).
        w: the point projected, shape (m,).
        u: the solver's solution, shape (m,).

    Returns:
        the polished point, or ``u`` itself if polishing does not help.
    """
    active = r - G @ u <= ACTIVE_TOL
    if not np.any(active):
        return u
    GS, rS = G[active], r[active]
    lam, *_ = np.linalg.lstsq(GS @ GS.T, GS @ w - rS, rcond=None)
    candidate = w - GS.T @ lam
    scale = 1.0 + float(np.max(np.abs(r)))
    if not np.all(G @ candidate - r <= 1e-12 * scale):
        return u
    if np.sum((candidate - w) ** 2) > np.sum((u - w) ** 2) + 1e-15:
        return u
    return candidate
