"""The discrete-time CBF condition of the Robotarium's held step, exactly (docs/guarantee.md §1).

The filter of Eq. (30) enforces dh/dt >= -alpha h at the start of each
0.033 s step; the command is then held (Section V) and rps moves the unicycle by one forward-Euler
step with the heading before the step (robotarium.md §4):

    wheels: phi_L = (2 v - B omega) / (2 r),  phi_R = (2 v + B omega) / (2 r), each clipped to
            +-w_max, back to (v, omega);
    p_{k+1} = p_k + dt v (cos theta_k, sin theta_k),  theta_{k+1} = wrap(theta_k + dt omega).

For the tube h(x, t) = rho^2 - L^2 (x - s(t))^T Q (x - s(t)) (Eq. (18)) with
Q = blockdiag(Q_p, q_theta) (the maze: L = 1, Q_p = I, q_theta = 0, Eq.
(29)) the discrete-time condition

    h(x_{k+1}, t_{k+1}) >= level,   level = (1 - alpha dt) h(x_k, t_k)

holds for a command u = (v, omega) of U (an input set inside the wheel rhombus, so rps's clipping
does nothing) iff

    w_v (v - v*)^2 + w_w (omega - omega*_n)^2 <= budget,

    w_v = L^2 dt^2 kappa,   kappa = c^T Q_p c,   c = (cos theta_k, sin theta_k),
    v* = -c^T Q_p e / (kappa dt),   e = p_k - s_p(t_{k+1}),
    w_w = L^2 dt^2 q_theta,   omega*_n = (s_theta(t_{k+1}) - theta_k + 2 pi n) / dt,
    budget = rho^2 - level - L^2 b^2,   b^2 = e^T Q_p e - (c^T Q_p e)^2 / kappa,

with n the wrap branch of theta_k + dt omega (n = 0 unless it crosses +-pi). b is the Q_p-distance
from s_p(t_{k+1}) to the heading line through p_k. So the set is

* q_theta = 0: a band v in [v* - r_v, v* + r_v], r_v = sqrt(budget / w_v), times every omega,
  cut by U: a convex polygon;
* q_theta > 0: an axis-aligned ellipse centred at (v*, omega*) intersected with U;

and it is empty iff budget < 0 (b > R: the next centre is farther from the heading line than the
radius R = sqrt(rho^2 - level) / L allows) or the band / ellipse misses U.

:class:`HeldStepCBF` is the stage the maze controller calls: :meth:`HeldStepCBF.filter` returns
the command of the set nearest the nominal one (exact, :mod:`stl_cbf.convex2d`), or, if the set
is empty, the command of U that maximizes h(x_{k+1}) (nearest the nominal one among those), with
a status saying which.
"""

from __future__ import annotations

import enum
import functools
import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stl_cbf import convex2d
from stl_cbf.errors import FilterError
from stl_cbf.input_sets import InputSet

__all__ = [
    "RPS_BASE_LENGTH",
    "RPS_MAX_WHEEL_VELOCITY",
    "RPS_TIME_STEP",
    "RPS_WHEEL_RADIUS",
    "U_TOL",
    "HeldStep",
    "HeldStepCBF",
    "HeldStepProjection",
    "HeldStepSet",
    "HeldStepStatus",
]

#: rps 2.1.0 constants (robotarium.md §2.2): step [s], wheel radius [m], base length [m], wheel
#: speed cap [rad/s].
RPS_TIME_STEP = 0.033
RPS_WHEEL_RADIUS = 0.016
RPS_BASE_LENGTH = 0.11
RPS_MAX_WHEEL_VELOCITY = 12.5

#: the projection aims at the set shrunk by this relative amount of its budget, so that rounding
#: never puts the returned command outside the exact set
SHRINK = 1e-9

#: a nominal command within this distance of U [input units] counts as in U (e.g. a filter's
#: command on U's wheel edge, outside it by rounding): returned unchanged, not projected
U_TOL = 1e-12


