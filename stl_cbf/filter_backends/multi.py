"""Solvers of the multi-constraint filter's QP (see :mod:`stl_cbf.multi_filter` for the problem).

Every solver gets one :class:`QPData` per call and returns u (m,). The problem is

    min_{u, delta} (u - w)^T R (u - w) + sum_i pi_i delta_i^2
    s.t.  a_i . u + sigma_i delta_i >= c_i   (i = 1..K; sigma_i = 0: no slack),   A_n u <= b_n,

and, scaled by the Cholesky factor R = L L^T (y_u = L^T (u - w), y_delta = sqrt(pi) delta), the
projection of y = 0 onto the polyhedron {G y <= r} that :func:`active_set.solve_projection` solves
exactly. ``numpy`` is that solver; ``cvxopt`` solves the same scaled problem with
``cvxopt.solvers.qp``; ``cvxpy`` states the unscaled problem with ``cp.Parameter``s (DPP, solved by
Clarabel through the canonicalise-once fast path of :mod:`cvxpy_backend`) and is the reference
definition. The interior-point answers are polished on the scaled problem (:func:`polish`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stl_cbf.errors import BackendUnavailableError
from stl_cbf.filter_backends import BackendSolveError, build, polish
from stl_cbf.filter_backends.active_set import solve_projection, solve_projection_lists

__all__ = ["MULTI_BACKENDS", "QPData", "make_multi_backend"]

MULTI_BACKENDS = ("numpy", "cvxopt", "cvxpy")

#: polish tries every subset of up to this many near-active rows (slivers of relaxed rows)
POLISH_ROWS = 7

#: up to this many variables (inputs + slacks) the exact solver runs on plain floats
SMALL = 12


@dataclass
class QPData:
    """One call's QP.

    Lists of floats (the exact solver runs on plain floats); shapes as stated.

    Attributes:
        w: nominal input, (m,).
        A: unit constraint rows a_i, (K, m) (zero rows for constraints left out).
        c: levels c_i, (K,) (-1 for rows left out).
        sigma: slack coefficients sigma_i, (K,) (0: no slack).
        with_limits: whether U's rows are part of the problem.
        G: the scaled problem's rows, (k, d) (d = m + number of slacks).
        r: its right-hand sides, (k,).
        slack_rows: indices i (into 0..K-1) of the slacks, in the order of y's last entries.
        norms: the norms of G's rows, (k,), or None.
        enabled: the indices i of the rows in G (the non-degenerate ones), in order.
    """

    w: list
    A: list
    c: list
    sigma: list
    with_limits: bool
    G: list
    r: list
    slack_rows: list
    norms: list | None = None
    enabled: list = field(default_factory=list)


def y_of_u(data: QPData, u: np.ndarray, LT: np.ndarray, sqrt_pi: np.ndarray) -> np.ndarray:
    """The scaled point y of an input u: y_u = L^T (u - w), y_delta = sqrt(pi) delta*(u).

    delta*(u) = max(0, c_i - a_i . u) / sigma_i is the best slack for a fixed u.
    """
    rows = data.slack_rows
    A, c, sigma = np.array(data.A), np.array(data.c), np.array(data.sigma)
    gap = c[rows] - A[rows] @ u
    delta = np.maximum(gap, 0.0) / sigma[rows]
    return np.concatenate([LT @ (u - np.array(data.w)), sqrt_pi[rows] * delta])


def polish_scaled(data: QPData, y: np.ndarray) -> np.ndarray:
    """:func:`polish` on the scaled problem (unit rows), from a solver's y."""
    G, r = np.array(data.G), np.array(data.r)
    norms = np.linalg.norm(G, axis=1)
    G, r = unique_rows(G / norms[:, None], r / norms)
    return polish(G, r, np.zeros(len(y)), y, max_rows=POLISH_ROWS)


