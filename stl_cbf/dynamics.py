"""Control-affine dynamics x_dot = f(x) + g(x) u (Eq. (1)).

Four models share one interface:

* :class:`ControlAffine` wraps any pair of callables ``f(x) -> (n,)`` and ``g(x) -> (n, m)``;
* :class:`Unicycle` is the paper's robot model, Eq. (22): x = (p_x, p_y, theta),
  u = (v, omega), f = 0, g = [[cos theta, 0], [sin theta, 0], [0, 1]];
* :class:`SingleIntegrator` is x_dot = u in R^n;
* :class:`DoubleIntegrator` is p_ddot = u in R^d with x = (p, v): relative degree 2 for any
  function of the position (L_g h = 0), the case of the high-order CBFs of :mod:`stl_cbf.barriers`.

Every model also gives the Lie derivatives of a function h along f and g
(:meth:`ControlAffine.lie_derivatives`), which is all the safety filter needs, and a forward-Euler
:meth:`ControlAffine.step`. The unicycle and single integrator compute them with plain floats:
the filter runs at 30 Hz for hundreds of thousands of steps, and numpy's per-call overhead on
3-vectors costs more than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from stl_cbf._checks import check_flag, is_real
from stl_cbf._sums import left_sum
from stl_cbf.errors import FilterError

__all__ = ["ControlAffine", "DoubleIntegrator", "SingleIntegrator", "Unicycle"]


def _vector(value: object, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` or raise FilterError."""
    raw = np.asarray(value)
    if raw.dtype.kind not in "fiu":
        raise FilterError(f"{name} = {value!r}: expected real numbers, got dtype {raw.dtype}")
    array = np.asarray(raw, dtype=float)
    if array.shape != (size,):
        raise FilterError(f"{name} has shape {array.shape}; expected ({size},)")
    if not np.all(np.isfinite(array)):
        raise FilterError(f"{name} = {array} is not finite; pass finite numbers")
    return array


def _output(value: object, shape: tuple, name: str) -> np.ndarray:
    """A user callable's output as a finite float array of ``shape``, or raise FilterError (a
    complex g would lose its imaginary part with only a ComplexWarning)."""
    raw = np.asarray(value)
    if raw.dtype.kind not in "fiu":
        raise FilterError(f"{name} = {value!r}: expected real numbers, got dtype {raw.dtype}")
    if raw.shape != shape:
        raise FilterError(f"{name} has shape {raw.shape}; expected {shape}")
    array = raw.astype(float)
    if not np.all(np.isfinite(array)):
        raise FilterError(f"{name} = {array.tolist()} is not finite")
    return array


def _check_lengths(x: object, dh_dx: object, n: int) -> None:
    """Raise FilterError unless x and dh_dx both have n entries (the fast formulas index them)."""
    if len(x) != n or len(dh_dx) != n:
        raise FilterError(
            f"x has {len(x)} entries and dh_dx has {len(dh_dx)}; the dynamics have n = {n}"
        )


