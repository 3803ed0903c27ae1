"""The CBF safety filter: the QP of Eq. (30) with input limits, three backends.

For x_dot = f(x) + g(x) u (Eq. (1)), a time-varying CBF h (e.g. an
:class:`~stl_cbf.tube.ExpertTube`) and a class-K function alpha (default alpha(h) = 2 h, the
paper's), the CBF inequality (Eq. (2)) at (x, t) is

    L_f h + L_g h . u + dh/dt >= -alpha(h),     i.e.  a . u >= c  with  a = L_g h,
                                                       c = -alpha(h) - L_f h - dh/dt.

Modes (U is the input set):

* ``"project"`` (the paper's order, Section V): u_qp = argmin ||u - u_nom||^2 s.t. a . u >= c,
  then u = proj_U(u_qp). The projection can break the inequality (status CLIPPED).
* ``"qp"``: u = argmin_{u in U} ||u - u_nom||^2 s.t. a . u >= c — only commands inside U.

Best effort (never NaN, never an exception for a degenerate state):

* ||L_g h|| <= ``degenerate_tol`` (e.g. the unicycle with Q = diag(1, 1, 0) heading perpendicular
  to the tube error): the inequality does not depend on u. u = proj_U(u_nom); status OK if
  c <= 0 (every u satisfies it), else RELAXED (none does).
* mode "qp" and max_{u in U} a . u < c (decided exactly with U's support function, identically for
  every backend): the inequality cannot be met in U. The filter minimizes the violation first and
  the distance to u_nom second: u = argmin_{u in U} ||u - u_nom||^2 s.t. a . u >= m* - margin,
  m* = max_{u in U} a . u, margin = ``RELAX_MARGIN`` ||a|| (the points of U within 1e-6 input
  units of its supporting face in the direction a). Status RELAXED.

The constraint is normalized (a / ||a||, c / ||a||) before any backend sees it, and a level c
that is redundant by a wide margin is raised to 1 input unit below the point where it would start
to matter (the same problem, without huge numbers when ||L_g h|| is tiny). If a numerical backend
fails, the closed-form answer is returned with ``fallback=True``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from stl_cbf._checks import is_real
from stl_cbf._sums import left_dot, left_sum
from stl_cbf._sums import pair_dot as _dot
from stl_cbf.dynamics import ControlAffine
from stl_cbf.errors import FilterError
from stl_cbf.filter_backends import BACKENDS, make_backend
from stl_cbf.input_sets import InputSet

__all__ = ["FEASIBILITY_TOL", "RELAX_MARGIN", "CBFFilter", "FilterResult", "FilterStatus"]

#: best-effort level: the relaxed constraint is a . u >= m* - RELAX_MARGIN ||a||  [input units]
RELAX_MARGIN = 1e-6
#: project mode: a . u >= c - FEASIBILITY_TOL ||a|| counts as satisfied  [input units]
FEASIBILITY_TOL = 1e-7

MODES = ("project", "qp")


def check_input_set(input_set: Any, m: int) -> None:
    """Raise FilterError unless ``input_set`` is None or an InputSet of dimension ``m``."""
    if input_set is None:
        return
    if not isinstance(input_set, InputSet):
        raise FilterError(f"input_set = {input_set!r}: pass an InputSet or None")
    if input_set.m != m:
        raise FilterError(f"input set has dimension {input_set.m}, the dynamics have m = {m}")


def _check_reals(value: Any, name: str) -> None:
    """Raise FilterError unless ``value`` is a 1-D sequence/array of real numbers (no bool/str)."""
    if type(value) is np.ndarray:
        if value.dtype.kind in "fiu" and value.ndim == 1:
            return
        raise FilterError(
            f"{name} = {value!r}: expected a 1-D array of real numbers (dtype {value.dtype}, "
            f"shape {value.shape})"
        )
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise FilterError(f"{name} = {value!r}: expected a sequence of real numbers")
    for v in value:
        if type(v) is not float and not is_real(v):
            raise FilterError(f"{name} = {value!r}: entry {v!r} is not a real number")


class FilterStatus(enum.IntEnum):
    """What the returned command guarantees (stored as int8 in trial records)."""

    #: u is in U (if any) and satisfies the CBF inequality (to FEASIBILITY_TOL ||L_g h||)
    OK = 0
    #: mode "project": the QP solution satisfied the inequality, its projection onto U does not
    CLIPPED = 1
    #: no allowed u satisfies the inequality; u is the documented best effort
    RELAXED = 2
    #: (SafetyFilter) the hard rows hold, but one has L_g h = 0: the filter could not act on it
    UNCONTROLLED = 3
    #: (SafetyFilter) the hard rows hold; a soft row used its slack
    SOFTENED = 4


@dataclass(frozen=True)
class FilterResult:
    """One filter call's answer.

    Attributes:
        u: the filtered command, shape (m,).
        status: a :class:`FilterStatus`.
        backend: name of the backend that produced ``u`` (``"closed_form"`` after a fallback).
        h: h(x, t).
        constraint: L_f h + L_g h . u + dh/dt + alpha(h) at the returned u; >= 0 means the CBF
            inequality holds.
        fallback: True if the requested numerical backend failed and the closed form was used.
        degenerate: True if ||L_g h|| <= ``degenerate_tol``: the inequality did not depend on u,
            so the filter could not act (e.g. on the expert itself, where dh/dx = 0, or a
            double integrator's position tube: use a high-order CBF, :mod:`stl_cbf.barriers`).
            The status still says whether the inequality held (OK) or not (RELAXED).
    """

    u: np.ndarray
    status: FilterStatus
    backend: str
    h: float
    constraint: float
    fallback: bool = False
    degenerate: bool = False

    @property
    def satisfied(self) -> bool:
        """True iff status is OK."""
        return self.status is FilterStatus.OK


class CBFFilter:
    """Minimally modify a nominal command so that it satisfies a CBF inequality.

    Args:
        dynamics: a :class:`~stl_cbf.dynamics.ControlAffine` model (e.g. ``Unicycle()``).
        alpha: class-K function, a gain k > 0 (alpha(h) = k h) or a callable float -> float with
            alpha(0) = 0, increasing. Default 2.0, the paper's (Eq. (30)).
        input_set: an :class:`~stl_cbf.input_sets.InputSet` of dimension m, or None (no limits).
        mode: ``"project"`` (paper's order) or ``"qp"`` (limits inside the QP).
        backend: ``"closed_form"`` (exact, fastest), ``"cvxopt"`` or ``"cvxpy"`` (Clarabel).
        degenerate_tol: ||L_g h|| at or below this counts as L_g h = 0.

    Raises:
        FilterError: for an unknown mode/backend, a bad alpha, or an input set of the wrong size.
        BackendUnavailableError: if the backend's solver is not installed.
    """

    def __init__(
        self,
        dynamics: ControlAffine,
        alpha: float | Callable[[float], float] = 2.0,
        input_set: InputSet | None = None,
        mode: str = "project",
        backend: str = "closed_form",
        degenerate_tol: float = 1e-12,
    ) -> None:
        if not isinstance(dynamics, ControlAffine):
            raise FilterError(f"dynamics = {dynamics!r}: pass a ControlAffine model")
        if mode not in MODES:
            raise FilterError(f"mode = {mode!r}; choose 'project' or 'qp'")
        if backend not in BACKENDS:
            raise FilterError(f"backend = {backend!r}; choose one of {sorted(BACKENDS)}")
        check_input_set(input_set, dynamics.m)
        if not (math.isfinite(degenerate_tol) and degenerate_tol >= 0):
            raise FilterError(f"degenerate_tol = {degenerate_tol!r}: must be finite and >= 0")
        self.dynamics = dynamics
        self.m = dynamics.m
        self.input_set = input_set
        self.mode = mode
        self.backend_name = backend
        self.degenerate_tol = float(degenerate_tol)
        self._gain, self._alpha = self._check_alpha(alpha)
        self._exact = make_backend("closed_form", self.m, input_set)
        self._backend = (
            self._exact if backend == "closed_form" else make_backend(backend, self.m, input_set)
        )

    @staticmethod
    def _check_alpha(alpha: Any) -> tuple[float | None, Callable[[float], float] | None]:
        if is_real(alpha):  # int, float, numpy integers and floats (not bool)
            if not (math.isfinite(alpha) and alpha > 0):
                raise FilterError(
                    f"alpha = {alpha!r}: a linear class-K gain must be finite and > 0"
                )
            return float(alpha), None
        if not callable(alpha):
            raise FilterError(f"alpha = {alpha!r}: pass a gain > 0 or a callable class-K function")
        try:
            at = [float(alpha(v)) for v in (-1.0, 0.0, 1.0)]
        except Exception as error:  # a user callable: report whatever it raised
            raise FilterError(f"alpha raised {error!r} on a float argument") from error
        if at[1] != 0.0 or not (at[0] <= at[1] <= at[2]) or at[0] == at[2]:
            raise FilterError(
                f"alpha(-1), alpha(0), alpha(1) = {at}: a class-K function needs alpha(0) = 0 "
                "and must be increasing"
            )
        return None, alpha

    def alpha(self, h: float) -> float:
        """alpha(h)."""
        return self._gain * h if self._gain is not None else float(self._alpha(h))

    # ------------------------------------------------------------------------------ filtering
    def filter_tube(self, x: Any, t: float, u_nominal: Any, tube: Any) -> FilterResult:
        """Filter ``u_nominal`` at state ``x`` and tube time ``t`` [s] against ``tube``'s h.

        Args:
            x: state, shape (n,).
            t: time [s] since the expert's first sample.
            u_nominal: nominal command, shape (m,).
            tube: an :class:`~stl_cbf.tube.ExpertTube` (anything with ``evaluate_floats``).
        """
        evaluate = getattr(tube, "evaluate_floats", None)
        if evaluate is None:
            raise FilterError(
                f"tube = {tube!r} ({type(tube).__name__}): pass an ExpertTube "
                "(e.g. ExpertTube.from_spec(spec, expert, Q))"
            )
        if type(x) is np.ndarray and x.ndim != 1:
            raise FilterError(f"x has shape {x.shape}; pass the state as a flat (n,) array")
        h, dh_dx, dh_dt = evaluate(x, t)
        return self.filter(x, u_nominal, h, dh_dx, dh_dt)

    def filter(self, x: Any, u_nominal: Any, h: float, dh_dx: Any, dh_dt: float) -> FilterResult:
        """Filter ``u_nominal`` given h(x, t) and its partial derivatives.

        Args:
            x: state, shape (n,).
            u_nominal: nominal command, shape (m,).
            h: h(x, t).
            dh_dx: dh/dx at (x, t), shape (n,).
            dh_dt: dh/dt at (x, t).

        Returns:
            a :class:`FilterResult`.

        Raises:
            FilterError: if an argument has the wrong size or is not finite (a caller bug, not a
                degenerate state: degenerate states give status RELAXED, never an exception).
        """
        m = self.m
        n = self.dynamics.n
        _check_reals(x, "x")
        _check_reals(u_nominal, "u_nominal")
        _check_reals(dh_dx, "dh_dx")
        if not (is_real(h) and is_real(dh_dt)):
            raise FilterError(f"h = {h!r}, dh_dt = {dh_dt!r}: expected real numbers")
        if len(u_nominal) != m:
            raise FilterError(f"u_nominal has {len(u_nominal)} entries; the dynamics have m = {m}")
        # The fast Lie derivatives read only some entries of x and dh_dx (the unicycle: theta and
        # three gradient entries), so a wrong length or a NaN position would pass unnoticed.
        if len(x) != n or len(dh_dx) != n:
            raise FilterError(
                f"x has {len(x)} entries and dh_dx has {len(dh_dx)}; the dynamics have n = {n}"
            )
        if not all(map(math.isfinite, x.tolist() if type(x) is np.ndarray else x)):
            raise FilterError(f"non-finite state x = {list(x)}; pass a finite state")
        h = float(h)
        dh_dt = float(dh_dt)
        lf, lg = self.dynamics.lie_derivatives(x, dh_dx)
        alpha_h = self._gain * h if self._gain is not None else float(self._alpha(h))
        c = -alpha_h - lf - dh_dt
        if m == 2:
            w = (float(u_nominal[0]), float(u_nominal[1]))
            norm = math.hypot(lg[0], lg[1])
        else:
            w = tuple(float(v) for v in u_nominal)
            norm = math.sqrt(left_sum([v * v for v in lg]))
        if not all(map(math.isfinite, w)):
            raise FilterError(f"u_nominal = {list(w)} is not finite; pass finite numbers")
        if not (math.isfinite(c) and math.isfinite(norm)):
            raise FilterError(
                f"non-finite filter data: h={h}, dh_dt={dh_dt}, L_f h={lf}, L_g h={lg}, "
                f"alpha(h)={alpha_h}, u_nominal={w}; check the state and the tube"
            )
        u, status, fallback = self._solve(w, lg, norm, c)
        if m == 2:
            constraint = lf + lg[0] * u[0] + lg[1] * u[1] + dh_dt + alpha_h
        else:
            constraint = lf + left_dot(lg, u) + dh_dt + alpha_h
        return FilterResult(
            u=np.array(u),
            status=status,
            backend="closed_form" if fallback else self.backend_name,
            h=h,
            constraint=constraint,
            fallback=fallback,
            degenerate=norm <= self.degenerate_tol,
        )

    def _solve(
        self, w: tuple, lg: tuple, norm: float, c: float
    ) -> tuple[tuple, FilterStatus, bool]:
        """The mode's problem for lg . u >= c (see the module docstring): (u, status, fallback)."""
        U = self.input_set
        m = self.m
        if norm <= self.degenerate_tol:
            u, fallback = (w, False) if U is None else self._run("project", w)
            return u, (FilterStatus.RELAXED if c > 0.0 else FilterStatus.OK), fallback
        a = tuple([v / norm for v in lg])
        cn = c / norm
        if self.mode == "project" or U is None:
            # A level far below a . w changes nothing (w stays feasible, hence optimal) but
            # would hand the solvers huge numbers when ||L_g h|| is tiny: cap it.
            level = max(cn, _dot(a, w) - 1.0)
            u, fallback = self._run("halfspace", w, a, level)
            if U is not None:
                u, fallback_p = self._run("project", u)
                fallback = fallback or fallback_p
            ok = _dot(a, u) >= cn - FEASIBILITY_TOL
            return u, (FilterStatus.OK if ok else FilterStatus.CLIPPED), fallback
        if m == 2:
            worst, best = U.support_range2(a[0], a[1])
        else:
            worst, best = -U.support([-v for v in a]), U.support(a)
        relaxed = cn > best
        if relaxed:
            cn = best - RELAX_MARGIN
        elif cn < worst - 1.0:  # far below min_U a . u is as redundant as just below it
            cn = worst - 1.0
        u, fallback = self._run("qp", w, a, cn)
        return u, (FilterStatus.RELAXED if relaxed else FilterStatus.OK), fallback

    def _run(self, problem: str, *args: Any) -> tuple[tuple, bool]:
        """Solve ``problem`` with the chosen backend; on a solver failure use the closed form."""
        backend = self._backend
        if backend is self._exact:
            return getattr(backend, problem)(*args), False
        try:
            return getattr(backend, problem)(*args), False
        except Exception:  # any solver failure mid-run: the exact answer, flagged
            return getattr(self._exact, problem)(*args), True

    def __repr__(self) -> str:
        return (
            f"CBFFilter(dynamics={self.dynamics!r}, alpha={self._gain or self._alpha!r}, "
            f"input_set={self.input_set!r}, mode={self.mode!r}, backend={self.backend_name!r})"
        )
