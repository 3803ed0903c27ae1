"""cvxpy backend: the filter's QPs defined ONCE with Parameters (DPP), solved by Clarabel.

    u* = argmin_u ||u - w||^2  s.t.  a . u >= c  [and A_n u <= b_n]   (Eq. (30))
    proj_U(w) = argmin_u ||u - w||^2  s.t.  A_n u <= b_n

w, a, c are ``cp.Parameter``s. cvxpy canonicalizes each problem once, at construction, into
Clarabel's form  min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in K  (x: cvxpy's canonical
variable vector, u one slice of it). For a DPP problem P, q, A, b are affine in the parameter
vector theta = (w, a, c) and K is fixed, so the map is read off exactly from cvxpy's own
``get_problem_data`` at theta = 0 and at the unit vectors, and checked at random points (equal up
to float rounding). Each call then computes the data with a few small numpy products over a
fixed sparsity pattern and hands it to ``clarabel.DefaultSolver`` directly (``solver.update`` on
the cached solver when Clarabel allows it, as cvxpy's warm-start path does; an update that does
not end ``Solved`` is retried on a new solver; else a new solver every call) -- the same data and
settings as ``problem.solve(solver=cp.CLARABEL)``, without cvxpy's per-call ``apply_parameters``
(~65 % of a ``problem.solve`` on these 2-D problems). Only status ``Solved`` (cvxpy's OPTIMAL) is
accepted; anything else raises BackendSolveError (the filter then falls back to the closed form).
u is x[offset : offset + m], the offset from cvxpy's ``var_id_to_col``; construction checks the
fast path against ``problem.solve`` at one point per problem. ``solve_with_cvxpy`` keeps the plain
``problem.solve`` path for cross-checks (``Backend.fast = False`` routes every call through it).
cvxpy and clarabel are imported when this backend is constructed, never by ``import stl_cbf``.
"""

from __future__ import annotations

import warnings

import numpy as np

from stl_cbf.errors import BackendUnavailableError
from stl_cbf.filter_backends import BackendSolveError, polish

__all__ = ["CLARABEL_SETTINGS", "Backend"]

#: Clarabel settings (the same on the fast path and through cvxpy): tight tolerances
CLARABEL_SETTINGS = {
    "tol_gap_abs": 1e-12,
    "tol_gap_rel": 1e-12,
    "tol_feas": 1e-12,
    "max_iter": 200,
}

#: seed of the random parameter points at which the affine map is checked at construction
CHECK_SEED = 0

#: allowed |map(theta) - cvxpy(theta)| relative to 1 + max |cvxpy(theta)| (float rounding only)
MAP_RTOL = 1e-12

#: random points tried for construction's fast-path check (the first that Clarabel solves counts)
CHECK_POINTS = 5

#: allowed |u_fast - u_cvxpy| at construction's check point  [input units]
SOLUTION_TOL = 1e-8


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


