"""cvxpy backend: the filter's QPs defined ONCE with Parameters (DPP), solved by Clarabel.

    u* = argmin_u ||u - w||^2  s.t.  a . u >= c  [and A_n u <= b_n]   (Eq. (eq:example_controller))
    proj_U(w) = argmin_u ||u - w||^2  s.t.  A_n u <= b_n

w, a, c are ``cp.Parameter``s, so each call only updates parameter values and re-solves the
cached canonical form. cvxpy and clarabel are imported when this backend is constructed, never by
``import stl_cbf``.
"""

from __future__ import annotations

import warnings

import numpy as np

from stl_cbf.errors import BackendUnavailableError
from stl_cbf.filter_backends import BackendSolveError, polish

__all__ = ["CLARABEL_SETTINGS", "Backend"]

#: Clarabel settings (passed through cvxpy): tight tolerances
CLARABEL_SETTINGS = {
    "tol_gap_abs": 1e-12,
    "tol_gap_rel": 1e-12,
    "tol_feas": 1e-12,
    "max_iter": 200,
}


def _import_cvxpy():
    try:
        import clarabel  # noqa: F401
        import cvxpy
    except ImportError as error:
        raise BackendUnavailableError(
            "backend 'cvxpy' needs cvxpy and clarabel (pip install cvxpy clarabel), which are not "
            f"installed here ({error}); use backend='closed_form' or 'cvxopt'"
        ) from error
    if cvxpy.CLARABEL not in cvxpy.installed_solvers():
        raise BackendUnavailableError(
            "cvxpy does not see the Clarabel solver; pip install clarabel, or use "
            "backend='closed_form' or 'cvxopt'"
        )
    return cvxpy


class Backend:
    """cvxpy + Clarabel reference definition of the filter's problems."""

    name = "cvxpy"

    def __init__(self, m: int, input_set: object) -> None:
        cp = _import_cvxpy()
        self._cp = cp
        self.m = m
        self.input_set = input_set
        u = cp.Variable(m, name="u")
        self._u = u
        self._w = cp.Parameter(m, name="u_nominal")
        self._a = cp.Parameter(m, name="a")  # unit normal L_g h / ||L_g h||
        self._c = cp.Parameter(name="c")  # level: a . u >= c
        objective = cp.Minimize(cp.sum_squares(u - self._w))
        cbf = self._a @ u >= self._c
        self.problems = {"halfspace": cp.Problem(objective, [cbf])}
        if input_set is not None:
            self._An, self._bn = input_set.irredundant()
            limits = self._An @ u <= self._bn
            self.problems["qp"] = cp.Problem(objective, [cbf, limits])
            self.problems["project"] = cp.Problem(objective, [limits])
        for name, problem in self.problems.items():
            if not problem.is_dpp():  # pragma: no cover - guards the definition above
                raise BackendSolveError(f"the cvxpy problem {name!r} is not DPP")

    def _solve(self, name: str, G: np.ndarray, r: np.ndarray) -> tuple:
        cp = self._cp
        problem = self.problems[name]
        try:
            with warnings.catch_warnings():  # "may be inaccurate": handled by the status below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
        except cp.error.SolverError as error:
            raise BackendSolveError(f"Clarabel failed on {name!r}: {error}") from error
        value = self._u.value
        if problem.status != cp.OPTIMAL or value is None:
            raise BackendSolveError(f"Clarabel status {problem.status!r} on {name!r}")
        if not np.all(np.isfinite(value)):
            raise BackendSolveError(f"Clarabel returned a non-finite point {value}")
        return tuple(float(v) for v in polish(G, r, self._w.value, np.asarray(value, dtype=float)))

    def halfspace(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin ||u - w||^2 s.t. a . u >= c; w, a of shape (m,), a a unit vector."""
        self._w.value = np.asarray(w, dtype=float)
        self._a.value = np.asarray(a, dtype=float)
        self._c.value = float(c)
        return self._solve("halfspace", -self._a.value[None, :], np.array([-c]))

    def project(self, w: tuple) -> tuple:
        """proj_U(w) for w of shape (m,)."""
        self._w.value = np.asarray(w, dtype=float)
        return self._solve("project", self._An, self._bn)

    def qp(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin_{u in U} ||u - w||^2 s.t. a . u >= c (feasible by the caller's check)."""
        self._w.value = np.asarray(w, dtype=float)
        self._a.value = np.asarray(a, dtype=float)
        self._c.value = float(c)
        G = np.vstack([self._An, -self._a.value[None, :]])
        return self._solve("qp", G, np.concatenate([self._bn, [-float(c)]]))
