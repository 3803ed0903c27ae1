"""A safety filter with several CBFs, an input weighting R and soft constraints.

For x_dot = f(x) + g(x) u (Eq. (1)) and barriers h_1..h_K
(:mod:`stl_cbf.barriers`: the expert tube, discs, halfspaces, agent distances, user functions,
high-order CBFs), each with its class-K gain alpha_i, the filter solves at (x, t)

    min_{u, delta}  (u - u_nom)^T R (u - u_nom) + sum_{i soft} pi_i delta_i^2
    s.t.  L_f h_i + L_g h_i . u + dh_i/dt + alpha_i(h_i) + delta_i >= 0   (delta_i = 0 if hard)
          u in U                                           (mode "qp"; "project": u = proj_U(u*))

(Eq. (30) with K constraints). A soft constraint's slack delta_i is in units of
h_dot and costs pi_i delta_i^2 (``Barrier(soft=True, penalty=pi_i)``, default
:data:`~stl_cbf.barriers.DEFAULT_PENALTY`).

Best effort (never NaN, never an exception for a degenerate state):

* ||L_g h_i|| <= ``degenerate_tol``: row i does not depend on u; it is left out of the QP and
  reported ``degenerate``. It holds if L_f h_i + dh_i/dt + alpha_i(h_i) >= 0 (status UNCONTROLLED:
  nothing the filter did kept it), else it is violated whatever u is (status RELAXED; a soft
  row: SOFTENED).
* The hard rows and U have no common point: the largest violation first, then the distance to
  u_nom. Phase 1 (exact solver): one slack t in input units shared by the normalized hard rows
  (a_i . u + t >= c_i, a_i = L_g h_i / ||L_g h_i||), cost ``relax_penalty * t**2`` (default
  :data:`RELAX_PENALTY`) + (u - u_nom)^T R (u - u_nom), at u_1. Phase 2 (the chosen backend): the
  QP above with each hard level lowered to min(c_i, a_i . u_1) - :data:`RELAX_MARGIN` (feasible
  at u_1, and well scaled for the interior-point solvers). With one hard row this is
  CBFFilter's best effort (the point of U nearest u_nom within RELAX_MARGIN of the supporting
  face), up to O(1 / relax_penalty). Status RELAXED. Feasibility is decided by the exact
  active-set solver for every backend, so every backend takes the same branch.

Statuses, first that applies: RELAXED; CLIPPED (mode "project": the projection onto U broke a hard
row); SOFTENED (a soft row used its slack); UNCONTROLLED (a hard row was degenerate); OK.

Backends (:mod:`stl_cbf.filter_backends.multi`): ``"numpy"`` (an exact dual active-set solver;
with one hard row and R proportional to I the closed form of :class:`~stl_cbf.CBFFilter`; with
m = 2, R proportional to I, U given and hard rows only, U's polygon clipped by every row and the
nearest boundary point, which also decides feasibility for every backend),
``"cvxopt"`` (the Robotarium server's solver) and ``"cvxpy"`` (Clarabel, DPP, the reference
definition, imported only when chosen). A failing numerical backend falls back to the numpy
answer (``fallback=True``), and so does one whose u differs from the exact solver's by more than
:data:`AGREE_TOL` (1 + max |u|): an interior-point method can report "optimal" far from the
optimum on badly scaled data (a box 1e8 wide), so its answer is always compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from stl_cbf._checks import is_real, real_vector
from stl_cbf._sums import left_sum
from stl_cbf._sums import pair_dot as _dot
from stl_cbf.barriers import Barrier
from stl_cbf.dynamics import ControlAffine, Unicycle
from stl_cbf.errors import ActiveSetError, FilterError
from stl_cbf.filter_backends import BackendSolveError
from stl_cbf.filter_backends.active_set import clip_polygon, nearest_on_boundary
from stl_cbf.filter_backends.closed_form import Backend as ClosedForm
from stl_cbf.filter_backends.multi import (
    MULTI_BACKENDS,
    QPData,
    make_multi_backend,
    polish_scaled,
    y_of_u,
)
from stl_cbf.input_sets import InputSet
from stl_cbf.safety_filter import FEASIBILITY_TOL, FilterStatus, check_input_set

__all__ = [
    "ACTIVE_TOL",
    "AGREE_TOL",
    "RELAX_PENALTY",
    "ConstraintReport",
    "SafetyFilter",
    "SafetyResult",
]

#: penalty of the hard rows' shared slack when no input satisfies them all (input units^-2)
RELAX_PENALTY = 1e6
#: phase 2 of the best effort keeps a_i . u >= min(c_i, a_i . u_1) - RELAX_MARGIN  [input units]
RELAX_MARGIN = 1e-6
#: a numerical backend's u farther than this (times 1 + max |u|) from the exact solver's is
#: replaced by it, flagged ``fallback``  [input units]
AGREE_TOL = 1e-6
#: a row whose normalized slack is at most this is reported active  [input units]
ACTIVE_TOL = 1e-9
#: default bound on the exact active-set solver's steps (never reached on a well-posed problem)
MAX_ITER = 200


class ConstraintReport(NamedTuple):
    """One barrier's row at the returned u (a named tuple: cheap to build at every call).

    Attributes:
        name: the barrier's name.
        h: h_i(x, t) (psi_1 for a :class:`~stl_cbf.barriers.HighOrderBarrier`).
        value: L_f h_i + L_g h_i . u + dh_i/dt + alpha_i(h_i) at u; >= 0: the CBF inequality holds.
            A row that is tight at u can show a rounding residual below 0: a hard row counts as
            held (status OK) while value >= -FEASIBILITY_TOL ||L_g h_i||.
        slack: delta_i used (h_dot units for a soft row, input units for a relaxed hard row).
        active: the row (with its slack) is tight at u.
        soft: the row is soft.
        degenerate: ||L_g h_i|| <= degenerate_tol (u cannot change the row).
    """

    name: str
    h: float
    value: float
    slack: float
    active: bool
    soft: bool
    degenerate: bool


@dataclass(frozen=True)
class SafetyResult:
    """One call's answer.

    Attributes: ``u`` (m,), ``status`` (a FilterStatus), ``backend``, ``constraints`` (one
    :class:`ConstraintReport` per barrier, in order; ``result["tube"]`` finds one by name),
    ``fallback`` (the numerical backend failed; the exact numpy answer was used),
    ``projected`` (RELAXED only: phase 1 of the best effort found no answer, so its point u_1,
    whose values set the relaxed levels, is proj_U(u_nom), not the least violation).
    """

    u: np.ndarray
    status: FilterStatus
    backend: str
    constraints: tuple[ConstraintReport, ...]
    fallback: bool = False
    projected: bool = False

    def __getitem__(self, name: str) -> ConstraintReport:
        for report in self.constraints:
            if report.name == name:
                return report
        raise KeyError(f"no constraint named {name!r}; have {[c.name for c in self.constraints]}")

    @property
    def satisfied(self) -> bool:
        """True iff status is OK."""
        return self.status is FilterStatus.OK


def _weight(R: Any, m: int) -> np.ndarray:
    if R is None:
        return np.eye(m)
    if is_real(R):
        R = float(R) * np.eye(m)
    R = np.asarray(R)
    if R.dtype.kind not in "fiu":
        raise FilterError(f"R has dtype {R.dtype}; pass real numbers")
    R = R.astype(float)
    if R.shape == (m,):
        R = np.diag(R)
    if R.shape != (m, m):
        raise FilterError(f"R has shape {R.shape}; expected a scalar, ({m},) or ({m}, {m})")
    if not np.all(np.isfinite(R)) or not np.allclose(R, R.T, rtol=0, atol=1e-12):
        raise FilterError(f"R = {R.tolist()} must be finite and symmetric")
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.max(np.abs(R)))):
        raise FilterError(f"R = {R.tolist()} is not positive definite; the cost needs R > 0")
    return R


class SafetyFilter:
    """Minimally modify a nominal command so that every barrier's CBF inequality holds.

    Args:
        dynamics: a :class:`~stl_cbf.dynamics.ControlAffine` model.
        barriers: one or more :class:`~stl_cbf.barriers.Barrier` (each with its alpha, soft,
            penalty, name).
        input_set: an :class:`~stl_cbf.input_sets.InputSet` of dimension m, or None.
        R: input weighting, symmetric positive definite: None (identity), a scalar, a diagonal
            (m,) or a matrix (m, m).
        mode: ``"qp"`` (U inside the QP) or ``"project"`` (the paper's order: QP, then proj_U).
        backend: ``"numpy"``, ``"cvxopt"`` or ``"cvxpy"``.
        degenerate_tol: ||L_g h_i|| at or below this counts as L_g h_i = 0.
        relax_penalty: the penalty of hard rows' slacks when they cannot all hold, > 0.
        max_iter: bound on the exact active-set solver's steps per solve (integer >= 1; never
            reached on a well-posed problem).

    Raises:
        FilterError: for any inconsistent argument (the message says what was got and the fix).
        BackendUnavailableError: if the backend's solver is not installed.
    """

    def __init__(
        self,
        dynamics: ControlAffine,
        barriers: Sequence[Barrier],
        input_set: InputSet | None = None,
        R: Any = None,
        mode: str = "qp",
        backend: str = "numpy",
        degenerate_tol: float = 1e-12,
        relax_penalty: float = RELAX_PENALTY,
        max_iter: int = MAX_ITER,
    ) -> None:
        if not isinstance(dynamics, ControlAffine):
            raise FilterError(f"dynamics = {dynamics!r}: pass a ControlAffine model")
        if isinstance(barriers, Barrier):
            barriers = [barriers]
        if isinstance(barriers, (str, bytes)) or not isinstance(barriers, Sequence):
            raise FilterError(f"barriers = {barriers!r}: pass a list of Barrier objects")
        if not barriers:
            raise FilterError("barriers is empty; pass at least one Barrier")
        names = []
        for i, b in enumerate(barriers):
            if not isinstance(b, Barrier):
                raise FilterError(f"barriers[{i}] = {b!r} is not a Barrier (stl_cbf.barriers)")
            b.check_dynamics(dynamics)
            if b.required_dimension() > dynamics.n:
                raise FilterError(
                    f"barriers[{i}] = {b!r} reads state index {b.required_dimension() - 1}; the "
                    f"dynamics have n = {dynamics.n}"
                )
            names.append(b.name or f"{type(b).__name__}[{i}]")
        if len(set(names)) != len(names):
            raise FilterError(f"barrier names {names} repeat; give each a unique name")
        if mode not in ("qp", "project"):
            raise FilterError(f"mode = {mode!r}; choose 'qp' or 'project'")
        if backend not in MULTI_BACKENDS:
            raise FilterError(f"backend = {backend!r}; choose one of {list(MULTI_BACKENDS)}")
        check_input_set(input_set, dynamics.m)
        if not (is_real(degenerate_tol) and math.isfinite(degenerate_tol) and degenerate_tol >= 0):
            raise FilterError(f"degenerate_tol = {degenerate_tol!r}: must be finite and >= 0")
        if not (is_real(relax_penalty) and math.isfinite(relax_penalty) and relax_penalty > 0):
            raise FilterError(f"relax_penalty = {relax_penalty!r}: must be finite and > 0")
        if not (isinstance(max_iter, (int, np.integer)) and not isinstance(max_iter, bool)) or (
            max_iter < 1
        ):
            raise FilterError(f"max_iter = {max_iter!r}: must be an integer >= 1")
        self.dynamics = dynamics
        self.barriers = tuple(barriers)
        self.names = tuple(names)
        self.m = m = dynamics.m
        self.n = dynamics.n
        self.K = len(barriers)
        self.input_set = input_set
        self.mode = mode
        self.backend_name = backend
        self.degenerate_tol = float(degenerate_tol)
        self.relax_penalty = float(relax_penalty)
        self.max_iter = int(max_iter)
        #: this call's phase 1 fell back to proj_U(u_nom) (set by _relaxed_rows, read by filter)
        self._projected = False
        self.R = _weight(R, m)
        self.R.setflags(write=False)
        self._identity_like = bool(np.allclose(self.R, self.R[0, 0] * np.eye(m), rtol=0, atol=0))
        L = np.linalg.cholesky(self.R)  # R = L L^T
        self._LT = L.T
        self._LinvT = np.linalg.inv(L).T  # u - w = L^-T y_u
        self._soft = tuple(bool(b.soft) for b in barriers)  # plain bools: read per row, per call
        self._any_soft = any(self._soft)
        self._unicycle = type(dynamics) is Unicycle  # exactly the class (a subclass may differ)
        #: slack penalty of each row: pi_i (soft) or relax_penalty (hard, when relaxed)
        self.penalties = np.array([b.penalty if b.soft else self.relax_penalty for b in barriers])
        self._sqrt_pi = np.sqrt(self.penalties)
        self._sqrt_pi_list = self._sqrt_pi.tolist()
        self._LinvT_rows = (
            None if self._identity_like and self.R[0, 0] == 1.0 else (self._LinvT.tolist())
        )
        if input_set is not None:
            An, bn = input_set.irredundant()
            self._An, self._bn = An, bn
            self._An_scaled = An @ self._LinvT
            self._An_rows = [tuple(row) for row in An.tolist()]
            self._bn_list = bn.tolist()
            self._An_scaled_rows = self._An_scaled.tolist()
            self._An_scaled_rows_t = [[*row, 0.0] for row in self._An_scaled_rows]
        self._closed = ClosedForm(m, input_set) if self._identity_like else None
        self._planar = m == 2 and self._identity_like and input_set is not None
        self._U_polygon = list(input_set._verts) if self._planar else None
        self._numpy = make_multi_backend("numpy", self)
        self._backend = self._numpy if backend == "numpy" else make_multi_backend(backend, self)

    # ----------------------------------------------------------------------------- rows
    def _rows(self, xs: list, t: float) -> list:
        """Per barrier: (h, lf + h_t + alpha(h) =: b, lg tuple, ||lg||)."""
        out = []
        isfinite = math.isfinite
        if self._unicycle:  # Unicycle.lie_derivatives' arithmetic, cos and sin taken once per call
            theta = float(xs[2])
            cos_t, sin_t = math.cos(theta), math.sin(theta)
            for i, barrier in enumerate(self.barriers):
                h, grad, h_t = barrier.evaluate(xs, t)
                lg0 = float(grad[0]) * cos_t + float(grad[1]) * sin_t
                lg1 = float(grad[2])
                gain = barrier.gain
                base = 0.0 + h_t + (gain * h if gain is not None else barrier.alpha(h))
                norm = math.hypot(lg0, lg1)
                if not (isfinite(base) and isfinite(norm)):
                    self._bad_row(i, h, 0.0, (lg0, lg1), h_t)
                out.append((h, base, (lg0, lg1), norm))
            return out
        lie = self.dynamics.lie_derivatives
        for i, barrier in enumerate(self.barriers):
            h, grad, h_t = barrier.evaluate(xs, t)
            lf, lg = lie(xs, grad)
            gain = barrier.gain
            base = lf + h_t + (gain * h if gain is not None else barrier.alpha(h))
            norm = math.hypot(*lg)
            if not (isfinite(base) and isfinite(norm)):
                self._bad_row(i, h, lf, lg, h_t)
            out.append((h, base, lg, norm))
        return out

    def _bad_row(self, i: int, h: float, lf: float, lg: tuple, h_t: float) -> None:
        """Raise the FilterError of barrier i, whose row data are not finite."""
        raise FilterError(
            f"{self.names[i]}: non-finite row data h={h}, L_f h={lf}, L_g h={lg}, dh/dt={h_t}; "
            "check the state and the barrier"
        )

    def _data(self, w: list, rows: list, relax: bool, with_limits: bool) -> QPData:
        """The QP of this call: unit rows a_i, levels c_i, slack coefficients sigma_i, and the
        scaled form (G, r) that the exact solver and polish use (plain floats: a few rows)."""
        K, m = self.K, self.m
        zero = [0.0] * m
        A, c, sigma = [zero] * K, [-1.0] * K, [0.0] * K
        enabled = []
        for i, (_, base, lg, norm) in enumerate(rows):
            if norm <= self.degenerate_tol:
                continue
            enabled.append(i)
            A[i] = [v / norm for v in lg]
            c[i] = -base / norm
            if self._soft[i]:
                sigma[i] = 1.0 / norm  # delta in h_dot units
            elif relax:
                sigma[i] = 1.0  # delta in input units
        slack_rows = [i for i in enabled if sigma[i] > 0.0]
        extra = [0.0] * len(slack_rows)
        LinvT = self._LinvT_rows
        G, r = [], []
        for i in enabled:
            a = A[i]
            if LinvT is None:
                row = [-v for v in a]
            else:
                row = [-left_sum([a[k] * LinvT[k][j] for k in range(m)]) for j in range(m)]
            if slack_rows:
                tail = extra[:]
                if sigma[i] > 0.0:
                    tail[slack_rows.index(i)] = -sigma[i] / self._sqrt_pi_list[i]
                row += tail
            G.append(row)
            r.append(_dot(a, w) - c[i])
        # unit rows (R = I, no slack) need no norms computed
        norms = [1.0] * len(G) if LinvT is None and not slack_rows else None
        if with_limits:
            for row, b, raw in zip(self._An_scaled_rows, self._bn_list, self._An_rows, strict=True):
                G.append(row + extra if slack_rows else row)
                r.append(b - _dot(raw, w))
            if norms is not None:
                norms += [1.0] * len(self._bn_list)
        data = QPData(w, A, c, sigma, with_limits, G, r, slack_rows, norms)
        data.enabled = enabled
        return data

    def _inside(self, w: list) -> bool:
        """w in U, exactly as the QP's rows state it (A_n w <= b_n, no tolerance)."""
        if len(w) == 2:
            w0, w1 = w
            for (a0, a1), b in zip(self._An_rows, self._bn_list, strict=True):
                if not a0 * w0 + a1 * w1 <= b:
                    return False
            return True
        return all(_dot(row, w) <= b for row, b in zip(self._An_rows, self._bn_list, strict=True))

    def _u_of_y(self, data: QPData, y: Sequence[float]) -> np.ndarray:
        if self._LinvT_rows is None:
            return np.array([wi + yi for wi, yi in zip(data.w, y[: self.m], strict=True)])
        return np.asarray(data.w) + self._LinvT @ np.asarray(y[: self.m])

    # ----------------------------------------------------------------------------- solving
    def _solve(self, w: np.ndarray, rows: list, with_limits: bool) -> tuple:
        """(u, relaxed, fallback) of the QP with or without U's rows."""
        tol = self.degenerate_tol
        enabled = []
        holds = True  # u_nom satisfies every enabled row
        for i, (_, base, lg, norm) in enumerate(rows):
            if norm > tol:
                enabled.append(i)
                if holds and not base + _dot(lg, w) >= 0.0:
                    holds = False
        if not enabled:
            if with_limits:
                return np.array(self.input_set.project(w), dtype=float), False, False
            return np.array(w), False, False
        # u_nom itself when it satisfies every row and U: the unconstrained minimum is feasible
        if holds and (not with_limits or self._inside(w)):
            return np.array(w), False, False
        closed = self._closed if self._backend is self._numpy else None
        if closed is not None and len(enabled) == 1 and not self._soft[enabled[0]]:
            i = enabled[0]
            _, base, lg, norm = rows[i]
            a = tuple(v / norm for v in lg)
            cn = -base / norm
            wt = tuple(w)
            if not with_limits:
                return np.array(closed.halfspace(wt, a, cn)), False, False
            if cn <= self.input_set.support(a):  # feasible (exact, by U's support function)
                return np.array(closed.qp(wt, a, cn)), False, False
        planar = (
            with_limits
            and self._planar
            and (not self._any_soft or not any(self._soft[i] for i in enabled))
        )
        if planar:  # inputs in the plane, R = r I, hard rows: exact polygon geometry
            u_exact = self._planar_solve(w, rows, enabled)
            relaxed = u_exact is None
            if relaxed:
                rows = self._relaxed_rows(w, rows, with_limits)
                if self._projected and self._inside(w):
                    # u_1 = proj_U(u_nom) = u_nom, at which every lowered level holds: u_nom is
                    # the answer (the polygon's nearest boundary point assumes it is outside)
                    u_exact = tuple(w)
                else:
                    u_exact = self._planar_solve(w, rows, enabled)
            if u_exact is not None and self._backend is self._numpy:
                return np.array(u_exact), relaxed, False
        data = self._data(w, rows, relax=False, with_limits=with_limits)
        if planar and u_exact is not None:
            try:
                y = self._numpy.solve_scaled(data)
            except ActiveSetError:  # the geometry answered: its u (flagged fallback below)
                y = None
        else:
            y = self._numpy.solve_scaled(data)
        if not planar:
            relaxed = y is None
            if relaxed:
                rows = self._relaxed_rows(w, rows, with_limits)
                data = self._data(w, rows, relax=False, with_limits=with_limits)
                y = self._numpy.solve_scaled(data)
        if y is None:
            if planar and u_exact is not None:  # rounding at the feasibility boundary
                return np.array(u_exact), relaxed, self._backend is not self._numpy
            raise FilterError(  # pragma: no cover - the relaxed levels hold at u_1
                "the relaxed QP is infeasible: the input set is empty"
            )
        if self._backend is self._numpy:
            return self._u_of_y(data, y), relaxed, False
        u_exact = self._u_of_y(data, y)
        try:
            y_backend = self._solve_backend(data)
        except BackendSolveError:
            return u_exact, relaxed, True
        u_backend = self._u_of_y(data, y_backend)
        # An interior-point answer is kept only if it is the exact solver's (an 'optimal' status
        # is no proof: on a box 1e8 wide cvxopt's unit-size scaling ends 78 input units away)
        scale = 1.0 + float(np.max(np.abs(u_exact)))
        if not float(np.max(np.abs(u_backend - u_exact))) <= AGREE_TOL * scale:
            return u_exact, relaxed, True
        return u_backend, relaxed, False

    def _planar_solve(self, w: list, rows: list, enabled: list) -> tuple | None:
        """Projection of u_nom onto U cut by the hard rows, for m = 2 and R = r I: U's polygon
        clipped by each halfspace a_i . u >= c_i, then the nearest boundary point (u_nom is
        outside: the caller checked). None if the cut polygon is empty (infeasible)."""
        polygon = self._U_polygon
        for i in enabled:
            _, base, lg, norm = rows[i]
            polygon = clip_polygon(polygon, lg[0] / norm, lg[1] / norm, -base / norm)
            if not polygon:
                return None
        return nearest_on_boundary(polygon, w[0], w[1])

    def _relaxed_rows(self, w: list, rows: list, with_limits: bool) -> list:
        """The rows with the hard levels lowered to what the phase-1 point u_1 achieves.

        Phase 1 (exact solver): one shared slack t >= 0 in input units for every hard row,
        a_i . u + t >= c_i (a_i unit), with cost ``relax_penalty`` t^2 + ||u - u_nom||_R^2 (+ the
        soft rows' own slacks): the smallest largest violation, then the distance. The returned
        rows have levels min(c_i, a_i . u_1) - RELAX_MARGIN, which hold at u_1, so the phase-2 QP
        (the normal one, solved by the chosen backend) is feasible and well scaled.
        """
        m = self.m
        if self._LinvT_rows is None and not self._any_soft:
            return self._relaxed_rows_unit(w, rows, with_limits)
        data = self._data(w, rows, relax=False, with_limits=with_limits)
        hard = [i for i in data.enabled if not self._soft[i]]
        column = -1.0 / math.sqrt(self.relax_penalty)
        G = [[*row, 0.0] for row in data.G]
        for j, i in enumerate(data.enabled):
            if not self._soft[i]:
                G[j][-1] = column
        try:
            y = self._numpy.solve_scaled(
                QPData(w, data.A, data.c, data.sigma, with_limits, G, data.r, [])
            )
        except ActiveSetError:  # max_iter or dependent rows: the same fallback, flagged
            y = None
        if y is None:
            self._projected = True
            # t makes phase 1 feasible whenever U is non-empty, but the active set can still fail
            # on nearly parallel rows of tiny gradient (a disc centre 1e-12 from the state):
            # then u_1 = proj_U(u_nom), a point of U at which the lowered levels hold as well.
            u1 = np.array(
                self.input_set.project(w) if with_limits and self.input_set is not None else w,
                dtype=float,
            )
        else:
            u1 = self._u_of_y(data, y[:m])
        out = list(rows)
        for i in hard:
            h, _, lg, norm = rows[i]
            level = min(data.c[i], _dot(data.A[i], u1.tolist())) - RELAX_MARGIN
            out[i] = (h, -level * norm, lg, norm)
        return out

    def _relaxed_rows_unit(self, w: list, rows: list, with_limits: bool) -> list:
        """:meth:`_relaxed_rows` for R = I and hard rows only, without the QPData of phase 2:
        the same rows (-a_i, t's column), levels and arithmetic as :meth:`_data` builds them,
        so the same u_1 to the bit."""
        column = -1.0 / math.sqrt(self.relax_penalty)
        G, r, kept = [], [], []
        planar = self.m == 2
        if planar:
            w0, w1 = w
        for i, (_, base, lg, norm) in enumerate(rows):
            if norm <= self.degenerate_tol:
                continue
            ci = -base / norm
            if planar:  # the same operations as the general lines below, unrolled
                a0, a1 = lg[0] / norm, lg[1] / norm
                a = [a0, a1]
                G.append([-a0, -a1, column])
                r.append(a0 * w0 + a1 * w1 - ci)
            else:
                a = [v / norm for v in lg]
                G.append([*(-v for v in a), column])
                r.append(_dot(a, w) - ci)
            kept.append((i, a, ci))
        if with_limits:
            G += self._An_scaled_rows_t  # [*row, 0.0] per row of U (read only, made once)
            if planar:
                for (r0, r1), b in zip(self._An_rows, self._bn_list, strict=True):
                    r.append(b - (r0 * w0 + r1 * w1))
            else:
                for b, raw in zip(self._bn_list, self._An_rows, strict=True):
                    r.append(b - _dot(raw, w))
        try:
            y = self._numpy.solve_scaled(QPData(w, [], [], [], with_limits, G, r, []))
        except ActiveSetError:  # see _relaxed_rows
            y = None
        if y is None:  # see _relaxed_rows
            self._projected = True
            u1 = self.input_set.project(w) if with_limits and self.input_set is not None else w
            u1 = [float(v) for v in u1]
        else:
            u1 = [wi + yi for wi, yi in zip(w, y[: self.m], strict=True)]
        out = list(rows)
        for i, a, ci in kept:
            h, _, lg, norm = rows[i]
            level = min(ci, _dot(a, u1)) - RELAX_MARGIN
            out[i] = (h, -level * norm, lg, norm)
        return out

    def _solve_backend(self, data: QPData) -> np.ndarray:
        backend = self._backend
        if backend.name == "cvxpy":
            u = backend.solve_u(data)
            if not np.all(np.isfinite(u)):
                raise BackendSolveError(f"Clarabel returned a non-finite point {u}")
            return polish_scaled(data, y_of_u(data, u, self._LT, self._sqrt_pi))
        return backend.solve_scaled(data)

    def filter(self, x: Any, t: float, u_nominal: Any) -> SafetyResult:
        """Filter ``u_nominal`` at state ``x`` and time ``t`` [s].

        Args:
            x: state, shape (n,).
            t: time [s] (each barrier reads it; a TubeBarrier subtracts its t0).
            u_nominal: nominal command, shape (m,).

        Returns:
            a :class:`SafetyResult`.

        Raises:
            FilterError: if an argument has the wrong size, is not real or not finite, or a
                barrier returns non-finite data (caller bugs; degenerate states are statuses).
            ActiveSetError: the exact solver found no answer in ``max_iter`` steps for the QP
                itself (feasibility or phase 2; in phase 1 of the best effort it is the
                ``projected`` fallback instead): no command is certified, so none is returned.
        """
        xs = real_vector(x, "x", FilterError, self.n)
        if not ((type(t) is float or is_real(t)) and math.isfinite(t)):
            raise FilterError(f"t = {t!r}: the time must be a finite real number [s]")
        w = real_vector(u_nominal, "u_nominal", FilterError, self.m)
        rows = self._rows(xs, float(t))
        with_limits = self.input_set is not None and self.mode == "qp"
        self._projected = False
        u, relaxed, fallback = self._solve(w, rows, with_limits)
        clipped = False
        if self.input_set is not None and self.mode == "project":
            u = np.array(self.input_set.project(u), dtype=float)
        reports = []
        ul = u.tolist()
        softened = uncontrolled = violated = False
        new_report = tuple.__new__  # a NamedTuple without its Python-level __new__
        names, softs, degenerate_tol = self.names, self._soft, self.degenerate_tol
        planar = self.m == 2
        if planar:
            u0, u1 = ul
        for (h, base, lg, norm), name, soft in zip(rows, names, softs, strict=True):
            value = base + (lg[0] * u0 + lg[1] * u1 if planar else _dot(lg, ul))
            degenerate = norm <= degenerate_tol
            if degenerate:
                slack = max(0.0, -value)
                active = False
                if soft:
                    softened = softened or slack > 0.0
                else:
                    uncontrolled = True
                    violated = violated or value < 0.0
            else:
                gap = -value / norm  # input units the row misses by
                # max(0.0, v) as a comparison (the same value: v if v > 0.0 else 0.0)
                if soft:
                    slack = -value if value < 0.0 else 0.0
                    softened = softened or gap > FEASIBILITY_TOL
                else:
                    slack = (gap if gap > 0.0 else 0.0) if relaxed else 0.0
                    if gap > FEASIBILITY_TOL and not relaxed:
                        clipped = True
                active = gap >= -ACTIVE_TOL
            reports.append(
                new_report(ConstraintReport, (name, h, value, slack, active, soft, degenerate))
            )
        if relaxed or violated:
            status = FilterStatus.RELAXED
        elif clipped:
            status = FilterStatus.CLIPPED
        elif softened:
            status = FilterStatus.SOFTENED
        elif uncontrolled:
            status = FilterStatus.UNCONTROLLED
        else:
            status = FilterStatus.OK
        # the frozen dataclass's fields set directly (its __init__ calls object.__setattr__ per
        # field; this is the filter's hot path); the same object as SafetyResult(...) builds
        result = object.__new__(SafetyResult)
        result.__dict__.update(
            u=u,
            status=status,
            backend="numpy" if fallback else self.backend_name,
            constraints=tuple(reports),
            fallback=fallback,
            projected=self._projected,
        )
        return result

    def __repr__(self) -> str:
        return (
            f"SafetyFilter(dynamics={self.dynamics!r}, barriers={list(self.barriers)!r}, "
            f"input_set={self.input_set!r}, mode={self.mode!r}, backend={self.backend_name!r})"
        )