def _pattern(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-major (CSC) union sparsity pattern of a (1 + k, rows, cols) stack of matrices.

    Returns:
        (rows (nnz,), cols (nnz,), indptr (cols + 1,)) with entries sorted by column, then row.
    """
    cols, rows = np.nonzero(np.any(stack != 0.0, axis=0).T)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=stack.shape[2]))])
    return rows, cols, indptr


class _Canonical:
    """Clarabel's data of one DPP problem as an exact affine map of its parameter vector theta.

    Each of triu(P), q, A, b is stored as a table T of shape (1 + k, nnz) over a fixed sparsity
    pattern (the union over the basis points), so its values at theta (k,) are [1, theta] @ T.
    """

    def __init__(self, cp, clarabel, sparse, name: str, problem, params: list, u) -> None:
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        self.name = name
        self._cp = cp
        self._clarabel = clarabel
        self._sparse = sparse
        self._problem = problem
        self._params = params
        self.k = sum(p.size for p in params)
        points = np.vstack([np.zeros(self.k), np.eye(self.k)])  # theta = 0, e_1, ..., e_k
        basis = [self._cvxpy_data(theta) for theta in points]
        Ps, qs, As, bs = (np.stack([d[i] for d in basis]) for i in range(4))
        dims = basis[0][4]
        if any(str(d[4]) != str(dims) for d in basis):  # pragma: no cover - DPP guarantees it
            raise BackendSolveError(f"the cones of {name!r} depend on the parameters")
        param_prob = basis[0][5]
        self.n = param_prob.x.size  # length of the canonical variable vector x
        self.offset = int(param_prob.var_id_to_col[u.id])  # u = x[offset : offset + m]
        self.m = u.size
        self.cones = dims_to_solver_cones(dims)

        def table(stack: np.ndarray) -> np.ndarray:  # [D(0); D(e_i) - D(0)]
            out = stack.copy()
            out[1:] -= stack[0]
            return out

        self._P_rows, self._P_cols, self._P_indptr = _pattern(Ps)
        self._A_rows, self._A_cols, self._A_indptr = _pattern(As)
        self.TP = table(Ps[:, self._P_rows, self._P_cols])
        self.TA = table(As[:, self._A_rows, self._A_cols])
        self.Tq, self.Tb = table(qs), table(bs)
        self.shape_A = As.shape[1:]
        # which of P, q, A, b depend on theta (only those are updated per call)
        self._varies = {key: bool(np.any(T[1:])) for key, T in self._tables().items()}
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        for key, value in CLARABEL_SETTINGS.items():
            setattr(self.settings, key, value)
        self.solver = None  # the cached clarabel.DefaultSolver
        self.updates = False  # whether self.solver accepts solver.update(...)
        self.use_update = True  # False: a new solver every call (the fallback path)
        self.check(np.random.default_rng(CHECK_SEED).uniform(-1.0, 1.0, size=(3, self.k)))

    def _tables(self) -> dict:
        return {"P": self.TP, "q": self.Tq, "A": self.TA, "b": self.Tb}

    def set_parameters(self, theta: np.ndarray) -> None:
        """Write theta (k,) into the cvxpy Parameters (for ``problem.solve``)."""
        start = 0
        for p in self._params:
            p.value = theta[start : start + p.size].reshape(p.shape)
            start += p.size

    def _cvxpy_data(self, theta: np.ndarray) -> tuple:
        """(triu(P) (n, n), q (n,), A (rows, n), b (rows,), dims, ParamConeProg) from cvxpy."""
        self.set_parameters(theta)
        data, _, _ = self._problem.get_problem_data(
            self._cp.CLARABEL, enforce_dpp=True, solver_opts=CLARABEL_SETTINGS
        )
        n = data["c"].size
        P = self._sparse.triu(data["P"]).toarray() if "P" in data else np.zeros((n, n))
        return (
            P,
            np.asarray(data["c"], dtype=float),
            data["A"].toarray(),
            np.asarray(data["b"], dtype=float),
            data["dims"],
            data["param_prob"],
        )

    def data(self, theta: np.ndarray) -> dict:
        """Values of triu(P), q, A, b (on the fixed patterns) at theta (k,)."""
        theta1 = np.concatenate([[1.0], theta])
        return {key: theta1 @ T for key, T in self._tables().items()}

    def matrices(self, values: dict) -> tuple:
        """(P, q, A, b) for clarabel, P and A as scipy CSC matrices with the fixed patterns."""
        csc = self._sparse.csc_matrix
        P = csc((values["P"], self._P_rows, self._P_indptr), shape=(self.n, self.n))
        A = csc((values["A"], self._A_rows, self._A_indptr), shape=self.shape_A)
        return P, values["q"], A, values["b"]

    def check(self, thetas: np.ndarray) -> None:
        """Raise BackendSolveError unless the map equals cvxpy's data at each theta (rows)."""
        for theta in thetas:
            P, q, A, b, _, _ = self._cvxpy_data(theta)
            mapped = self.matrices(self.data(theta))
            for label, got, want in zip("PqAb", mapped, (P, q, A, b), strict=True):
                got = got.toarray() if hasattr(got, "toarray") else got
                scale = 1.0 + float(np.max(np.abs(want), initial=0.0))
                if np.max(np.abs(got - want), initial=0.0) > MAP_RTOL * scale:
                    raise BackendSolveError(  # pragma: no cover - guards cvxpy's DPP promise
                        f"the affine map of {self.name!r} differs from cvxpy's {label} at "
                        f"theta={theta}"
                    )

    def solve(self, theta: np.ndarray) -> np.ndarray:
        """Clarabel's solution u (m,) at theta (k,), not polished; BackendSolveError if unsolved."""
        values = self.data(theta)
        result = None
        if self.updates and self.use_update:
            try:
                self.solver.update(**{k: v for k, v in values.items() if self._varies[k]})
                result = self.solver.solve()
            except Exception:  # an update Clarabel refuses: rebuild below
                result = None
        if result is None or result.status != self._clarabel.SolverStatus.Solved:
            # (re)build: a first call, no update support, or a retry of an unsolved update
            self.solver = self._clarabel.DefaultSolver(
                *self.matrices(values), self.cones, self.settings
            )
            allowed = getattr(self.solver, "is_data_update_allowed", None)
            self.updates = hasattr(self.solver, "update") and bool(allowed and allowed())
            result = self.solver.solve()
        if result.status != self._clarabel.SolverStatus.Solved:
            raise BackendSolveError(f"Clarabel status {result.status} on {self.name!r}")
        x = np.asarray(result.x, dtype=float)
        return x[self.offset : self.offset + self.m]


class Backend:
    """cvxpy + Clarabel reference definition of the filter's problems.

    Attributes:
        problems: name -> the ``cp.Problem`` (DPP), "halfspace" and, with an input set, "qp" and
            "project".
        canonical: name -> its ``_Canonical`` affine data map (the per-call fast path).
        fast: if False, every call goes through ``problem.solve`` instead (cross-checks).
    """

    name = "cvxpy"

    def __init__(self, m: int, input_set: object) -> None:
        cp = _import_cvxpy()
        import clarabel
        import scipy.sparse

        self._cp = cp
        self.m = m
        self.input_set = input_set
        self.fast = True
        u = cp.Variable(m, name="u")
        self._u = u
        self._w = cp.Parameter(m, name="u_nominal")
        self._a = cp.Parameter(m, name="a")  # unit normal L_g h / ||L_g h||
        self._c = cp.Parameter(name="c")  # level: a . u >= c
        objective = cp.Minimize(cp.sum_squares(u - self._w))
        cbf = self._a @ u >= self._c
        self.problems = {"halfspace": cp.Problem(objective, [cbf])}
        params = {"halfspace": [self._w, self._a, self._c]}
        if input_set is not None:
            self._An, self._bn = input_set.irredundant()
            limits = self._An @ u <= self._bn
            self.problems["qp"] = cp.Problem(objective, [cbf, limits])
            self.problems["project"] = cp.Problem(objective, [limits])
            params["qp"], params["project"] = params["halfspace"], [self._w]
        for name, problem in self.problems.items():
            if not problem.is_dpp():  # pragma: no cover - guards the definition above
                raise BackendSolveError(f"the cvxpy problem {name!r} is not DPP")
        self.canonical = {
            name: _Canonical(cp, clarabel, scipy.sparse, name, problem, params[name], u)
            for name, problem in self.problems.items()
        }
        # the fast path's u equals problem.solve's at a random point of each problem. Clarabel
        # may not reach Solved on a badly scaled U (a box 1e-9 wide, or at 1e6 from the origin):
        # then up to CHECK_POINTS points are tried, and if none solves, the unchecked fast path is
        # not used (every call goes through problem.solve; its failures fall back as any other)
        rng = np.random.default_rng(CHECK_SEED)
        for name, canonical in self.canonical.items():
            for _ in range(CHECK_POINTS):
                theta = rng.uniform(-1.0, 1.0, size=canonical.k)
                if canonical.k > m:  # a unit, c = a . p at a point p of U, a . w < c: active
                    p = np.zeros(m) if input_set is None else input_set.inner_point()
                    theta[:m] += p
                    a = theta[m : 2 * m] / np.linalg.norm(theta[m : 2 * m])
                    theta[m : 2 * m] = -a if a @ (theta[:m] - p) > 0.0 else a
                    theta[2 * m] = float(theta[m : 2 * m] @ p)
                try:
                    fast = canonical.solve(theta)
                    reference = self.solve_with_cvxpy(name, theta)
                except BackendSolveError:  # not Solved at this point: no comparison possible
                    continue
                if np.max(np.abs(fast - reference)) > SOLUTION_TOL:
                    raise BackendSolveError(  # pragma: no cover - guards the variable offset
                        f"the Clarabel fast path of {name!r} disagrees with problem.solve"
                    )
                break
            else:
                self.fast = False

    def solve_with_cvxpy(self, name: str, theta: np.ndarray) -> np.ndarray:
        """u (m,) from plain ``problem.solve(solver=cp.CLARABEL)`` at theta, not polished."""
        cp = self._cp
        problem = self.problems[name]
        self.canonical[name].set_parameters(np.asarray(theta, dtype=float))
        try:
            with warnings.catch_warnings():  # "may be inaccurate": handled by the status below
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
        except cp.error.SolverError as error:
            raise BackendSolveError(f"Clarabel failed on {name!r}: {error}") from error
        value = self._u.value
        if problem.status != cp.OPTIMAL or value is None:
            raise BackendSolveError(f"Clarabel status {problem.status!r} on {name!r}")
        return np.asarray(value, dtype=float)

    def _solve(self, name: str, theta: np.ndarray, G: np.ndarray, r: np.ndarray) -> tuple:
        if self.fast:
            value = self.canonical[name].solve(theta)
        else:
            value = self.solve_with_cvxpy(name, theta)
        if not np.all(np.isfinite(value)):
            raise BackendSolveError(f"Clarabel returned a non-finite point {value}")
        w = theta[: self.m]
        return tuple(float(v) for v in polish(G, r, w, value))

    def halfspace(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin ||u - w||^2 s.t. a . u >= c; w, a of shape (m,), a a unit vector."""
        theta = np.array([*w, *a, c], dtype=float)
        G = -theta[None, self.m : 2 * self.m]
        return self._solve("halfspace", theta, G, np.array([-float(c)]))

    def project(self, w: tuple) -> tuple:
        """proj_U(w) for w of shape (m,)."""
        return self._solve("project", np.array(w, dtype=float), self._An, self._bn)

    def qp(self, w: tuple, a: tuple, c: float) -> tuple:
        """argmin_{u in U} ||u - w||^2 s.t. a . u >= c (feasible by the caller's check)."""
        theta = np.array([*w, *a, c], dtype=float)
        G = np.vstack([self._An, -theta[None, self.m : 2 * self.m]])
        return self._solve("qp", theta, G, np.concatenate([self._bn, [-float(c)]]))
