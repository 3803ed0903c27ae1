"""Control barrier functions h(x, t) >= 0 for :class:`~stl_cbf.multi_filter.SafetyFilter`.

Each barrier answers ``evaluate(x, t) -> (h, dh/dx (n,), dh/dt)`` and carries its own constraint
settings: the class-K gain ``alpha`` (a gain k > 0 for alpha(h) = k h, or a callable class-K
function), ``soft`` with its slack ``penalty``, and a ``name`` for the result. The filter turns
each into one row of its QP (Eq. (2)):

    L_f h + L_g h . u + dh/dt >= -alpha(h).

Built-ins (each reads the coordinates ``coords`` of the state, e.g. (0, 1) = the unicycle's
position; e = p - c):

* :class:`TubeBarrier`: the expert tube h = rho^2 - L^2 ||p - s(t - t0)||_Q^2 of
  Eq. (18), an :class:`~stl_cbf.tube.ExpertTube` started at time t0;
* :class:`DiscBarrier`: stay outside (h = ||e||^2 - r^2) or inside (h = r^2 - ||e||^2) of a disc
  (a ball in any dimension; r = 0 is a point) whose centre may move, c(t) = c + c_dot (t - t_c)
  (:meth:`DiscBarrier.move`; dh/dt = -2 e . c_dot outside);
* :class:`HalfspaceBarrier`: h = n . p - b;
* :class:`PairwiseDistanceBarrier`: two agents of one stacked state keep a distance d,
  h = ||p_i - p_j||^2 - d^2;
* :class:`FunctionBarrier`: user callables h(x, t), dh/dx(x, t) and dh/dt(x, t).

High relative degree. On a :class:`~stl_cbf.dynamics.DoubleIntegrator` (x = (p, v), p_dot = v,
v_dot = u) a position barrier has L_g h = 0: the inequality above does not contain u, and the
filter cannot act. :class:`HighOrderBarrier` (the exponential / high-order CBF of relative degree
2) filters instead with

    psi_1(x, t) = h_dot + alpha_1 h = dh/dp . v + dh/dt + alpha_1 h,
    psi_1_dot + alpha_2 psi_1 >= 0,
    i.e.  L_f psi_1 + L_g psi_1 . u + dpsi_1/dt >= -alpha_2 psi_1,

with L_g psi_1 = dh/dp (non-zero away from the barrier's critical points),
dpsi_1/dp = d2h/dp2 v + d2h/dpdt + alpha_1 dh/dp, dpsi_1/dv = dh/dp, and
dpsi_1/dt = v . d2h/dpdt + d2h/dt2 + alpha_1 dh/dt. If h(x0, t0) >= 0 and psi_1(x0, t0) >= 0, the
constraint keeps psi_1 >= 0, hence h_dot >= -alpha_1 h, hence h >= 0 (both sets forward invariant).
The gains: alpha_1 > 0 sets how fast h may decay towards 0 (a larger alpha_1 allows approaching the
boundary faster but needs more braking), alpha_2 (the filter's ``alpha``) how fast psi_1 may; with
bounded inputs both must be small enough that the braking needed, about |v|^2 / (2 h-distance),
stays inside U. The built-ins give the second derivatives this needs (``second_order``); the tube
uses s_ddot = 0 on each linear segment of the expert.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from stl_cbf._checks import check_flag, is_real, real_vector
from stl_cbf._sums import left_dot, left_sum
from stl_cbf.errors import FilterError, TubeError

__all__ = [
    "DEFAULT_PENALTY",
    "Barrier",
    "DiscBarrier",
    "FunctionBarrier",
    "HalfspaceBarrier",
    "HighOrderBarrier",
    "PairwiseDistanceBarrier",
    "TubeBarrier",
]

#: default slack penalty of a soft constraint: cost penalty * delta^2, delta in units of h_dot
DEFAULT_PENALTY = 100.0


def check_alpha(alpha: Any, name: str = "alpha") -> tuple[float | None, Callable | None]:
    """Validate a class-K function: (gain, None) for a number k > 0, (None, f) for a callable.

    Raises:
        FilterError: for a number <= 0 or not finite, a bool or string, or a callable that is not
            0 at 0 and increasing on (-1, 0, 1).
    """
    if is_real(alpha):
        if not (math.isfinite(alpha) and alpha > 0):
            raise FilterError(f"{name} = {alpha!r}: a linear class-K gain must be finite and > 0")
        return float(alpha), None
    if not callable(alpha):
        raise FilterError(
            f"{name} = {alpha!r}: pass a gain > 0 (alpha(h) = k h) or a callable class-K function"
        )
    try:
        at = [float(alpha(v)) for v in (-1.0, 0.0, 1.0)]
    except Exception as error:  # a user callable: report whatever it raised
        raise FilterError(f"{name} raised {error!r} on a float argument") from error
    if at[1] != 0.0 or not (at[0] <= at[1] <= at[2]) or at[0] == at[2]:
        raise FilterError(
            f"{name}(-1), {name}(0), {name}(1) = {at}: a class-K function needs {name}(0) = 0 "
            "and must be increasing"
        )
    return None, alpha


def _coords(coords: Any, name: str = "coords") -> tuple[int, ...]:
    if isinstance(coords, (str, bytes)) or not isinstance(coords, Sequence) or not coords:
        raise FilterError(f"{name} = {coords!r}: expected a non-empty sequence of state indices")
    out = []
    for c in coords:
        if isinstance(c, (bool, np.bool_)) or not isinstance(c, (int, np.integer)) or c < 0:
            raise FilterError(f"{name} = {coords!r}: entry {c!r} is not an index >= 0")
        out.append(int(c))
    if len(set(out)) != len(out):
        raise FilterError(f"{name} = {coords!r}: repeated index")
    return tuple(out)


class Barrier:
    """One CBF constraint: h(x, t) >= 0 kept by L_f h + L_g h . u + dh/dt >= -alpha(h).

    Subclasses implement :meth:`evaluate`; built-ins that read a few coordinates implement
    ``local(p, t) -> (h, dh/dp, dh/dt)`` and, for :class:`HighOrderBarrier`,
    ``second_order(p, t) -> (h, dh/dp, dh/dt, d2h/dp2, d2h/dpdt, d2h/dt2)`` on p = x[coords].

    Args:
        alpha: class-K function of this constraint: a gain k > 0 (alpha(h) = k h) or a callable.
        soft: if True the constraint may be violated by a slack delta >= 0 (in units of h_dot)
            at the cost ``penalty * delta**2`` (see :mod:`stl_cbf.multi_filter`).
        penalty: the slack penalty of a soft constraint, > 0 (None: :data:`DEFAULT_PENALTY`);
            only with ``soft=True`` (a hard barrier has no slack to price).
        name: label in the filter's result (default: the class name and its index).
    """

    #: state indices this barrier reads (None: the whole state, for FunctionBarrier)
    coords: tuple[int, ...] | None = None
    #: the alpha used when none is passed
    DEFAULT_ALPHA = 1.0

    def __init__(
        self,
        *,
        alpha: float | Callable[[float], float] = 1.0,
        soft: bool = False,
        penalty: float | None = None,
        name: str | None = None,
    ) -> None:
        self.gain, self.alpha_function = check_alpha(alpha)
        soft = check_flag(soft, "soft", FilterError)
        if penalty is None:
            penalty = DEFAULT_PENALTY
        elif not soft:
            raise FilterError(
                f"penalty = {penalty!r} on a hard barrier (soft=False) would be ignored; pass "
                "soft=True with it, or leave it out"
            )
        if not (is_real(penalty) and math.isfinite(penalty) and penalty > 0):
            raise FilterError(f"penalty = {penalty!r}: the slack penalty must be finite and > 0")
        if name is not None and not isinstance(name, str):
            raise FilterError(f"name = {name!r}: pass a string")
        self.soft = bool(soft)
        self.penalty = float(penalty)
        self.name = name

    def alpha(self, h: float) -> float:
        """alpha(h) of this constraint."""
        return self.gain * h if self.gain is not None else float(self.alpha_function(h))

    def check_dynamics(self, dynamics: Any) -> None:
        """Raise FilterError if this barrier cannot be used with ``dynamics`` (any, here)."""

    def required_dimension(self) -> int:
        """Smallest state dimension n this barrier can read (max coordinate + 1)."""
        return 1 + max(self.coords) if self.coords else 0

    def evaluate(self, x: Sequence[float], t: float) -> tuple[float, list[float], float]:
        """(h, dh/dx (n,), dh/dt) at state x (a list of n floats) and time t [s]."""
        h, g, h_t = self.local([x[i] for i in self.coords], t)
        grad = [0.0] * len(x)
        for i, gi in zip(self.coords, g, strict=True):
            grad[i] = gi
        return h, grad, h_t

    def local(self, p: list[float], t: float) -> tuple[float, list[float], float]:
        """(h, dh/dp, dh/dt) on p = x[coords]; the built-ins' first-order data."""
        h, g, h_t, _, _, _ = self.second_order(p, t)
        return h, g, h_t

    def second_order(self, p: list[float], t: float) -> tuple:  # pragma: no cover - interface
        """(h, dh/dp (k,), dh/dt, d2h/dp2 (k, k), d2h/dpdt (k,), d2h/dt2) on p = x[coords]."""
        raise FilterError(
            f"{type(self).__name__} gives no second derivatives: it cannot be used in a "
            "HighOrderBarrier; write psi_1 as a FunctionBarrier instead"
        )

    def _label(self) -> str:
        return f", alpha={self.gain if self.gain is not None else self.alpha_function!r}" + (
            f", soft=True, penalty={self.penalty:g}" if self.soft else ""
        )


