"""The barrier-certificate QP solver of the shim (shim-internal).

Every rps barrier certificate solves a least-distance QP

    min_v ‖v − v̂‖²   s.t.   A v ≤ b,           v, v̂ ∈ R^n, A ∈ R^{m×n},

which rps hands to cvxopt with tolerances loosened to 1e-2. The shim solves the same QP exactly:

1. If v̂ is feasible (A v̂ ≤ b) it is the minimiser: returned as is (the common case).
2. Otherwise w = v − v̂ solves the least-distance problem min ‖w‖ s.t. G w ≥ h with G = −A,
   h = A v̂ − b, whose dual is the non-negative least-squares problem (Lawson & Hanson, *Solving
   Least Squares Problems*, ch. 23): u* = argmin_{u ≥ 0} ‖E u − f‖, E = [Gᵀ; hᵀ] ∈ R^{(n+1)×m},
   f = e_{n+1}. With r = E u* − f: r = 0 ⇔ the constraints are inconsistent; otherwise
   w = −r_{1:n} / r_{n+1}. NNLS is scipy's compiled Lawson–Hanson active-set solver.
   It runs on a working set of rows (violated or nearly active at v̂), grown by every row the
   answer violates until none is (constraint generation: exact for a convex QP).
3. The answer is checked (A v ≤ b to 1e-9 (1 + |b|)); if NNLS fails, cvxopt with tight
   tolerances (1e-10) solves the full QP; if that fails too the QP counts as failed.

For a few robots the certificates test case 1 on Python floats before assembling A
(``_SingleIntegratorQP.nominal_is_feasible``). Timings: benchmarks/shim_speed.py.
"""

from __future__ import annotations

import numpy as np

_KERNEL: list = []  # [kernel or None], filled on first use (importing scipy.optimize costs ~0.4 s)


def _compiled_kernel():
    """scipy's compiled Lawson–Hanson kernel ``_nnls(A, b, maxiter) -> (x, rnorm, info)``
    (scipy >= 1.15), skipping ``nnls()``'s input checks; None if this scipy differs."""
    if not _KERNEL:
        kernel = None
        try:
            from scipy.optimize._nnls import _nnls as candidate

            x, _, info = candidate(np.eye(2), np.array([1.0, -1.0]), 6)
            if info == 1 and np.allclose(x, [1.0, 0.0]):
                kernel = candidate
        except (ImportError, TypeError, ValueError):  # pragma: no cover - other scipy versions
            pass
        _KERNEL.append(kernel)
    return _KERNEL[0]


FEASIBILITY_TOL = 1e-9  # per row: (A v − b)_i ≤ tol · (1 + |b_i|)


def _nnls(E: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    maxiter = 3 * E.shape[1]
    kernel = _compiled_kernel()
    try:
        if kernel is not None:
            u, _, info = kernel(E, f, maxiter)
            if info == 3:
                return None
            return u
        from scipy.optimize import nnls

        return nnls(E, f, maxiter=maxiter)[0]
    except (RuntimeError, ValueError):
        return None


def _feasible(A: np.ndarray, b: np.ndarray, v: np.ndarray) -> bool:
    violation = A @ v
    violation -= b
    violation -= FEASIBILITY_TOL * (1.0 + np.abs(b))
    return bool(violation.max(initial=-np.inf) <= 0.0)


def _solve_cvxopt(A: np.ndarray, b: np.ndarray, vhat: np.ndarray) -> np.ndarray | None:
    try:
        from cvxopt import matrix, spdiag
        from cvxopt.solvers import qp
    except ImportError:  # pragma: no cover - cvxopt is a requirement
        return None
    n = vhat.shape[0]
    options = {
        "show_progress": False,
        "abstol": 1e-10,
        "reltol": 1e-10,
        "feastol": 1e-10,
        "maxiters": 200,
    }
    try:
        sol = qp(
            spdiag(matrix(2.0, (n, 1))),
            matrix(-2.0 * vhat),
            matrix(A),
            matrix(b),
            options=options,
        )
    except (ArithmeticError, ValueError, TypeError):
        return None
    if sol["status"] != "optimal":
        return None
    v = np.array(sol["x"]).reshape(-1)
    return v if _feasible(A, b, v) else None


_INCONSISTENT = "inconsistent"
WORKING_MARGIN = 0.05  # rows with slack < margin · (1 + ‖A_i‖₁) at v̂ start in the working set
MAX_ROUNDS = 25


def _ldp(A: np.ndarray, residual: np.ndarray, vhat: np.ndarray):
    """argmin ‖v − v̂‖ s.t. A v ≤ A v̂ − residual by NNLS on the dual; v, _INCONSISTENT or None."""
    n = vhat.shape[0]
    E = np.empty((n + 1, A.shape[0]))
    np.negative(A.T, out=E[:n])
    E[n] = residual
    f = np.zeros(n + 1)
    f[n] = 1.0
    u = _nnls(E, f)
    if u is None:
        return None
    r = E @ u
    r[n] -= 1.0
    if r[n] < -1e-12:
        return vhat - r[:n] / r[n]
    if float(r @ r) < 1e-20:  # E u = f with u >= 0: these rows are inconsistent
        return _INCONSISTENT
    return None


def solve_least_distance_qp(A: np.ndarray, b: np.ndarray, vhat: np.ndarray) -> np.ndarray | None:
    """argmin_v ‖v − v̂‖² s.t. A v ≤ b, or None when infeasible or unsolvable.

    Constraint generation keeps NNLS small: solve on a working set of rows (violated or nearly
    active at v̂), add every row the answer violates, repeat. A convex QP's minimiser over a
    subset of its constraints that satisfies all of them is the full minimiser, and a subset
    that is inconsistent proves the full set inconsistent, so the result is exact.

    Args:
        A: (m, n) float array.
        b: (m,) float array.
        vhat: (n,) nominal point.

    Returns:
        (n,) minimiser (a new array), or None.
    """
    residual = A @ vhat
    residual -= b
    worst = residual.max(initial=-np.inf)
    if worst <= 0.0:
        return vhat.copy()
    if not (np.isfinite(worst) and np.isfinite(residual).all() and np.isfinite(A).all()):
        return None
    margin = WORKING_MARGIN * (1.0 + np.abs(A).sum(axis=1))
    working = residual > -margin
    for _ in range(MAX_ROUNDS):
        rows = np.flatnonzero(working)
        v = _ldp(A[rows], residual[rows], vhat)
        if v is _INCONSISTENT:
            return None
        if v is None:
            break
        slack = A @ v
        slack -= b
        violated = slack > FEASIBILITY_TOL * (1.0 + np.abs(b))
        if not violated.any():
            return v
        grown = working | violated | (slack > -margin)
        if (grown == working).all():
            break
        working = grown
    return _solve_cvxopt(A, b, vhat)
