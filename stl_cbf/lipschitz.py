"""Lipschitz bookkeeping of Theorem 2 (thm:stl_lipz): a constant and a signal-norm window.

Every formula answers ``lipschitz_bound(Q)`` with a :class:`LipschitzBound` ``(L, [a, b])`` such
that, for any two signals ``s, z`` of the same length and sampling,
``|rho(s, 0) - rho(z, 0)| <= L * ||s - z||_[a,b]`` with the signal norm of Definition 3
(def:signal_norm, ``max`` over the window, see :func:`stl_cbf.signal.signal_norm`).

The recursion (Lemmas 1-3, lem:predicate, lem:logical_conjunctions, lem:until_conjunction):

=================  =======================  ======================================
formula            constant                 window
=================  =======================  ======================================
predicate mu       declared (rescaled to Q)  ``[0, 0]``
not phi            ``L_phi``                ``[a_phi, b_phi]``
and / or           ``max_i L_i``             ``[min_i a_i, max_i b_i]``
G[a,b] / F[a,b]    ``L_phi``                ``[a + a_phi, b + b_phi]``
phi U[a,b] psi     ``max(L_phi, L_psi)``     ``[min(a_phi, a + a_psi), b + max(b_phi, b_psi)]``
=================  =======================  ======================================

A predicate declares its constant ``L_mu`` for its own weighting ``M`` (``|h(x) - h(y)| <=
L_mu ||x - y||_M``); for the requested weighting ``Q`` the constant becomes ``L_mu * c`` with
``c = sup_v ||v||_M / ||v||_Q`` (:func:`norm_ratio`), infinite when ``M`` sees a direction that
``Q`` ignores (e.g. a heading-dependent predicate under ``Q = diag(1, 1, 0)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stl_cbf._depth import too_deep
from stl_cbf.errors import FormulaDepthError

__all__ = ["LipschitzBound", "norm_ratio"]


@dataclass(frozen=True)
class LipschitzBound:
    """Lipschitz constant and norm window of a formula's robustness at ``t = 0`` (thm:stl_lipz).

    On a sample grid the window is a set of SAMPLES: each interval of the formula is converted to
    samples on its own (:meth:`stl_cbf.formulas.Interval.to_samples`) and the windows add up in
    samples, which is not the same as converting the window in seconds (``G[.4,.4] F[.4,.4] mu``
    at ``dt = 0.3`` reads sample 1 + 1 = 2, while ``0.8 s`` is nearest to sample 3). Use
    :meth:`samples` (what :func:`stl_cbf.signal.signal_norm` does when given the bound) for the
    samples; :attr:`window` in seconds is exact in continuous time and, with ``dt`` given, the
    sample window times ``dt``.

    Attributes:
        constant: ``L >= 0`` (``inf`` if the weighting ignores a direction a predicate reads).
        window: ``(a, b)`` [s] (``b`` may be ``inf``): without ``dt`` the continuous-time window;
            with ``dt``, ``window_samples * dt``.
        window_samples: ``(a_k, b_k)`` [samples] when ``lipschitz_bound`` was given ``dt``, else
            ``None``; ``b_k`` is ``math.inf`` for an unbounded window.
        dt: the sampling period ``window_samples`` refers to (``None`` without ``dt``).
    """

    constant: float
    window: tuple[float, float]
    window_samples: tuple[int, int | float] | None = None
    dt: float | None = None
    formula: Any = field(default=None, compare=False, repr=False)

    def samples(self, dt: float) -> tuple[int, int | float]:
        """Sample window ``(a_k, b_k)`` that ``rho(s, 0)`` reads at sampling period ``dt``.

        Exact for a bound from ``Formula.lipschitz_bound`` (computed from the formula at this
        ``dt``); a bound built by hand from seconds maps each end by the interval rule.

        Raises:
            SignalError: ``dt`` differs from the one the bound was computed for.
        """
        from stl_cbf.errors import SignalError
        from stl_cbf.formulas import Interval
        from stl_cbf.signal import real_number

        dtf = real_number(dt, "dt", SignalError)
        if self.window_samples is not None and self.dt is not None:
            if dtf != self.dt:
                raise SignalError(
                    f"this Lipschitz bound was computed for dt = {self.dt!r}, got dt = {dt!r}: "
                    "call lipschitz_bound(Q, dt=...) with the signal's dt"
                )
            return self.window_samples
        if self.formula is not None:
            try:
                lo, hi = self.formula._reads(dtf)
            except (RecursionError, FormulaDepthError) as err:
                raise too_deep(self.formula, "LipschitzBound.samples", err) from None
            return int(lo), (int(hi) if math.isfinite(hi) else math.inf)
        lo_k, hi_k = Interval(*self.window).to_samples(dtf)
        return lo_k, (math.inf if hi_k is None else hi_k)


def _is_diagonal(M: np.ndarray) -> bool:
    return bool(np.count_nonzero(M - np.diag(np.diagonal(M))) == 0)


def norm_ratio(M: np.ndarray | None, Q: np.ndarray | None) -> float:
    """``c = sup_{v} ||v||_M / ||v||_Q`` for PSD weightings (0/0 read as 0, x/0 as inf).

    Args:
        M: ``(n, n)`` PSD weighting the predicate's constant is declared for (``None``: identity).
        Q: ``(n, n)`` PSD weighting of the requested signal norm (``None``: identity).

    Returns:
        The factor ``c``: ``|h(x) - h(y)| <= L ||x - y||_M <= (L c) ||x - y||_Q``.
    """
    if M is None and Q is None:
        return 1.0
    if M is None:
        M = np.eye(Q.shape[0])  # type: ignore[union-attr]
    if Q is None:
        return math.sqrt(max(float(np.max(np.linalg.eigvalsh(M))), 0.0))
    if M.shape != Q.shape:
        raise ValueError(f"weightings of shapes {M.shape} and {Q.shape} differ")
    if np.array_equal(M, Q):
        return 1.0
    if _is_diagonal(M) and _is_diagonal(Q):
        m = np.diagonal(M)
        q = np.diagonal(Q)
        if np.any((q == 0.0) & (m > 0.0)):
            return math.inf
        mask = q > 0.0
        return math.sqrt(float(np.max(m[mask] / q[mask]))) if np.any(mask) else 0.0
    lam, U = np.linalg.eigh(Q)
    scale = max(1.0, float(np.max(np.abs(Q))))
    tol = 1e-12 * scale
    null = U[:, lam <= tol]
    if null.shape[1] and float(np.max(np.abs(null.T @ M @ null))) > 1e-12 * max(
        1.0, float(np.max(np.abs(M)))
    ):
        return math.inf
    rng = lam > tol
    if not np.any(rng):
        return 0.0
    W = U[:, rng] / np.sqrt(lam[rng])
    return math.sqrt(max(float(np.max(np.linalg.eigvalsh(W.T @ M @ W))), 0.0))