class TubeBarrier(Barrier):
    """The expert tube of Eq. (18) as a filter constraint.

    h(x, t) = tube.value(x[coords], t - t0): the tube's own time starts at ``t0`` (the query time;
    :meth:`reset` installs a new tube at each re-query, as the paper's Section V does).

    Args:
        tube: an :class:`~stl_cbf.tube.ExpertTube`.
        t0: filter time [s] of the tube's first sample.
        coords: the state indices forming the tube's state (default 0, ..., tube.n - 1).
        **kwargs: ``alpha`` (default 2.0, the paper's), ``soft``, ``penalty``, ``name``.
    """

    DEFAULT_ALPHA = 2.0  # the paper's (Eq. (30))

    def __init__(
        self, tube: Any, t0: float = 0.0, coords: Sequence[int] | None = None, **kwargs: Any
    ) -> None:
        kwargs.setdefault("alpha", self.DEFAULT_ALPHA)
        super().__init__(**kwargs)
        self.coords = None
        self.reset(tube, t0, coords)

    def reset(self, tube: Any, t0: float = 0.0, coords: Sequence[int] | None = None) -> None:
        """Use ``tube`` from filter time ``t0`` [s] on (same coordinates unless given)."""
        if not hasattr(tube, "evaluate_floats") or not hasattr(tube, "n"):
            raise FilterError(f"tube = {tube!r}: pass an ExpertTube")
        if not (is_real(t0) and math.isfinite(t0)):
            raise FilterError(f"t0 = {t0!r}: the tube's start time must be a finite number [s]")
        if coords is not None:
            self.coords = _coords(coords)
        elif self.coords is None or len(self.coords) != tube.n:
            self.coords = tuple(range(tube.n))
        if len(self.coords) != tube.n:
            raise FilterError(
                f"coords = {self.coords} has {len(self.coords)} entries; the tube has n = {tube.n}"
            )
        self.tube = tube
        self.t0 = float(t0)
        # the coordinates 0, ..., n - 1 (the tube's state is the whole state when len(x) = n):
        # kept as the very tuple, so that evaluate tests it by identity at every call
        self._whole = self.coords if self.coords == tuple(range(tube.n)) else None

    def local(self, p: list[float], t: float) -> tuple[float, list[float], float]:
        try:
            h, g, h_t = self.tube.evaluate_floats(p, t - self.t0)
        except TubeError as error:
            raise self._time_error(t, error) from error
        return h, list(g), h_t

    def evaluate(self, x: Sequence[float], t: float) -> tuple[float, list[float], float]:
        coords = self.coords
        if coords is self._whole and len(x) == len(coords):
            try:  # the whole state: no scatter
                h, g, h_t = self.tube.evaluate_floats(x, t - self.t0)
            except TubeError as error:
                raise self._time_error(t, error) from error
            return h, list(g), h_t
        return super().evaluate(x, t)

    def _time_error(self, t: float, error: Exception) -> Exception:
        """The tube's error at tube time t - t0, restated with the filter's t and this t0."""
        return TubeError(
            f"{self.name or 'TubeBarrier'}: filter time t = {t!r} with t0 = {self.t0!r} is tube "
            f"time t - t0 = {t - self.t0!r} ({error}); a tube starts at t0 (reset(tube, t0) at "
            "each query)"
        )

    def second_order(self, p: list[float], t: float) -> tuple:
        # h = rho^2 - L^2 e^T Q e, e = p - s: d2h/dp2 = -2 L^2 Q, d2h/dpdt = 2 L^2 Q s_dot,
        # d2h/dt2 = -2 L^2 s_dot^T Q s_dot (s_ddot = 0 on a linear segment)
        tube = self.tube
        h, g, h_t = tube.evaluate_floats(p, t - self.t0)
        _, s_dot = tube.reference(t - self.t0)
        L2 = tube.lipschitz**2
        Q = np.asarray(tube.Q)
        q_sdot = Q @ s_dot
        return (
            h,
            list(g),
            h_t,
            -2.0 * L2 * Q,
            (2.0 * L2 * q_sdot).tolist(),
            float(-2.0 * L2 * s_dot @ q_sdot),
        )

    def __repr__(self) -> str:
        return f"TubeBarrier({self.tube!r}, t0={self.t0:g}, coords={self.coords}{self._label()})"