def unique_rows(G: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit rows without repeats: of rows equal to 1e-12, the one with the smallest r (the
    others are implied by it). Interior-point KKT systems are singular with repeated rows."""
    keep: list[int] = []
    for i in np.argsort(r, kind="stable"):
        if all(np.max(np.abs(G[i] - G[j])) > 1e-12 for j in keep):
            keep.append(int(i))
    keep.sort()
    return G[keep], r[keep]


def is_kkt_point(G: np.ndarray, r: np.ndarray, y: np.ndarray, tol: float = 1e-9) -> bool:
    """True iff y solves min 1/2 ||y||^2 s.t. G y <= r (unit rows): feasible, and -y is a
    non-negative combination of the rows tight at y (non-negative least squares, scipy)."""
    from scipy.optimize import nnls

    scale = 1.0 + float(np.max(np.abs(y), initial=0.0))
    slack = r - G @ y
    if np.any(slack < -tol * scale):
        return False
    tight = np.flatnonzero(slack <= tol * scale)
    if len(tight) == 0:
        return bool(np.max(np.abs(y), initial=0.0) <= tol)
    _, residual = nnls(G[tight].T, -y)
    return bool(residual <= tol * scale)


class NumpyBackend:
    """The exact dual active-set solver (numpy only: the Robotarium server can run it)."""

    name = "numpy"

    def __init__(self, problem: object) -> None:
        self.problem = problem

    def solve_scaled(self, data: QPData) -> list | None:
        """y of the scaled problem, or None if it is infeasible.

        Raises:
            ActiveSetError: the filter's ``max_iter`` steps without an answer.
        """
        max_iter = self.problem.max_iter  # type: ignore[attr-defined]
        if len(data.G[0]) <= SMALL:
            return solve_projection_lists(data.G, data.r, data.norms, max_iter)
        y, _, _ = solve_projection(np.array(data.G), np.array(data.r), max_iter)
        return None if y is None else y.tolist()


class CvxoptBackend:
    """``cvxopt.solvers.qp`` on the scaled problem min 1/2 ||y||^2 s.t. G y <= r."""

    name = "cvxopt"

    def __init__(self, problem: object) -> None:
        try:
            import cvxopt
            from cvxopt import solvers
        except ImportError as error:  # pragma: no cover - cvxopt is a dependency
            raise BackendUnavailableError(
                f"backend 'cvxopt' needs the cvxopt package (pip install cvxopt): {error}"
            ) from error
        from stl_cbf.filter_backends.cvxopt_backend import OPTIONS

        self._matrix = cvxopt.matrix
        self._qp = solvers.qp
        self._options = OPTIONS

    def solve_scaled(self, data: QPData) -> np.ndarray:
        matrix = self._matrix
        G, r = np.array(data.G), np.array(data.r)
        d = G.shape[1]
        norms = np.linalg.norm(G, axis=1)
        G, r = unique_rows(G / norms[:, None], r / norms)
        sigma = max(1.0, float(np.max(np.abs(r))))  # unit-size data: y = sigma e
        status = "not run"
        for scale in (1.0, 10.0, 0.1):
            try:
                solution = self._qp(
                    matrix(scale * np.eye(d)),
                    matrix(np.zeros(d)),
                    matrix(G),
                    matrix(r / sigma),
                    options=self._options,
                )
            except (ValueError, ArithmeticError) as error:
                status = f"error {error}"
                continue
            status = solution["status"]
            if solution["x"] is None:
                continue
            y = sigma * np.array(solution["x"], dtype=float).ravel()
            if not np.all(np.isfinite(y)):
                continue
            y = polish(G, r, np.zeros(d), y, max_rows=POLISH_ROWS)
            # 'unknown' ends (e.g. a singular KKT matrix from parallel rows) are kept only with
            # an optimality certificate for the polished point
            if status == "optimal" or is_kkt_point(G, r, y):
                return y
        raise BackendSolveError(f"cvxopt did not converge on the multi-constraint QP: {status}")


class CvxpyBackend:
    """The reference definition: the unscaled QP with ``cp.Parameter``s, DPP, Clarabel.

    Parameters: w (m,), A (K, m), c (K,), sigma (K,); constants: R, pi, U's rows. One problem with
    U's rows ("limits") and one without ("free"), each canonicalised once.
    """

    name = "cvxpy"

    def __init__(self, problem: object) -> None:
        from stl_cbf.filter_backends import cvxpy_backend

        cp = cvxpy_backend._import_cvxpy()
        import clarabel
        import scipy.sparse

        m, K = problem.m, problem.K
        self.m = m
        self._cp = cp
        u = cp.Variable(m, name="u")
        delta = cp.Variable(K, name="delta")
        self._w = cp.Parameter(m, name="u_nominal")
        self._A = cp.Parameter((K, m), name="a")
        self._c = cp.Parameter(K, name="c")
        self._sigma = cp.Parameter(K, name="sigma")
        # (u - w)^T R (u - w) = ||L^T (u - w)||^2 with R = L L^T (a quad_form of a parameter
        # expression is not DPP for the QP chain)
        LT = np.linalg.cholesky(np.asarray(problem.R, dtype=float)).T
        objective = cp.Minimize(
            cp.sum_squares(LT @ (u - self._w))
            + cp.sum_squares(cp.multiply(np.sqrt(problem.penalties), delta))
        )
        rows = self._A @ u + cp.multiply(self._sigma, delta) >= self._c
        self.problems = {"free": cp.Problem(objective, [rows])}
        if problem.input_set is not None:
            An, bn = problem.input_set.irredundant()
            self.problems["limits"] = cp.Problem(objective, [rows, An @ u <= bn])
        for name, prob in self.problems.items():
            if not prob.is_dpp():  # pragma: no cover - guards the definition above
                raise BackendSolveError(f"the cvxpy problem {name!r} is not DPP")
        params = [self._w, self._A, self._c, self._sigma]
        self.canonical = {
            name: cvxpy_backend._Canonical(cp, clarabel, scipy.sparse, name, prob, params, u)
            for name, prob in self.problems.items()
        }
        self.fast = True
        self._u = u

    def theta(self, data: QPData) -> np.ndarray:
        return np.concatenate(
            [data.w, np.array(data.A, dtype=float).ravel(), data.c, data.sigma]
        ).astype(float)

    def solve_u(self, data: QPData) -> np.ndarray:
        """u (m,) from Clarabel (not polished)."""
        name = "limits" if data.with_limits else "free"
        theta = self.theta(data)
        canonical = self.canonical[name]
        if self.fast:
            return canonical.solve(theta)
        canonical.set_parameters(theta)
        cp = self._cp
        try:
            self.problems[name].solve(solver=cp.CLARABEL, **_clarabel_settings())
        except cp.error.SolverError as error:
            raise BackendSolveError(f"Clarabel failed on {name!r}: {error}") from error
        if self.problems[name].status != cp.OPTIMAL or self._u.value is None:
            raise BackendSolveError(f"Clarabel status {self.problems[name].status!r}")
        return np.asarray(self._u.value, dtype=float)


def _clarabel_settings() -> dict:
    from stl_cbf.filter_backends.cvxpy_backend import CLARABEL_SETTINGS

    return CLARABEL_SETTINGS


def make_multi_backend(name: str, problem: object):
    """The solver ``name`` for a :class:`~stl_cbf.multi_filter.SafetyFilter` ``problem``."""
    factory = {"numpy": NumpyBackend, "cvxopt": CvxoptBackend, "cvxpy": CvxpyBackend}[name]
    return build(factory, name, problem)
