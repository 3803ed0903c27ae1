"""The expert tube: a time-varying CBF from one expert signal (Section IV, Theorem 3).

For a spec psi with Lipschitz constant L (Theorem 2, w.r.t. ||.||_Q on the norm window [0, T]) and
an expert signal s with robustness rho = rho_psi(s, 0) >= 0,

    h(x, t) = rho^2 - L^2 (x - s(t))^T Q (x - s(t))                  Eq. (18)

is a time-varying CBF, and any z with h(z(t), t) >= 0 on [0, T] satisfies psi (Theorem 3,
thm:valid_tvcbf). The paper's example, Eq. (29), has L = 1 and
Q = diag(1, 1, 0).

Conventions (this module's, the paper is silent):

* Time ``t`` is in seconds since the expert's first sample; sample k is at t = k dt.
* s(t) is the piecewise-linear interpolation of the samples, and s_dot(t) is its RIGHT derivative:
  on [k dt, (k+1) dt) it is (s_{k+1} - s_k) / dt, also at the knot t = k dt itself (the filter
  holds its command over the step that starts at t, so the segment ahead is the relevant one).
* Beyond the last sample, t >= (T - 1) dt, the tube holds the last sample: s(t) = s_{T-1},
  s_dot(t) = 0, up to and including t = +inf. Times t < 0 and NaN are an error.
* rho = 0 gives the degenerate tube {x : ||x - s(t)||_Q = 0}: h <= 0 everywhere, the safe set has
  no interior and the filter can only keep x on s(t) exactly. It is allowed (Theorem 3 holds), but
  building one warns (:class:`DegenerateTubeWarning`) unless ``degenerate=True`` says it is meant
  (e.g. an expert that holds its start point).
* All coordinates are treated as Euclidean. Angle-valued coordinates should get zero weight in Q
  (as in the paper) or be unwrapped by the caller.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from stl_cbf._checks import check_flag, is_real
from stl_cbf._sums import left_dot as _dot
from stl_cbf.errors import TubeError

__all__ = ["DegenerateTubeWarning", "ExpertTube"]


class DegenerateTubeWarning(UserWarning):
    """A tube with rho = 0 was built without ``degenerate=True`` (see the module docstring)."""


def _weight_matrix(Q: object, n: int) -> np.ndarray:
    """Validate Q: None (identity), a diagonal (n,), or a symmetric PSD (n, n) matrix."""
    if Q is None:
        return np.eye(n)
    Q = np.asarray(Q, dtype=float)
    if Q.shape == (n,):
        Q = np.diag(Q)
    if Q.shape != (n, n):
        raise TubeError(f"Q has shape {Q.shape}; expected ({n}, {n}) or a diagonal ({n},)")
    if not np.all(np.isfinite(Q)):
        raise TubeError(f"Q = {Q.tolist()} is not finite")
    if not np.allclose(Q, Q.T, rtol=0.0, atol=1e-12):
        raise TubeError(f"Q = {Q.tolist()} is not symmetric; pass (Q + Q.T) / 2")
    if np.min(np.linalg.eigvalsh(Q)) < -1e-12:
        raise TubeError(f"Q = {Q.tolist()} is not positive semidefinite")
    return Q


class ExpertTube:
    """h(x, t) = rho^2 - L^2 ||x - s(t)||_Q^2 around an expert signal, Eq. (18).

    Args:
        expert_values: expert samples s_k = s(k dt), shape (T, n), T >= 1.
        dt: sample period [s], > 0.
        rho: the expert's robustness rho_psi(s, 0), >= 0.
        lipschitz: L_psi >= 0, the Lipschitz constant of rho_psi w.r.t. ||.||_Q (Theorem 2).
        Q: state weighting; None for the identity, a diagonal (n,), or a PSD matrix (n, n).
        window: optional norm window (a, b) [s] of the spec, kept for reference (Theorem 3 needs
            h >= 0 on it).
        degenerate: True to build a rho = 0 tube without a :class:`DegenerateTubeWarning`.

    Raises:
        TubeError: if rho < 0 (the expert violates the spec: no tube exists), or for a bad shape
            (n = 0 included), a non-real entry (string, bool, complex), a non-finite value,
            dt <= 0, L < 0, or a Q that is not symmetric PSD.
    """

    def __init__(
        self,
        expert_values: Any,
        dt: float,
        rho: float,
        lipschitz: float,
        Q: Any = None,
        window: tuple[float, float] | None = None,
        degenerate: bool = False,
    ) -> None:
        degenerate = check_flag(degenerate, "degenerate", TubeError)
        raw = np.asarray(expert_values)
        if raw.dtype.kind not in "fiu":
            raise TubeError(
                f"expert_values has dtype {raw.dtype}: expected real numbers (not strings, bools "
                "or complex values)"
            )
        values = np.array(raw, dtype=float)
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2 or values.shape[0] < 1 or values.shape[1] < 1:
            raise TubeError(
                f"expert_values has shape {values.shape}; expected (T, n) with T >= 1 and n >= 1"
            )
        if not np.all(np.isfinite(values)):
            raise TubeError("expert_values contains non-finite samples; the expert must be finite")
        if not (is_real(dt) and math.isfinite(dt) and dt > 0):
            raise TubeError(f"dt = {dt!r}: the sample period must be a finite number > 0 [s]")
        for name, value in (("rho", rho), ("lipschitz", lipschitz)):
            if not is_real(value):
                raise TubeError(f"{name} = {value!r}: expected a real number")
        rho = float(rho)
        if not math.isfinite(rho):
            raise TubeError(f"rho = {rho}: the expert's robustness must be finite")
        if rho < 0:
            raise TubeError(
                f"the expert's robustness rho(s, 0) = {rho:.6g} is negative: the expert violates "
                "the spec, so Theorem 3 gives no tube; query a new expert signal"
            )
        if rho == 0.0 and not degenerate:
            warnings.warn(
                "rho = 0: the tube is the expert signal itself (h <= 0 everywhere, = 0 only on "
                "s(t)); pass degenerate=True if that is meant (e.g. an expert that holds)",
                DegenerateTubeWarning,
                stacklevel=2,
            )
        L = float(lipschitz)
        if not (math.isfinite(L) and L >= 0):
            raise TubeError(f"lipschitz = {lipschitz!r}: L must be a finite number >= 0")
        self.values = values
        self.values.setflags(write=False)
        self.dt = float(dt)
        self.rho = rho
        self.lipschitz = L
        self.n = values.shape[1]
        self.Q = _weight_matrix(Q, self.n)
        self.Q.setflags(write=False)
        self.window = window
        # Precomputed for speed: slopes between samples, L^2, and a diagonal Q as floats.
        self._slopes = np.diff(values, axis=0) / self.dt if len(values) > 1 else values[:0]
        self._rows = [tuple(float(v) for v in row) for row in values]
        self._slope_rows = [tuple(float(v) for v in row) for row in self._slopes]
        self._L2 = L * L
        self._rho2 = rho * rho
        diagonal = np.count_nonzero(self.Q - np.diag(np.diag(self.Q))) == 0
        self._qdiag = tuple(float(v) for v in np.diag(self.Q)) if diagonal else None
        # at t >= T dt the segment index int(t / dt + 1e-9) is >= T - 1 (s held) anyway; testing
        # it first keeps t = +inf (where int() overflows) on the same rule
        self._t_last = len(values) * self.dt

    # ------------------------------------------------------------------------- construction
    @classmethod
    def from_spec(cls, spec: Any, expert_signal: Any, Q: Any = None) -> ExpertTube:
        """Build the tube of ``spec`` around ``expert_signal``.

        rho = ``spec.robustness(expert_signal, 0)``; L and the norm window come from
        ``spec.lipschitz_bound(Q, dt=expert_signal.dt)`` (Theorem 2; without ``dt`` for a spec
        whose ``lipschitz_bound`` takes only ``Q``).

        Args:
            spec: an STL formula of :mod:`stl_cbf.formulas`.
            expert_signal: a :class:`stl_cbf.Signal` with samples (T, n) and period dt.
            Q: state weighting as in :class:`ExpertTube` (None: identity).

        Raises:
            TubeError: if ``expert_signal`` is not a Signal (e.g. a plain array: wrap it as
                ``Signal(values, dt)``), if rho < 0, if L is infinite under Q, or if the expert is
                shorter than the norm window [a, b] (its robustness would be computed on
                truncated windows).
        """
        if not (hasattr(expert_signal, "values") and hasattr(expert_signal, "dt")):
            raise TubeError(
                f"expert_signal is a {type(expert_signal).__name__}, not a Signal: the tube needs "
                "the sample period too; pass stl_cbf.Signal(values, dt)"
            )
        values = np.asarray(expert_signal.values, dtype=float)
        n = values.shape[1] if values.ndim == 2 else 1
        Qm = _weight_matrix(Q, n)
        dt = float(expert_signal.dt)
        try:  # on the sample grid when the formula supports it (intervals rounded to samples)
            bound = spec.lipschitz_bound(Qm, dt=dt)
        except TypeError:
            bound = spec.lipschitz_bound(Qm)
        a, b = (float(w) for w in bound.window)
        if not math.isfinite(float(bound.constant)):
            raise TubeError(
                f"the Lipschitz bound of {spec} is infinite under Q = {Qm.tolist()}: a predicate "
                "reads a state component that Q gives zero weight; weight it in Q"
            )
        duration = (len(values) - 1) * dt  # time of the last sample [s]
        if math.isinf(b):
            raise TubeError(
                f"the norm window [{a:g}, inf) of {spec} is unbounded: no finite expert covers it; "
                "bound the spec's intervals"
            )
        if b > duration + 1e-9 * max(1.0, b):
            raise TubeError(
                f"the expert ({len(values)} samples, last at t = {duration:g} s) is shorter than "
                f"the norm window [{a:g}, {b:g}] s of {spec}; it needs "
                f"{math.ceil(b / dt - 1e-9) + 1} samples at dt = {dt:g} s: query a longer expert"
            )
        rho = float(spec.robustness(expert_signal, 0))
        return cls(values, dt, rho=rho, lipschitz=bound.constant, Q=Qm, window=(a, b))

    # ----------------------------------------------------------------------------- queries
    @property
    def horizon(self) -> float:
        """Time of the last expert sample, (T - 1) dt [s]; beyond it the tube holds s_{T-1}."""
        return (len(self.values) - 1) * self.dt

    def _segment(self, t: float) -> tuple[tuple[float, ...], tuple[float, ...] | None, float]:
        """(s_k, slope_k or None, tau) with s(t) = s_k + tau * slope_k."""
        if type(t) is not float:
            if not is_real(t):  # float() would take "1", True, np.str_; 1j or None: TypeError
                raise TubeError(f"t = {t!r}: the tube time must be a real number [s]")
            t = float(t)
        if not t >= -1e-9 * self.dt:  # also rejects NaN
            raise TubeError(f"t = {t}: tube time must be >= 0 [s] (seconds since expert start)")
        # The 1e-9 guard puts t = k dt (up to rounding) on segment k, as the right derivative needs.
        if t >= self._t_last:  # the held last sample, also at t = +inf
            return self._rows[-1], None, 0.0
        k = int(t / self.dt + 1e-9) if t > 0.0 else 0
        if k >= len(self._rows) - 1:
            return self._rows[-1], None, 0.0
        return self._rows[k], self._slope_rows[k], t - k * self.dt

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """s(t) and its right derivative s_dot(t) (see the module docstring for the rules).

        Args:
            t: time [s] since the expert's first sample, >= 0.

        Returns:
            ``(s(t) (n,), s_dot(t) (n,))``.
        """
        row, slope, tau = self._segment(t)
        if slope is None:
            return np.array(row), np.zeros(self.n)
        return np.array([r + tau * d for r, d in zip(row, slope, strict=False)]), np.array(slope)

    def _error(self, x: Any, t: float) -> tuple[list[float], tuple[float, ...] | None]:
        row, slope, tau = self._segment(t)
        if type(x) is np.ndarray:  # plain floats are faster than numpy scalars for n ~ 3
            if x.dtype.kind not in "fiu":
                raise TubeError(f"x = {x!r}: expected real numbers, got dtype {x.dtype}")
            x = x.tolist()
        elif isinstance(x, (str, bytes)) or not hasattr(x, "__len__"):
            raise TubeError(f"x = {x!r}: expected a state vector of {self.n} real numbers")
        else:
            for v in x:
                if type(v) is not float and not is_real(v):
                    raise TubeError(f"x = {x!r}: entry {v!r} is not a real number")
        if len(x) != self.n:
            raise TubeError(f"x has {len(x)} entries; the expert has n = {self.n}")
        if self.n == 3:  # the unicycle's state, unrolled (the same operations as below)
            x0, x1, x2 = x
            r0, r1, r2 = row
            if slope is None:
                e = [float(x0) - r0, float(x1) - r1, float(x2) - r2]
            else:
                d0, d1, d2 = slope
                e = [
                    float(x0) - (r0 + tau * d0),
                    float(x1) - (r1 + tau * d1),
                    float(x2) - (r2 + tau * d2),
                ]
            if not (math.isfinite(e[0]) and math.isfinite(e[1]) and math.isfinite(e[2])):
                raise TubeError(f"x = {[float(v) for v in x]} is not finite; pass a finite state")
            return e, slope
        if slope is None:
            e = [float(xi) - r for xi, r in zip(x, row, strict=False)]
        else:
            e = [float(xi) - (r + tau * d) for xi, r, d in zip(x, row, slope, strict=False)]
        if not all(map(math.isfinite, e)):  # the samples are finite, so x is not
            raise TubeError(f"x = {[float(v) for v in x]} is not finite; pass a finite state")
        return e, slope

    def _weighted(self, e: list[float]) -> list[float]:
        if self._qdiag is not None:
            return [q * ei for q, ei in zip(self._qdiag, e, strict=False)]
        return [float(v) for v in self.Q @ np.array(e)]

    def value(self, x: Any, t: float) -> float:
        """h(x, t) = rho^2 - L^2 (x - s(t))^T Q (x - s(t)), Eq. (18).

        Args:
            x: state, shape (n,).
            t: time [s] since the expert's first sample, >= 0.
        """
        e, _ = self._error(x, t)
        qe = self._weighted(e)
        return self._rho2 - self._L2 * _dot(e, qe)

    def gradient(self, x: Any, t: float) -> tuple[np.ndarray, float]:
        """Partial derivatives of h.

        dh/dx = -2 L^2 Q (x - s(t)) and dh/dt = 2 L^2 (x - s(t))^T Q s_dot(t) (right derivative).

        Args:
            x: state, shape (n,).
            t: time [s], >= 0.

        Returns:
            ``(dh_dx (n,), dh_dt float)``.
        """
        _, dh_dx, dh_dt = self.evaluate(x, t)
        return dh_dx, dh_dt

    def evaluate(self, x: Any, t: float) -> tuple[float, np.ndarray, float]:
        """h, dh/dx and dh/dt at once (one interpolation; what the filter calls).

        Args:
            x: state, shape (n,).
            t: time [s], >= 0.

        Returns:
            ``(h float, dh_dx (n,), dh_dt float)``.
        """
        h, grad, dh_dt = self.evaluate_floats(x, t)
        return h, np.array(grad), dh_dt

    def evaluate_floats(self, x: Any, t: float) -> tuple[float, tuple[float, ...], float]:
        """:meth:`evaluate` with dh/dx as a tuple of floats (no numpy; the filter's fast path)."""
        e, slope = self._error(x, t)
        L2 = self._L2
        qdiag = self._qdiag
        if qdiag is not None and len(qdiag) == 3:  # unrolled: the same operations as below
            e0, e1, e2 = e
            q0, q1, q2 = qdiag
            w0, w1, w2 = q0 * e0, q1 * e1, q2 * e2
            h = self._rho2 - L2 * (0.0 + e0 * w0 + e1 * w1 + e2 * w2)
            k = -2.0 * L2
            if slope is None:
                return h, (k * w0, k * w1, k * w2), 0.0
            s0, s1, s2 = slope
            return h, (k * w0, k * w1, k * w2), -k * (0.0 + w0 * s0 + w1 * s1 + w2 * s2)
        qe = self._weighted(e)
        h = self._rho2 - L2 * _dot(e, qe)
        k = -2.0 * L2
        grad = tuple([k * v for v in qe])
        dh_dt = 0.0 if slope is None else -k * _dot(qe, slope)
        return h, grad, dh_dt

    def __repr__(self) -> str:
        return (
            f"ExpertTube(T={len(self.values)}, n={self.n}, dt={self.dt:g}, rho={self.rho:.6g}, "
            f"L={self.lipschitz:g})"
        )