class DiscBarrier(Barrier):
    """Stay outside (or inside) a disc: h = ||p - c||^2 - r^2 (outside) or r^2 - ||p - c||^2.

    The squared form is smooth everywhere (also at p = c). In any dimension k = len(coords) it is
    a ball; r = 0 with ``inside=False`` keeps p off the point c (h = 0 only at c).

    Args:
        center: c, the centre at time ``t``, shape (k,).
        radius: r >= 0 [same unit as p].
        coords: state indices of p (default (0, 1), the unicycle's and the planar integrators'
            position).
        velocity: c_dot, shape (k,), for a moving centre (default 0); dh/dt = -+2 (p - c) . c_dot.
        t: the time [s] at which the centre is at ``center``.
        inside: True to keep p inside the disc.
        **kwargs: ``alpha``, ``soft``, ``penalty``, ``name``.
    """

    def __init__(
        self,
        center: Sequence[float],
        radius: float,
        coords: Sequence[int] = (0, 1),
        velocity: Sequence[float] | None = None,
        t: float = 0.0,
        inside: bool = False,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        self.coords = _coords(coords)
        if not (is_real(radius) and math.isfinite(radius) and radius >= 0):
            raise FilterError(f"radius = {radius!r}: must be a finite number >= 0")
        self.radius = float(radius)
        self.inside = check_flag(inside, "inside", FilterError)
        self.move(center, velocity, t)

    def move(
        self, center: Sequence[float], velocity: Sequence[float] | None = None, t: float = 0.0
    ) -> None:
        """Put the centre at ``center`` (k,) at time ``t`` [s], moving with ``velocity`` (k,)
        (None: at rest): c(t') = center + velocity (t' - t) in the next calls."""
        k = len(self.coords)
        self.center = real_vector(center, "center", FilterError, k)
        self.velocity = (
            [0.0] * k if velocity is None else real_vector(velocity, "velocity", FilterError, k)
        )
        if not (is_real(t) and math.isfinite(t)):
            raise FilterError(f"t = {t!r}: must be a finite number [s]")
        self.t_center = float(t)
        self._moving = any(self.velocity)

    def center_at(self, t: float) -> list[float]:
        """c(t) = center + velocity (t - t_center)."""
        if not self._moving:
            return self.center
        tau = t - self.t_center
        return [c + tau * v for c, v in zip(self.center, self.velocity, strict=True)]

    def second_order(self, p: list[float], t: float) -> tuple:
        sign = -1.0 if self.inside else 1.0
        e = [pi - ci for pi, ci in zip(p, self.center_at(t), strict=True)]
        cv = self.velocity
        k = len(e)
        h = sign * (left_sum([v * v for v in e]) - self.radius * self.radius)
        return (
            h,
            [2.0 * sign * v for v in e],
            -2.0 * sign * left_dot(e, cv),
            2.0 * sign * np.eye(k),
            [-2.0 * sign * v for v in cv],
            2.0 * sign * left_sum([v * v for v in cv]),
        )

    def evaluate(self, x: Sequence[float], t: float) -> tuple[float, list[float], float]:
        if len(self.coords) != 2:
            return super().evaluate(x, t)
        i, j = self.coords  # the planar case in plain floats (the filter's hot path)
        c0, c1 = self.center_at(t) if self._moving else self.center
        e0, e1 = x[i] - c0, x[j] - c1
        sign = -1.0 if self.inside else 1.0
        grad = [0.0] * len(x)
        grad[i], grad[j] = 2.0 * sign * e0, 2.0 * sign * e1
        if self._moving:
            cv = self.velocity
            h_t = -2.0 * sign * (e0 * cv[0] + e1 * cv[1])
        else:
            h_t = 0.0
        return sign * (e0 * e0 + e1 * e1 - self.radius * self.radius), grad, h_t

    def local(self, p: list[float], t: float) -> tuple[float, list[float], float]:
        sign = -1.0 if self.inside else 1.0
        if len(p) == 2:  # the planar case without lists of lists
            c = self.center_at(t)
            e0, e1 = p[0] - c[0], p[1] - c[1]
            cv = self.velocity
            return (
                sign * (e0 * e0 + e1 * e1 - self.radius * self.radius),
                [2.0 * sign * e0, 2.0 * sign * e1],
                -2.0 * sign * (e0 * cv[0] + e1 * cv[1]),
            )
        h, g, h_t, _, _, _ = self.second_order(p, t)
        return h, g, h_t

    def __repr__(self) -> str:
        return (
            f"DiscBarrier(center={self.center}, radius={self.radius:g}, coords={self.coords}, "
            f"inside={self.inside}{self._label()})"
        )


class HalfspaceBarrier(Barrier):
    """h = n . p - b >= 0 (the side of a line/plane that n points to).

    Args:
        normal: n, shape (k,), not zero.
        offset: b.
        coords: state indices of p (default (0, 1)).
        **kwargs: ``alpha``, ``soft``, ``penalty``, ``name``.
    """

    def __init__(
        self, normal: Sequence[float], offset: float, coords: Sequence[int] = (0, 1), **kwargs: Any
    ) -> None:
        super().__init__(**kwargs)
        self.coords = _coords(coords)
        self.normal = real_vector(normal, "normal", FilterError, len(self.coords))
        if not any(self.normal):
            raise FilterError("normal = 0: a halfspace needs a non-zero normal")
        if not (is_real(offset) and math.isfinite(offset)):
            raise FilterError(f"offset = {offset!r}: must be a finite number")
        self.offset = float(offset)

    def local(self, p: list[float], t: float) -> tuple[float, list[float], float]:
        h = left_dot(self.normal, p) - self.offset
        return h, list(self.normal), 0.0

    def second_order(self, p: list[float], t: float) -> tuple:
        h, g, h_t = self.local(p, t)
        k = len(p)
        return h, g, h_t, np.zeros((k, k)), [0.0] * k, 0.0

    def __repr__(self) -> str:
        return (
            f"HalfspaceBarrier(normal={self.normal}, offset={self.offset:g}, "
            f"coords={self.coords}{self._label()})"
        )


class PairwiseDistanceBarrier(Barrier):
    """Two agents of one stacked state keep a distance: h = ||p_i - p_j||^2 - d^2.

    For one QP per robot (each robot filters its own input), use a :class:`DiscBarrier` of radius
    d around the other robot instead, moved each step (:meth:`DiscBarrier.move`, with its velocity
    if known); halving alpha shares the responsibility between the two robots.

    Args:
        coords_i: state indices of p_i.
        coords_j: state indices of p_j (same length, disjoint).
        distance: d >= 0.
        **kwargs: ``alpha``, ``soft``, ``penalty``, ``name``.
    """

    def __init__(
        self,
        coords_i: Sequence[int],
        coords_j: Sequence[int],
        distance: float,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        ci, cj = _coords(coords_i, "coords_i"), _coords(coords_j, "coords_j")
        if len(ci) != len(cj) or set(ci) & set(cj):
            raise FilterError(
                f"coords_i = {ci} and coords_j = {cj}: need the same length and no shared index"
            )
        if not (is_real(distance) and math.isfinite(distance) and distance >= 0):
            raise FilterError(f"distance = {distance!r}: must be a finite number >= 0")
        self.coords = ci + cj
        self.k = len(ci)
        self.distance = float(distance)

    def second_order(self, p: list[float], t: float) -> tuple:
        k = self.k
        e = [p[i] - p[k + i] for i in range(k)]
        eye = np.eye(k)
        return (
            left_sum([v * v for v in e]) - self.distance**2,
            [2.0 * v for v in e] + [-2.0 * v for v in e],
            0.0,
            2.0 * np.block([[eye, -eye], [-eye, eye]]),
            [0.0] * (2 * k),
            0.0,
        )

    def __repr__(self) -> str:
        return (
            f"PairwiseDistanceBarrier(coords_i={self.coords[: self.k]}, "
            f"coords_j={self.coords[self.k :]}, distance={self.distance:g}{self._label()})"
        )


class FunctionBarrier(Barrier):
    """A user barrier: callables ``h(x, t) -> float``, ``grad(x, t) -> (n,)``, ``dh_dt(x, t)``.

    ``x`` is passed as a float array of shape (n,). The outputs are checked on every call (a
    non-finite or wrongly shaped value raises FilterError naming the barrier).

    Args:
        h: the barrier function.
        grad: its gradient with respect to x.
        dh_dt: its partial time derivative (None: h does not depend on t).
        **kwargs: ``alpha``, ``soft``, ``penalty``, ``name``.
    """

    def __init__(
        self,
        h: Callable[[np.ndarray, float], float],
        grad: Callable[[np.ndarray, float], Any],
        dh_dt: Callable[[np.ndarray, float], float] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        for label, fn in (("h", h), ("grad", grad), ("dh_dt", dh_dt)):
            if fn is not None and not callable(fn):
                raise FilterError(f"{label} = {fn!r}: pass a callable (x, t) -> value")
        self._h, self._grad, self._dh_dt = h, grad, dh_dt

    def required_dimension(self) -> int:
        return 0

    def evaluate(self, x: Sequence[float], t: float) -> tuple[float, list[float], float]:
        xa = np.array(x, dtype=float)
        label = self.name or "FunctionBarrier"
        h = self._h(xa, t)
        if not (is_real(h) and math.isfinite(h)):
            raise FilterError(f"{label}: h(x, t) = {h!r} is not a finite real number")
        raw = self._grad(xa, t)
        array = np.asarray(raw)
        # dtype=float would turn ["1", 0] or [True, False] into numbers and ravel a (n, 1) column
        if array.dtype.kind not in "fiu" or array.ndim != 1:
            raise FilterError(
                f"{label}: grad(x, t) = {raw!r} (dtype {array.dtype}, shape {array.shape}): "
                "return a flat sequence of n real numbers"
            )
        grad = real_vector(array.astype(float), "grad", FilterError)
        if len(grad) != len(x):
            raise FilterError(
                f"{label}: grad(x, t) has {len(grad)} entries; the state has {len(x)}"
            )
        h_t = 0.0 if self._dh_dt is None else self._dh_dt(xa, t)
        if not (is_real(h_t) and math.isfinite(h_t)):
            raise FilterError(f"{label}: dh_dt(x, t) = {h_t!r} is not a finite real number")
        return float(h), grad, float(h_t)

    def __repr__(self) -> str:
        return f"FunctionBarrier(h={self._h!r}{self._label()})"


class HighOrderBarrier(Barrier):
    """The relative-degree-2 CBF psi_1 = h_dot + alpha_1 h of a position barrier (module docs).

    The filter applies this barrier's own ``alpha`` (alpha_2) to psi_1. The state layout is that
    of :class:`~stl_cbf.dynamics.DoubleIntegrator`: the velocity of position coordinate i is
    x[i + velocity_offset] (default offset: n / 2).

    Args:
        barrier: a built-in barrier with ``second_order`` (tube, disc, halfspace, pairwise).
        alpha1: the gain alpha_1 > 0 of psi_1 = h_dot + alpha_1 h.
        velocity_offset: index offset of the velocities (None: half the state dimension).
        **kwargs: ``alpha`` (alpha_2, a gain or a class-K callable; default 1.0), ``soft``,
            ``penalty``, ``name``.
    """

    def __init__(
        self,
        barrier: Barrier,
        alpha1: float = 1.0,
        velocity_offset: int | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        if not isinstance(barrier, Barrier) or barrier.coords is None:
            raise FilterError(
                f"barrier = {barrier!r}: pass a built-in barrier with coordinates (a "
                "FunctionBarrier has no second derivatives: write psi_1 as one instead)"
            )
        if barrier.soft:
            raise FilterError(
                f"barrier = {barrier!r} is soft: psi_1 is the constraint the filter sees, so pass "
                "soft=True (and penalty) to the HighOrderBarrier instead"
            )
        if barrier.alpha_function is not None or barrier.gain != type(barrier).DEFAULT_ALPHA:
            raise FilterError(
                f"barrier = {barrier!r} has its own alpha, which a HighOrderBarrier does not use "
                "(psi_1 = h_dot + alpha1 h, then alpha_2 on psi_1): pass alpha1= and alpha= to "
                "the HighOrderBarrier instead"
            )
        if not (is_real(alpha1) and math.isfinite(alpha1) and alpha1 > 0):
            raise FilterError(f"alpha1 = {alpha1!r}: the gain of psi_1 must be finite and > 0")
        if velocity_offset is not None and (
            isinstance(velocity_offset, bool)
            or not isinstance(velocity_offset, (int, np.integer))
            or velocity_offset < 1
        ):
            raise FilterError(f"velocity_offset = {velocity_offset!r}: pass an int >= 1 or None")
        self.barrier = barrier
        self.alpha1 = float(alpha1)
        self.velocity_offset = None if velocity_offset is None else int(velocity_offset)
        self.coords = barrier.coords

    def check_dynamics(self, dynamics: Any) -> None:
        """Raise FilterError unless ``dynamics`` is a DoubleIntegrator with this layout: psi_1
        reads x[i + velocity_offset] as the velocity of position i, true only there."""
        from stl_cbf.dynamics import DoubleIntegrator  # dynamics does not import barriers

        if not isinstance(dynamics, DoubleIntegrator):
            raise FilterError(
                f"{self!r} needs DoubleIntegrator dynamics (it reads x[i + n/2] as the velocity "
                f"of position i); got {dynamics!r}. For other dynamics write psi_1 as a "
                "FunctionBarrier"
            )
        if self.velocity_offset is not None and self.velocity_offset != dynamics.d:
            raise FilterError(
                f"velocity_offset = {self.velocity_offset}: {dynamics!r} keeps the velocities "
                f"at offset {dynamics.d}"
            )

    def required_dimension(self) -> int:
        top = 1 + max(self.coords)
        return top + self.velocity_offset if self.velocity_offset else 2 * top

    def h(self, x: Sequence[float], t: float) -> float:
        """The underlying barrier's h(x, t) (psi_1 is what :meth:`evaluate` returns)."""
        return self.barrier.local([float(x[i]) for i in self.coords], t)[0]

    def evaluate(self, x: Sequence[float], t: float) -> tuple[float, list[float], float]:
        """(psi_1, dpsi_1/dx (n,), dpsi_1/dt) at (x, t), the formulas of the module docstring."""
        offset = self.velocity_offset or len(x) // 2
        coords = self.coords
        p = [float(x[i]) for i in coords]
        v = np.array([float(x[i + offset]) for i in coords])
        h, g, h_t, H, g_t, h_tt = self.barrier.second_order(p, t)
        g = np.asarray(g, dtype=float)
        g_t = np.asarray(g_t, dtype=float)
        a1 = self.alpha1
        psi = float(g @ v + h_t + a1 * h)
        d_p = np.asarray(H, dtype=float) @ v + g_t + a1 * g
        grad = [0.0] * len(x)
        for i, c in enumerate(coords):
            grad[c] = float(d_p[i])
            grad[c + offset] = float(g[i])
        psi_t = float(v @ g_t + h_tt + a1 * h_t)
        return psi, grad, psi_t

    def __repr__(self) -> str:
        return f"HighOrderBarrier({self.barrier!r}, alpha1={self.alpha1:g}{self._label()})"
