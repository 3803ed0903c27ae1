"""Solvers for the safety filter's three small problems (see :mod:`stl_cbf.safety_filter`).

Every backend answers, for a unit vector ``a`` (m,), a level ``c`` and a point ``w`` (m,):

* ``halfspace(w, a, c)`` = argmin_u ||u - w||^2 s.t. a . u >= c      (the QP without limits);
* ``project(w)``         = argmin_{u in U} ||u - w||^2                (projection onto U);
* ``qp(w, a, c)``        = argmin_{u in U} ||u - w||^2 s.t. a . u >= c (limits inside the QP;
  called only when it is feasible).

Points are tuples of m floats. ``closed_form`` is exact and dependency-free; ``cvxopt`` and
``cvxpy`` (Clarabel) import their solver lazily, on first construction.
"""

from __future__ import annotations

import importlib

from stl_cbf.errors import FilterError

__all__ = ["BACKENDS", "BackendSolveError", "make_backend"]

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
