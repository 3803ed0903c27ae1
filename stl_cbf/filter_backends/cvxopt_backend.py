"""cvxopt backend: the same three problems as interior-point QPs (the Robotarium's only QP solver).

Each problem is min 1/2 u^T (2 I) u - 2 w^T u s.t. G u <= r, with G, r stacked from -a . u <= -c
and the input set's unit-normal rows A_n u <= b_n. Solver options are passed PER CALL
(``options=``), so the loose global ``cvxopt.solvers.options`` that rps sets at import (1e-2
tolerances) do not affect this filter.
"""

from __future__ import annotations

import numpy as np

from stl_cbf.errors import BackendUnavailableError
from stl_cbf.filter_backends import BackendSolveError

__all__ = ["OPTIONS", "Backend"]

#: per-call cvxopt options: tight tolerances, silent
OPTIONS = {
    "show_progress": False,
    "abstol": 1e-12,
    "reltol": 1e-12,
    "feastol": 1e-12,
    "maxiters": 100,
    "refinement": 2,
}


class Backend:
    """cvxopt.solvers.qp on the filter's problems."""

    name = "cvxopt"

    def __init__(self, m: int, input_set: object) -> None:
        try:
            import cvxopt
            from cvxopt import solvers
        except ImportError as error:  # pragma: no cover - cvxopt is a dependency
            raise BackendUnavailableError(
                f"backend 'cvxopt' needs the cvxopt package (pip install cvxopt): {error}"
            ) from error
        self._matrix = cvxopt.matrix
        self._qp = solvers.qp
        self.m = m
        self.input_set = input_set
        self._P = cvxopt.matrix(2.0 * np.eye(m))
        if input_set is not None:
            self._An = np.array(input_set._An, dtype=float)
            self._bn = np.array(input_set._bn, dtype=float)

    def _solve(self, w: tuple, G: np.ndarray, r: np.ndarray) -> tuple:
        matrix = self._matrix
        q = matrix(-2.0 * np.asarray(w, dtype=float))
        try:
            solution = self._qp(self._P, q, matrix(G), matrix(r), options=OPTIONS)
        except (ValueError, ArithmeticError) as error:
            raise BackendSolveError(f"cvxopt failed: {error}") from error
        if solution["x"] is None:
            raise BackendSolveError(f"cvxopt returned no solution (status {solution['status']})")
        u = np.array(solution["x"], dtype=float).ravel()
        # 'unknown' can still be accurate when the tolerances above are not reachable; accept it
        # only if the point is feasible to 1e-9.
        if solution["status"] != "optimal" and not np.all(G @ u - r <= 1e-9):
            raise BackendSolveError(f"cvxopt status {solution['status']}, infeasible point {u}")
        if not np.all(np.isfinite(u)):
            raise BackendSolveError(f"cvxopt returned a non-finite point {u}")
        return tuple(float(v) for v in u)

    def halfspace(self, w: tuple, a: tuple, c: float) -> tuple:
        return self._solve(w, -np.array([a], dtype=float), np.array([-c], dtype=float))

    def project(self, w: tuple) -> tuple:
        return self._solve(w, self._An, self._bn)

    def qp(self, w: tuple, a: tuple, c: float) -> tuple:
        G = np.vstack([self._An, -np.array([a], dtype=float)])
        r = np.concatenate([self._bn, [-c]])
        return self._solve(w, G, r)
