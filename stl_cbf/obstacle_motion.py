"""Obstacles that move between expert queries: what keeps OA > 0 (docs/guarantee.md §3).

The spec freezes each moving obstacle at its position o_i(t_r) at the query (Section V, psi_odot
item 2), and the tube then keeps ||x(t) - o_i(t_r)|| >= m (m = 0.18 m in Eq.
(25)) for every post-step state x(t) under that tube. The real obstacle moves on
for up to N = ceil(period / dt) held steps (:func:`~stl_cbf.trackability.hold_steps`), so

    ||x(t) - o_i(t)|| >= m - ||o_i(t) - o_i(t_r)|| >= m - v_o N dt.

Two ways to keep the true distance >= m:

(a) **grown margin** (:func:`grown_margin`): the spec uses m' = m + v_o N dt; then
    ||x - o_i(t)|| >= m' - v_o N dt = m. Needs a true bound v_o on every obstacle's speed.
(b) **obstacles keep clear of the ego's reach** (:func:`freeze_radius`, :func:`keeps_clear`): an
    obstacle farther than r_b = m + (v_e + v_o) N dt from the ego at the query cannot come within
    m before the next query (the ego moves <= v_e N dt, the obstacle <= v_o N dt); an obstacle
    nearer than r_b moves, until the next query, only by displacements u with

        u . (o_i(t_r) - x(t_r)) >= ||u|| v_e N dt,

    which never shortens its distance to any point the ego can reach (then ||x - o_i(t)|| >=
    ||x - o_i(t_r)|| >= m by the tube). The spec keeps the paper's m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from stl_cbf.errors import ScenarioError
from stl_cbf.trackability import hold_steps

__all__ = [
    "CONE_ROUNDING",
    "freeze_radius",
    "grown_margin",
    "keeps_clear",
    "reach",
    "retreat_half_angle",
]


def _nonnegative(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{name} = {value!r}: expected a finite number")
    if value < 0:
        raise ScenarioError(f"{name} = {value!r}: expected a number >= 0")
    return float(value)


def reach(speed: float, period: float, dt: float) -> float:
    """The farthest a robot at <= ``speed`` moves under one tube: speed N dt [m].

    Args:
        speed: its speed bound [m/s] (rps caps every robot at 0.2 m/s, one wheel at 12.5 rad/s).
        period: the re-query period [s].
        dt: the hold time [s].
    """
    return _nonnegative("speed", speed) * hold_steps(period, dt) * dt


def grown_margin(margin: float, obstacle_speed: float, period: float, dt: float) -> float:
    """Option (a): the moving-obstacle margin of the spec that keeps the true one, m + v_o N dt.

    Args:
        margin: m, the clearance to keep [m] (Eq. (25): 0.18).
        obstacle_speed: v_o, a true bound on every obstacle's speed [m/s].
        period: the re-query period [s] (0.25).
        dt: the hold time [s] (0.033).

    Returns:
        m' [m] (0.2328 for v_o = 0.2 m/s, 0.1932 for 0.05 m/s).
    """
    return _nonnegative("margin", margin) + reach(obstacle_speed, period, dt)


def freeze_radius(
    margin: float, ego_speed: float, obstacle_speed: float, period: float, dt: float
) -> float:
    """Option (b): obstacles nearer the ego at a query than this keep clear (:func:`keeps_clear`).

    Args:
        margin: m [m].
        ego_speed: v_e, the ego's speed bound [m/s] (U's largest |v|: 0.198).
        obstacle_speed: v_o [m/s].
        period: the re-query period [s].
        dt: the hold time [s].

    Returns:
        r_b = m + (v_e + v_o) N dt [m].
    """
    return (
        _nonnegative("margin", margin)
        + reach(ego_speed, period, dt)
        + reach(obstacle_speed, period, dt)
    )


def keeps_clear(
    displacement: Sequence[float],
    obstacle_at_query: Sequence[float],
    ego_at_query: Sequence[float],
    ego_reach: float,
) -> bool:
    """True iff an obstacle's displacement since the query shortens no distance the ego can reach.

    u . (o_r - x_r) >= ||u|| R_e: then for every x with ||x - x_r|| <= R_e, u . (x - o_r) <= 0, so
    ||x - o_r - u|| >= ||x - o_r||. The admissible u form a cone about o_r - x_r of half-angle
    :func:`retreat_half_angle`.

    Args:
        displacement: (2,) u = o(t) - o(t_r) [m].
        obstacle_at_query: (2,) o(t_r) [m].
        ego_at_query: (2,) x(t_r) [m].
        ego_reach: R_e = v_e N dt [m].
    """
    ux, uy = float(displacement[0]), float(displacement[1])
    nx = float(obstacle_at_query[0]) - float(ego_at_query[0])
    ny = float(obstacle_at_query[1]) - float(ego_at_query[1])
    return ux * nx + uy * ny >= math.hypot(ux, uy) * _nonnegative("ego_reach", ego_reach)


#: Relative allowance by which :func:`retreat_half_angle` shrinks the cone's cosine bound: on the
#: exact boundary u . n = ||u|| R_e the floating-point test of :func:`keeps_clear` is decided by
#: rounding (a few ulps of ||u|| ||n||); 1e-12 is far above that and moves the edge by ~1e-12 rad.
CONE_ROUNDING = 1e-12


def retreat_half_angle(distance: float, ego_reach: float) -> float:
    """Half-angle [rad] of a cone inside that of :func:`keeps_clear`: arccos(R_e (1 + eta) / d).

    The exact cone of :func:`keeps_clear` is closed, with half-angle arccos(R_e / d),
    d = ||o_r - x_r||. On its boundary the floating-point test u . n >= ||u|| R_e is decided by
    rounding, so a step aimed exactly at arccos(R_e / d) may be rejected. The half-angle returned
    here is that of the cosine bound R_e (1 + eta) / d with eta = :data:`CONE_ROUNDING`: every
    direction within it passes :func:`keeps_clear`, and it is smaller than the exact one by about
    eta R_e / sqrt(d^2 - R_e^2) rad (1e-12 relative). :func:`keeps_clear` stays the definition of
    the admissible displacements; this angle only describes (a cone inside) them.

    Args:
        distance: ||o_r - x_r|| [m] (> 0).
        ego_reach: R_e [m].

    Returns:
        the half-angle in [0, pi/2] (0: only straight away; beyond R_e >= distance none moves).
    """
    distance = _nonnegative("distance", distance)
    if distance == 0.0:
        raise ScenarioError("distance = 0: the obstacle sits on the ego; no direction keeps clear")
    ratio = _nonnegative("ego_reach", ego_reach) * (1.0 + CONE_ROUNDING) / distance
    return math.acos(ratio) if ratio <= 1.0 else 0.0