def _finite_number(name: str, value: Any, minimum: float | None = None, strict: bool = False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise FilterError(f"{name} = {value!r}: expected a number")
    value = float(value)
    if not math.isfinite(value):
        raise FilterError(f"{name} = {value!r}: expected a finite number")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        relation = ">" if strict else ">="
        raise FilterError(f"{name} = {value!r}: expected a number {relation} {minimum}")
    return value


class HeldStep:
    """rps's step of one unicycle under a held command (robotarium.md §4), written from its facts.

    Args:
        dt: the hold time [s] (rps ``TIME_STEP`` = 0.033).
        wheel_radius: r [m] (0.016).
        base_length: B [m] (0.11 in rps 2.x; 0.105 in classic rps).
        max_wheel_speed: w_max [rad/s] (12.5).

    Raises:
        FilterError: if a parameter is not a finite number > 0.
    """

    def __init__(
        self,
        dt: float = RPS_TIME_STEP,
        wheel_radius: float = RPS_WHEEL_RADIUS,
        base_length: float = RPS_BASE_LENGTH,
        max_wheel_speed: float = RPS_MAX_WHEEL_VELOCITY,
    ) -> None:
        self.dt = _finite_number("dt", dt, 0.0, strict=True)
        self.wheel_radius = _finite_number("wheel_radius", wheel_radius, 0.0, strict=True)
        self.base_length = _finite_number("base_length", base_length, 0.0, strict=True)
        self.max_wheel_speed = _finite_number("max_wheel_speed", max_wheel_speed, 0.0, strict=True)

    def threshold(self, v: float, omega: float) -> tuple[float, float]:
        """rps ``_threshold``: each wheel clipped to +-w_max independently, back to (v, omega)."""
        r, B, cap = self.wheel_radius, self.base_length, self.max_wheel_speed
        left = (2.0 * v - B * omega) / (2.0 * r)
        right = (2.0 * v + B * omega) / (2.0 * r)
        left = min(max(left, -cap), cap)
        right = min(max(right, -cap), cap)
        return r * (left + right) / 2.0, r * (right - left) / B

    def next_pose(self, pose: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """The pose after one held step of the command u from ``pose``.

        Args:
            pose: (3,) [m, m, rad].
            u: (2,) command (v, omega) [m/s, rad/s], as sent (clipped here like rps does).

        Returns:
            (3,) next pose, heading wrapped with atan2(sin, cos) into [-pi, pi].
        """
        x, y, theta = (float(c) for c in pose)
        v, omega = self.threshold(float(u[0]), float(u[1]))
        travel = self.dt * v
        theta_next = theta + self.dt * omega
        return np.array(
            [
                x + travel * math.cos(theta),
                y + travel * math.sin(theta),
                math.atan2(math.sin(theta_next), math.cos(theta_next)),
            ]
        )

    def contains_wheels(self, input_set: InputSet, tol: float = 1e-12) -> bool:
        """True iff every vertex of ``input_set`` is within the wheel cap (clipping is a no-op)."""
        half = self.base_length / 2.0
        cap = self.wheel_radius * self.max_wheel_speed
        return all(
            abs(float(v)) + abs(float(w)) * half <= cap * (1.0 + tol) for v, w in input_set.vertices
        )

    def __repr__(self) -> str:
        return (
            f"HeldStep(dt={self.dt}, wheel_radius={self.wheel_radius}, "
            f"base_length={self.base_length}, max_wheel_speed={self.max_wheel_speed})"
        )


class HeldStepStatus(enum.IntEnum):
    """What :meth:`HeldStepSet.project` returned."""

    #: the nominal command is in the set (in U up to ``U_TOL``, h(x_{k+1}) >= level exactly):
    #: returned unchanged
    OK = 0
    #: the nearest command of the set (the nominal one is not in it)
    PROJECTED = 1
    #: the set is empty: the command of U maximizing h(x_{k+1}), nearest the nominal one among
    #: those (best effort; h(x_{k+1}) < level)
    EMPTY = 2


@dataclass(frozen=True)
class HeldStepProjection:
    """One projection onto the held-step set.

    Attributes:
        u: (2,) the command (v, omega) to send.
        status: a :class:`HeldStepStatus`.
        h_next: h(x_{k+1}, t_{k+1}) after rps's step under ``u`` (from the set's quadratic).
        level: the level the condition asks for, (1 - alpha dt) h(x_k, t_k).
        distance: ||u - u_nominal||.
    """

    u: np.ndarray
    status: HeldStepStatus
    h_next: float
    level: float
    distance: float

    @property
    def satisfied(self) -> bool:
        """True iff the command keeps the condition (status OK or PROJECTED)."""
        return self.status is not HeldStepStatus.EMPTY


@dataclass(frozen=True)
class _Piece:
    """One wrap branch: w_v (v - v*)^2 + w_w (omega - omega*)^2 <= budget on ``polygon``."""

    center: tuple[float, float]
    polygon: convex2d.Polygon  # U cut to the branch's omega range


class HeldStepSet:
    """S = {u in U : h(x_{k+1}(u), t_{k+1}) >= level} for rps's held step (module docstring).

    Build it with :meth:`HeldStepCBF.admissible_set` (from a tube) or directly.

    Args:
        pose: (3,) the pose x_k = (p_k, theta_k) at the step's start [m, m, rad].
        s_next: (3,) the tube's centre s(t_{k+1}) one step ahead.
        rho: the tube's radius rho(s, 0) >= 0.
        level: the level of h(x_{k+1}) to keep, (1 - alpha dt) h(x_k, t_k).
        input_set: U, a 2-D :class:`~stl_cbf.input_sets.InputSet` of (v, omega) inside the wheel
            rhombus of ``held_step``.
        held_step: the :class:`HeldStep` model (dt and the wheels).
        lipschitz: L >= 0.
        Q: (3, 3) weight blockdiag(Q_p (2, 2), q_theta), symmetric PSD; or a diagonal (3,).
            None: the maze's diag(1, 1, 0).

    Attributes:
        weights: (w_v, w_omega) = (L^2 dt^2 kappa, L^2 dt^2 q_theta) of the quadratic.
        v_star: v*, the speed whose step ends nearest s_p(t_{k+1}) in the Q_p norm [m/s].
        budget: rho^2 - level - L^2 b^2; < 0 means empty (b > R).
        cross_track: b, the Q_p-distance from s_p(t_{k+1}) to the heading line through p_k [m].
        radius: R = sqrt(rho^2 - level) / L [m] (inf for L = 0).
        shape: "band", "ellipse", "omega_band" or "all" (which weights are zero).
        is_empty: True iff no command of U keeps the condition.

    Raises:
        FilterError: for a bad shape, a non-finite value, a Q that is not blockdiag PSD, or an
            input set outside the wheel rhombus (rps would clip the command: intersect it with
            ``WheelSpeedLimit()``).
    """

    def __init__(
        self,
        pose: Sequence[float],
        s_next: Sequence[float],
        rho: float,
        level: float,
        input_set: InputSet,
        held_step: HeldStep | None = None,
        lipschitz: float = 1.0,
        Q: Any = None,
    ) -> None:
        held_step = HeldStep() if held_step is None else held_step
        pose = _vector("pose", pose, 3)
        s_next = _vector("s_next", s_next, 3)
        rho = _finite_number("rho", rho, 0.0)
        level = _finite_number("level", level)
        L = _finite_number("lipschitz", lipschitz, 0.0)
        Qp, q_theta = _block_weights(Q)
        self._polygon = _input_polygon(input_set, held_step)
        self.pose, self.s_next, self.rho, self.level = pose, s_next, rho, level
        self.input_set, self.held_step, self.lipschitz = input_set, held_step, L
        self.Q_p, self.q_theta = Qp, q_theta
        dt = held_step.dt
        c = (math.cos(pose[2]), math.sin(pose[2]))
        self._c = c
        e = (pose[0] - s_next[0], pose[1] - s_next[1])
        Qc = (Qp[0][0] * c[0] + Qp[0][1] * c[1], Qp[1][0] * c[0] + Qp[1][1] * c[1])
        kappa = c[0] * Qc[0] + c[1] * Qc[1]
        a = e[0] * Qc[0] + e[1] * Qc[1]
        g = Qp[0][0] * e[0] ** 2 + (Qp[0][1] + Qp[1][0]) * e[0] * e[1] + Qp[1][1] * e[1] ** 2
        L2 = L * L
        if kappa > 1e-12 * (1.0 + abs(Qp[0][0]) + abs(Qp[1][1])) and L2 > 0.0:
            v_star = -a / (kappa * dt)
            b2 = max(g - a * a / kappa, 0.0)
            w_v = L2 * dt * dt * kappa
        else:  # Q_p c = 0: the step along the heading does not change h (then a = 0 as well)
            v_star, b2, w_v = 0.0, max(g, 0.0), 0.0
        w_w = L2 * dt * dt * q_theta
        self.weights = (w_v, w_w)
        self.v_star = v_star
        self.cross_track = math.sqrt(b2)
        self.budget = rho * rho - level - L2 * b2
        self.radius = math.sqrt(max(rho * rho - level, 0.0)) / L if L > 0 else math.inf
        self.shape = {
            (True, False): "band",
            (True, True): "ellipse",
            (False, True): "omega_band",
        }.get((w_v > 0.0, w_w > 0.0), "all")
        self._pieces = self._branches(dt)
        self.is_empty = self._decide_empty()

    # ----------------------------------------------------------------------------- geometry
    def _branches(self, dt: float) -> list[_Piece]:
        """One piece per wrap branch n of theta_k + dt omega over U's omega range."""
        poly = self._polygon
        theta, s_theta = self.pose[2], self.s_next[2]
        if self.weights[1] == 0.0:
            return [_Piece((self.v_star, 0.0), poly)]
        w_lo = min(w for _, w in poly)
        w_hi = max(w for _, w in poly)
        # wrap(theta) = theta - 2 pi n on (-pi + 2 pi n, pi + 2 pi n]
        n_lo = math.ceil((theta + dt * w_lo - math.pi) / (2.0 * math.pi))
        n_hi = math.ceil((theta + dt * w_hi - math.pi) / (2.0 * math.pi))
        pieces = []
        for n in range(n_lo, n_hi + 1):
            piece = poly
            if n != n_lo or n_lo != n_hi:
                lower = (-math.pi + 2.0 * math.pi * n - theta) / dt  # omega above this ...
                upper = (math.pi + 2.0 * math.pi * n - theta) / dt  # ... and up to this
                piece = convex2d.clip(convex2d.clip(piece, 0.0, 1.0, upper), 0.0, -1.0, -lower)
            if piece:
                center = (self.v_star, (s_theta - theta + 2.0 * math.pi * n) / dt)
                pieces.append(_Piece(center, piece))
        return pieces

    def _band_polygon(self, piece: _Piece, budget: float) -> convex2d.Polygon:
        """The piece's polygon cut by the band of a quadratic with one zero weight."""
        (w_v, w_w), (cv, cw) = self.weights, piece.center
        poly = piece.polygon
        if w_v > 0.0:
            r = math.sqrt(budget / w_v)
            return convex2d.clip(convex2d.clip(poly, 1.0, 0.0, cv + r), -1.0, 0.0, r - cv)
        if w_w > 0.0:
            r = math.sqrt(budget / w_w)
            return convex2d.clip(convex2d.clip(poly, 0.0, 1.0, cw + r), 0.0, -1.0, r - cw)
        return poly

    def _decide_empty(self) -> bool:
        if self.budget < 0.0:
            return True
        for piece in self._pieces:
            if self.shape == "ellipse":
                if self._value(piece, *self._best_point(piece)) <= self.budget * (1.0 + 1e-12):
                    return False
            elif self._band_polygon(piece, self.budget):
                return False
        return True

    def _value(self, piece: _Piece, v: float, omega: float) -> float:
        return convex2d.ellipse_value(piece.center, self.weights, v, omega)

    def _best_point(self, piece: _Piece) -> tuple[float, float]:
        """argmin over the piece's polygon of the quadratic (both weights > 0).

        In the coordinates sqrt(w) (u - center) the quadratic is the squared distance to the
        origin (a positive scaling keeps the polygon convex and counter-clockwise).
        """
        (w_v, w_w), (cv, cw) = self.weights, piece.center
        sv, sw = math.sqrt(w_v), math.sqrt(w_w)
        scaled = tuple((sv * (v - cv), sw * (w - cw)) for v, w in piece.polygon)
        p = convex2d.project_polygon(scaled, 0.0, 0.0)
        return cv + p[0] / sv, cw + p[1] / sw

    # ----------------------------------------------------------------------------- queries
    def h_next(self, u: Sequence[float]) -> float:
        """h(x_{k+1}, t_{k+1}) after rps's held step under u (no clipping: u in U assumed).

        Args:
            u: (2,) command (v, omega).
        """
        v, omega = float(u[0]), float(u[1])
        theta_next = self.pose[2] + self.held_step.dt * omega
        theta_next = math.atan2(math.sin(theta_next), math.cos(theta_next))
        dt = self.held_step.dt
        ex = self.pose[0] + dt * v * self._c[0] - self.s_next[0]
        ey = self.pose[1] + dt * v * self._c[1] - self.s_next[1]
        Qp = self.Q_p
        quad = Qp[0][0] * ex * ex + (Qp[0][1] + Qp[1][0]) * ex * ey + Qp[1][1] * ey * ey
        quad += self.q_theta * (theta_next - self.s_next[2]) ** 2
        return self.rho * self.rho - self.lipschitz**2 * quad

    def contains(self, u: Sequence[float], tol: float = 1e-12) -> bool:
        """True iff u is in U (within ``tol`` input units) and h(x_{k+1}) >= level - ``tol``."""
        if len(u) != 2:
            raise FilterError(f"u has {len(u)} entries; a unicycle command is (v, omega)")
        return self.input_set.contains(u, tol) and self.h_next(u) >= self.level - tol

    def v_interval(self, omega: float) -> tuple[float, float] | None:
        """The set's commands at one turn rate: the interval of v, or None if there is none.

        Args:
            omega: the turn rate [rad/s].

        Returns:
            (v_lo, v_hi) with (v, omega) in the set iff v_lo <= v <= v_hi, or None.
        """
        omega = _finite_number("omega", omega)
        w_v, w_w = self.weights
        for piece in self._pieces:
            chord = _polygon_chord(piece.polygon, omega)
            if chord is None:
                continue
            room = self.budget - w_w * (omega - piece.center[1]) ** 2
            if room < 0.0:
                continue
            lo, hi = chord
            if w_v > 0.0:
                r = math.sqrt(room / w_v)
                lo, hi = max(lo, self.v_star - r), min(hi, self.v_star + r)
            if lo <= hi:
                return lo, hi
        return None

    def polygon(self) -> np.ndarray:
        """The set as a convex polygon, for L^2 q_theta = 0 (band & U, or all of U).

        Returns:
            (k, 2) counter-clockwise vertices (k = 0 if empty; 1 a point; 2 a segment).

        Raises:
            FilterError: if q_theta > 0 (an ellipse & U, per wrap branch: use
                :meth:`v_interval` per omega).
        """
        if self.weights[1] > 0.0:
            raise FilterError(
                f"the held-step set has shape {self.shape!r} (q_theta > 0), not one polygon; "
                "describe it with v_interval(omega)"
            )
        if self.budget < 0.0:
            return np.zeros((0, 2))
        return np.array(self._band_polygon(self._pieces[0], self.budget), dtype=float).reshape(
            -1, 2
        )

    def project(self, u_nominal: Sequence[float]) -> HeldStepProjection:
        """The command of the set nearest ``u_nominal``, exact (status OK or PROJECTED).

        OK: ``u_nominal`` is within ``U_TOL`` of U and keeps h(x_{k+1}) >= level (tested
        exactly); it is returned unchanged. If the set is empty: the command of U with the
        largest h(x_{k+1}), nearest the nominal one among those (status EMPTY).

        Args:
            u_nominal: (2,) nominal command (v, omega).
        """
        if len(u_nominal) != 2:
            raise FilterError(f"u_nominal has {len(u_nominal)} entries; expected (v, omega)")
        w0 = _finite_number("u_nominal[0]", u_nominal[0])
        w1 = _finite_number("u_nominal[1]", u_nominal[1])
        if (
            not self.is_empty
            and self.input_set.contains((w0, w1), U_TOL)
            and self.h_next((w0, w1)) >= self.level
        ):
            return self._result((w0, w1), HeldStepStatus.OK, w0, w1)
        if self.is_empty:
            return self._result(self._best_effort(w0, w1), HeldStepStatus.EMPTY, w0, w1)
        budget = self.budget * (1.0 - SHRINK)
        best, best_d = None, math.inf
        for piece in self._pieces:
            if self.shape == "ellipse":
                p = convex2d.project_ellipse_polygon(
                    piece.center, self.weights, budget, piece.polygon, w0, w1
                )
            else:
                poly = self._band_polygon(piece, budget)
                p = convex2d.project_polygon(poly, w0, w1) if poly else None
            if p is not None:
                d = math.hypot(p[0] - w0, p[1] - w1)
                if d < best_d:
                    best, best_d = p, d
        if best is None:  # the shrunk set is empty: a set of width ~1e-9 of its budget
            best = self._best_effort(w0, w1)
        return self._result(best, HeldStepStatus.PROJECTED, w0, w1)

    def _best_effort(self, w0: float, w1: float) -> tuple[float, float]:
        """argmax_{u in U} h(x_{k+1}), the nearest to the nominal command among the maximizers."""
        best, best_h = None, -math.inf
        w_v, w_w = self.weights
        for piece in self._pieces:
            if w_v > 0.0 and w_w > 0.0:
                p = self._best_point(piece)
            else:
                poly = piece.polygon
                if w_v > 0.0 or w_w > 0.0:  # minimize over one coordinate, then the nearest
                    axis = 0 if w_v > 0.0 else 1
                    lo = min(q[axis] for q in poly)
                    hi = max(q[axis] for q in poly)
                    target = min(max(piece.center[axis], lo), hi)
                    normal = (1.0, 0.0) if axis == 0 else (0.0, 1.0)
                    poly = convex2d.clip(poly, normal[0], normal[1], target)
                    poly = convex2d.clip(poly, -normal[0], -normal[1], -target)
                    if not poly:  # rounding at a vertex
                        poly = (min(piece.polygon, key=lambda q: abs(q[axis] - target)),)
                p = convex2d.project_polygon(poly, w0, w1)
            h = self.h_next(p)
            if h > best_h:
                best, best_h = p, h
        return best

    def _result(
        self, u: tuple[float, float], status: HeldStepStatus, w0: float, w1: float
    ) -> HeldStepProjection:
        return HeldStepProjection(
            u=np.array(u, dtype=float),
            status=status,
            h_next=self.h_next(u),
            level=self.level,
            distance=math.hypot(u[0] - w0, u[1] - w1),
        )

    def __repr__(self) -> str:
        return (
            f"HeldStepSet(shape={self.shape!r}, empty={self.is_empty}, v*={self.v_star:.6g}, "
            f"b={self.cross_track:.6g}, R={self.radius:.6g}, budget={self.budget:.6g})"
        )


class HeldStepCBF:
    """The discrete-time tube condition as a filter stage: h(x_{k+1}) >= (1 - alpha dt) h(x_k).

    Args:
        input_set: U, a 2-D input set inside the wheel rhombus (e.g. ``BoxInputSet.paper() &
            WheelSpeedLimit(max_wheel_speed=12.5 * 0.99)``).
        alpha: the gain of h(x_{k+1}) >= (1 - alpha dt) h(x_k) [1/s], 0 <= alpha dt <= 1 (the
            paper's 2 gives 0.066). alpha = 0 asks that h does not decrease: a valid discrete-time
            condition (h_k >= 0 still gives h_{k+1} >= 0), stricter than any alpha > 0;
            :func:`~stl_cbf.trackability.trackability_bound` handles it too.
        held_step: the :class:`HeldStep` model (default rps 2.1.0's, dt = 0.033 s).

    Raises:
        FilterError: for alpha < 0 or alpha dt > 1 (naming the value and the range), or an input
            set outside the wheel rhombus.
    """

    def __init__(
        self, input_set: InputSet, alpha: float = 2.0, held_step: HeldStep | None = None
    ) -> None:
        self.held_step = HeldStep() if held_step is None else held_step
        self.alpha = _finite_number("alpha", alpha, 0.0)
        if self.alpha * self.held_step.dt > 1.0:
            raise FilterError(
                f"alpha dt = {self.alpha} * {self.held_step.dt} > 1: the level (1 - alpha dt) h "
                f"would be negative; use 0 <= alpha <= 1 / dt = {1.0 / self.held_step.dt:.6g}"
            )
        _input_polygon(input_set, self.held_step)  # checked (and kept) once
        self.input_set = input_set

    def level(self, h: float) -> float:
        """(1 - alpha dt) h, the level h(x_{k+1}) must keep."""
        return (1.0 - self.alpha * self.held_step.dt) * float(h)

    def admissible_set(self, tube: Any, pose: Sequence[float], t: float) -> HeldStepSet:
        """The held-step set of ``tube`` at pose x_k and tube time t [s].

        Args:
            tube: an :class:`~stl_cbf.tube.ExpertTube` on (x, y, theta).
            pose: (3,) x_k.
            t: tube time of x_k [s]; the step ends at t + dt.
        """
        if getattr(tube, "n", 3) != 3:
            raise FilterError(f"the tube has n = {tube.n}; the held step needs (x, y, theta)")
        h = tube.value(pose, t)
        s_next = tube.reference(t + self.held_step.dt)[0]
        return HeldStepSet(
            pose,
            s_next,
            tube.rho,
            self.level(h),
            self.input_set,
            self.held_step,
            lipschitz=tube.lipschitz,
            Q=tube.Q,
        )

    def filter(
        self, tube: Any, pose: Sequence[float], t: float, u_nominal: Sequence[float]
    ) -> HeldStepProjection:
        """The command nearest ``u_nominal`` keeping the condition (:meth:`HeldStepSet.project`)."""
        return self.admissible_set(tube, pose, t).project(u_nominal)

    def __repr__(self) -> str:
        return (
            f"HeldStepCBF(input_set={self.input_set!r}, alpha={self.alpha}, "
            f"held_step={self.held_step!r})"
        )


# --------------------------------------------------------------------------------- helpers
def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(c) for c in value)
    except (TypeError, ValueError) as error:
        raise FilterError(f"{name} = {value!r}: expected {n} numbers") from error
    if len(out) != n:
        raise FilterError(f"{name} has {len(out)} entries; expected {n} (x, y, theta)")
    if not all(map(math.isfinite, out)):
        raise FilterError(f"{name} = {list(out)} is not finite; pass a finite pose")
    return out


def _block_weights(Q: Any) -> tuple[tuple[tuple[float, float], tuple[float, float]], float]:
    """Q_p (2, 2) and q_theta from Q = blockdiag(Q_p, q_theta) (checked once per distinct Q)."""
    if Q is None:
        return ((1.0, 0.0), (0.0, 1.0)), 0.0
    Q = np.asarray(Q, dtype=float)
    return _block_weights_of(Q.shape, Q.tobytes())


@functools.lru_cache(maxsize=16)
def _block_weights_of(
    shape: tuple[int, ...], data: bytes
) -> tuple[tuple[tuple[float, float], tuple[float, float]], float]:
    Q = np.frombuffer(data, dtype=float).reshape(shape)
    if Q.shape == (3,):
        Q = np.diag(Q)
    if Q.shape != (3, 3) or not np.all(np.isfinite(Q)):
        raise FilterError(f"Q = {Q.tolist()}: expected a finite (3, 3) matrix or diagonal (3,)")
    if np.any(Q[:2, 2] != 0.0) or np.any(Q[2, :2] != 0.0):
        raise FilterError(
            f"Q = {Q.tolist()} couples position and heading; the held-step set is derived for "
            "Q = blockdiag(Q_p, q_theta): zero Q[0:2, 2] and Q[2, 0:2]"
        )
    if not np.allclose(Q, Q.T, rtol=0.0, atol=1e-12) or np.min(np.linalg.eigvalsh(Q)) < -1e-12:
        raise FilterError(f"Q = {Q.tolist()} is not symmetric positive semidefinite")
    rows = Q.tolist()
    return ((rows[0][0], rows[0][1]), (rows[1][0], rows[1][1])), rows[2][2]


#: per input set: (the wheel model it was checked against, its vertices as float pairs)
_POLYGONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _input_polygon(input_set: Any, held_step: HeldStep) -> convex2d.Polygon:
    """U's counter-clockwise vertices, after checking U against the wheel cap (once per U)."""
    key = (held_step.wheel_radius, held_step.base_length, held_step.max_wheel_speed)
    entry = _POLYGONS.get(input_set) if isinstance(input_set, InputSet) else None
    if entry is not None and entry[0] == key:
        return entry[1]
    _check_input_set(input_set, held_step)
    polygon = tuple((float(v), float(w)) for v, w in input_set.vertices)
    _POLYGONS[input_set] = (key, polygon)
    return polygon


def _check_input_set(input_set: Any, held_step: HeldStep) -> None:
    if not isinstance(input_set, InputSet) or input_set.m != 2:
        raise FilterError(f"input_set = {input_set!r}: pass a 2-D InputSet of (v, omega)")
    if not held_step.contains_wheels(input_set):
        raise FilterError(
            f"input set {input_set!r} reaches beyond the wheel cap of {held_step!r}: rps would "
            "clip such commands; intersect it with WheelSpeedLimit()"
        )


def _polygon_chord(poly: convex2d.Polygon, omega: float) -> tuple[float, float] | None:
    """The interval of v with (v, omega) in the convex polygon, or None."""
    cut = convex2d.clip(convex2d.clip(poly, 0.0, 1.0, omega), 0.0, -1.0, -omega)
    if not cut:
        return None
    vs = [p[0] for p in cut]
    return min(vs), max(vs)