class ControlAffine:
    """A generic control-affine system x_dot = f(x) + g(x) u, Eq. (1).

    Args:
        f: drift, ``f(x) -> (n,)`` for a state ``x`` of shape (n,).
        g: input matrix, ``g(x) -> (n, m)``.
        n: state dimension.
        m: input dimension.

    Raises:
        FilterError: if ``n`` or ``m`` is not a positive integer or ``f``/``g`` is not callable.
    """

    def __init__(
        self,
        f: Callable[[np.ndarray], np.ndarray],
        g: Callable[[np.ndarray], np.ndarray],
        n: int,
        m: int,
    ) -> None:
        if not callable(f) or not callable(g):
            raise FilterError(f"f and g must be callables x -> array; got {f!r} and {g!r}")
        for name, value in (("n", n), ("m", m)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise FilterError(f"{name} = {value!r}: the dimension must be a positive int")
        self._f = f
        self._g = g
        self.n = int(n)
        self.m = int(m)

    def f(self, x: np.ndarray) -> np.ndarray:
        """Drift f(x).

        Args:
            x: state, shape (n,).

        Returns:
            f(x), shape (n,).
        """
        return _output(self._f(np.asarray(x, dtype=float)), (self.n,), "f(x)")

    def g(self, x: np.ndarray) -> np.ndarray:
        """Input matrix g(x).

        Args:
            x: state, shape (n,).

        Returns:
            g(x), shape (n, m).
        """
        return _output(self._g(np.asarray(x, dtype=float)), (self.n, self.m), "g(x)")

    def lie_derivatives(self, x: np.ndarray, dh_dx: np.ndarray) -> tuple[float, tuple[float, ...]]:
        """Lie derivatives of h along f and g: L_f h = dh/dx . f(x), L_g h = dh/dx^T g(x).

        Args:
            x: state, shape (n,).
            dh_dx: gradient of h with respect to x at ``x``, shape (n,).

        Returns:
            ``(L_f h, L_g h)``: a float and a tuple of m floats.
        """
        grad = np.asarray(dh_dx, dtype=float)
        lf = float(grad @ self.f(x))
        lg = grad @ self.g(x)
        return lf, tuple(float(v) for v in lg)

    def x_dot(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side f(x) + g(x) u.

        Args:
            x: state, shape (n,).
            u: input, shape (m,).

        Returns:
            x_dot, shape (n,).
        """
        return self.f(x) + self.g(x) @ np.asarray(u, dtype=float)

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One forward-Euler step x + dt (f(x) + g(x) u), with u held constant over ``dt``.

        Args:
            x: state, shape (n,).
            u: input, shape (m,).
            dt: step length [s], > 0.

        Returns:
            the next state, shape (n,).
        """
        if not (is_real(dt) and math.isfinite(dt) and dt > 0):
            raise FilterError(f"dt = {dt!r}: the step length must be a finite number > 0 [s]")
        x = _vector(x, self.n, "x")
        return x + dt * self.x_dot(x, _vector(u, self.m, "u"))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, m={self.m})"


class Unicycle(ControlAffine):
    """The unicycle of Eq. (22): x = (p_x [m], p_y [m], theta [rad]), u = (v, omega).

    f(x) = 0 and g(x) = [[cos theta, 0], [sin theta, 0], [0, 1]]; v in [m/s], omega in [rad/s].

    Args:
        wrap_angle: if True (default), :meth:`step` wraps theta into (-pi, pi] with
            atan2(sin, cos), as the Robotarium does after each integration step.
    """

    def __init__(self, wrap_angle: bool = True) -> None:
        super().__init__(self._drift, self._input_matrix, n=3, m=2)
        self.wrap_angle = check_flag(wrap_angle, "wrap_angle", FilterError)

    @staticmethod
    def _drift(x: np.ndarray) -> np.ndarray:
        return np.zeros(3)

    @staticmethod
    def _input_matrix(x: np.ndarray) -> np.ndarray:
        theta = float(x[2])
        return np.array([[math.cos(theta), 0.0], [math.sin(theta), 0.0], [0.0, 1.0]])

    def lie_derivatives(self, x: np.ndarray, dh_dx: np.ndarray) -> tuple[float, tuple[float, ...]]:
        """L_f h = 0 and L_g h = (dh/dp_x cos theta + dh/dp_y sin theta, dh/dtheta).

        Args:
            x: state, shape (3,).
            dh_dx: gradient of h, shape (3,).

        Returns:
            ``(0.0, (L_g h[0], L_g h[1]))``.
        """
        theta = float(x[2])
        return 0.0, (
            float(dh_dx[0]) * math.cos(theta) + float(dh_dx[1]) * math.sin(theta),
            float(dh_dx[2]),
        )

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Forward Euler with the pre-step heading (as the Robotarium integrates).

        p_x += dt v cos theta, p_y += dt v sin theta, theta += dt omega, then theta is wrapped
        into (-pi, pi] if ``wrap_angle``.

        Args:
            x: state (p_x, p_y, theta), shape (3,).
            u: input (v [m/s], omega [rad/s]), shape (2,).
            dt: step length [s], > 0.

        Returns:
            the next state, shape (3,).
        """
        if not (is_real(dt) and math.isfinite(dt) and dt > 0):
            raise FilterError(f"dt = {dt!r}: the step length must be a finite number > 0 [s]")
        x = _vector(x, 3, "x")
        u = _vector(u, 2, "u")
        theta = x[2] + dt * u[1]
        if self.wrap_angle:
            theta = math.atan2(math.sin(theta), math.cos(theta))
        return np.array(
            [x[0] + dt * u[0] * math.cos(x[2]), x[1] + dt * u[0] * math.sin(x[2]), theta]
        )

    def __repr__(self) -> str:
        return f"Unicycle(wrap_angle={self.wrap_angle})"


class SingleIntegrator(ControlAffine):
    """x_dot = u in R^n: f = 0, g = I_n.

    Args:
        n: dimension of state and input, a positive int.
    """

    def __init__(self, n: int = 2) -> None:
        super().__init__(self._drift, self._input_matrix, n=n, m=n)

    def _drift(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(self.n)

    def _input_matrix(self, x: np.ndarray) -> np.ndarray:
        return np.eye(self.n)

    def lie_derivatives(self, x: np.ndarray, dh_dx: np.ndarray) -> tuple[float, tuple[float, ...]]:
        """L_f h = 0 and L_g h = dh/dx.

        Args:
            x: state, shape (n,).
            dh_dx: gradient of h, shape (n,).

        Returns:
            ``(0.0, tuple(dh_dx))``.
        """
        _check_lengths(x, dh_dx, self.n)
        return 0.0, tuple(float(v) for v in dh_dx)

    def __repr__(self) -> str:
        return f"SingleIntegrator(n={self.n})"


class DoubleIntegrator(ControlAffine):
    """p_ddot = u in R^d, state x = (p, v) in R^(2d): f(x) = (v, 0), g = [0; I_d].

    Any h that depends on the position only has L_g h = 0 (relative degree 2): a first-order CBF
    filter cannot act on it; use :class:`~stl_cbf.barriers.HighOrderBarrier`.

    Args:
        d: dimension of the position (and of the input), a positive int; n = 2 d, m = d.
    """

    def __init__(self, d: int = 2) -> None:
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
            raise FilterError(f"d = {d!r}: the position dimension must be a positive int")
        self.d = int(d)
        super().__init__(self._drift, self._input_matrix, n=2 * self.d, m=self.d)

    def _drift(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[self.d :], np.zeros(self.d)])

    def _input_matrix(self, x: np.ndarray) -> np.ndarray:
        return np.vstack([np.zeros((self.d, self.d)), np.eye(self.d)])

    def lie_derivatives(self, x: np.ndarray, dh_dx: np.ndarray) -> tuple[float, tuple[float, ...]]:
        """L_f h = dh/dp . v and L_g h = dh/dv.

        Args:
            x: state (p, v), shape (2 d,).
            dh_dx: gradient of h, shape (2 d,).

        Returns:
            ``(L_f h, L_g h (d floats))``.
        """
        d = self.d
        _check_lengths(x, dh_dx, 2 * d)
        lf = left_sum([float(dh_dx[i]) * float(x[d + i]) for i in range(d)])
        return lf, tuple(float(dh_dx[d + i]) for i in range(d))

    def __repr__(self) -> str:
        return f"DoubleIntegrator(d={self.d})"
