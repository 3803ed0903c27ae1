"""Trackability of a new tube: its held-step set stays non-empty until the next query.

docs/guarantee.md §2 derives and proves the condition; in short. At a query the tube starts at
the robot (||p_0 - s_p(0)|| = ``offset``, 0 in the maze) and, until the next query N =
ceil(period / dt) held steps later, its centre

    (A1) holds still for ``hold`` seconds (turn_first's re-timed expert), then moves at speed
         <= sigma (the expert's, 0.2 m/s), in directions within ``bend`` of one direction psi.

The robot's heading is delta_0 = |wrap(psi - theta_0)| off psi. The turn-then-track policy
(:func:`turn_then_track`) turns towards psi at |omega| = min(omega_bar, delta / dt) and drives the
speed v in U that ends nearest s_p(t_{k+1}). Its heading error is delta_{k+1} = delta_k - dt
|omega_k|, and its distance to the centre d_k = ||p_k - s_p(t_k)|| obeys d_{k+1} <= d_k + g_k,

    g_k = min(l_k,  2 min(sin(e_k / 2), cos(f_k / 2)) min(l_k, lam_k) + max(l_k - lam_k, 0)),

    l_k = sigma |[t_k, t_{k+1}] \\ [0, hold]|   (the centre's largest advance over step k),
    lam_k = dt vbar(omega_k)                     (vbar: U's symmetric speed range at omega_k),
    e_k = min(delta_k + bend, pi),  f_k = max(delta_k - bend, 0)
                                  (the largest and smallest angle between heading and advance).

(the first term: stand still; the second: drive min(l, lam) forwards, or backwards, along the
heading.) With D_0 = offset and D_{k+1} = D_k + g_k, the invariant is d_k <= D_k. The held-step
set of :mod:`stl_cbf.held_step` at step k is non-empty -- the policy's own command is in it -- if
for every d in [0, D_k]

    L^2 q_max (d + g_k)^2 <= alpha dt rho^2 + (1 - alpha dt) L^2 q_min d^2

(q_min, q_max the eigenvalues of Q_p; q_theta = 0): the policy's next distance is <= d_k + g_k and
the right side is (rho^2 - level) for h_k = rho^2 - L^2 ||e_k||_Q^2. The left side minus the right
is convex in d, so the two ends d = 0 and d = D_k decide. D does not depend on rho, so the
condition is rho >= rho_min with

    rho_min^2 = max_k max(L^2 q_max g_k^2, L^2 q_max D_{k+1}^2 - (1 - alpha dt) L^2 q_min D_k^2)
                / (alpha dt)

(:attr:`TrackabilityBound.min_radius`, docs/guarantee.md §2.4). alpha = 0 (the held-step
condition h_{k+1} >= h_k: h may not decrease, which still keeps h >= 0) is allowed: the condition
at every step is then max(L^2 q_max g_k^2, L^2 q_max D_{k+1}^2 - L^2 q_min D_k^2) <= 0, free of
rho, so rho_min = 0 if it holds at every step (a centre that holds and a robot on it) and
rho_min = inf otherwise (no radius certifies a centre that moves away).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stl_cbf.errors import FilterError
from stl_cbf.input_sets import InputSet

__all__ = [
    "ExpertMotion",
    "TrackabilityBound",
    "expert_motion",
    "hold_steps",
    "is_trackable",
    "speed_range",
    "trackability_bound",
    "turn_then_track",
]

#: turn rates tried when none is given: omega_bar = j / TURN_RATE_GRID times U's largest one
TURN_RATE_GRID = 16


def hold_steps(period: float, dt: float) -> int:
    """The most held steps under one tube: N = ceil(period / dt) (8 for 0.25 s at 0.033 s).

    The maze queries at the first step at or after each multiple of the period (gaps of 7 or 8
    steps); the tube of a query is judged on the post-step states x_{k+1}, ..., x_{k+N}, the last
    one before the next query replaces it.

    Args:
        period: the re-query period [s] (> 0).
        dt: the hold time [s] (> 0).
    """
    for name, value in (("period", period), ("dt", dt)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise FilterError(f"{name} = {value!r}: expected a finite number > 0 [s]")
    return max(1, math.ceil(period / dt - 1e-9))


def speed_range(input_set: InputSet, omega: float) -> float:
    """vbar(omega): the largest s with [-s, s] x {+-omega} inside U (0 if U misses it).

    Args:
        input_set: U, a 2-D input set of (v, omega).
        omega: the turn rate [rad/s].
    """
    best = math.inf
    for w in (omega, -omega):
        chord = input_set.chord2(0.0, float(w), 1.0, 0.0)
        if chord is None:
            return 0.0
        best = min(best, chord[1], -chord[0])
    return max(best, 0.0)


def _largest_turn_rate(input_set: InputSet) -> float:
    """The largest omega with (0, +-omega) in U."""
    hi = input_set.chord2(0.0, 0.0, 0.0, 1.0)
    if hi is None:
        raise FilterError(
            f"input set {input_set!r} does not contain v = omega = 0 (standing still)"
        )
    return max(0.0, min(hi[1], -hi[0]))


@dataclass(frozen=True)
class TrackabilityBound:
    """The bound of the module docstring for one tube.

    Attributes:
        trackable: rho >= rho_min: the set of every held step stays non-empty until the query.
        bound: D_N, the bound on ||p - s_p|| at the last post-step state under the tube [m].
        min_radius: rho_min, the smallest rho for which this tube is trackable [m].
        binding_step: the step k whose condition sets rho_min.
        turn_rate: omega_bar, the policy's turn rate the bound was computed for [rad/s].
        steps: N, the held steps until the next query.
        distances: (N + 1,) D_0, ..., D_N [m].
        headings: (N + 1,) delta_0, ..., delta_N [rad].
    """

    trackable: bool
    bound: float
    min_radius: float
    binding_step: int
    turn_rate: float
    steps: int
    distances: np.ndarray
    headings: np.ndarray


def _distances(
    delta: float,
    turn_rate: float,
    input_set: InputSet,
    speed: float,
    dt: float,
    steps: int,
    hold: float,
    bend: float,
    offset: float,
) -> tuple[np.ndarray, np.ndarray]:
    D = [offset]
    headings = [delta]
    for k in range(steps):
        start, end = k * dt, (k + 1) * dt
        advance = speed * max(0.0, end - max(start, hold))  # l_k
        omega = min(turn_rate, delta / dt)
        reach = dt * speed_range(input_set, omega)  # lam_k
        ahead = min(delta + bend, math.pi)  # e_k: the advance's largest angle to the heading
        behind = max(delta - bend, 0.0)  # ... and pi minus its largest angle to -heading
        factor = 2.0 * min(math.sin(ahead / 2.0), math.cos(behind / 2.0))
        chase = factor * min(advance, reach)
        chase += max(advance - reach, 0.0)
        D.append(D[-1] + min(advance, chase))
        delta = max(delta - dt * omega, 0.0)
        headings.append(delta)
    return np.array(D), np.array(headings)


def trackability_bound(
    rho: float,
    heading_error: float,
    *,
    input_set: InputSet,
    expert_speed: float = 0.2,
    dt: float = 0.033,
    period: float = 0.25,
    alpha: float = 2.0,
    lipschitz: float = 1.0,
    Q: Any = None,
    hold: float = 0.0,
    bend: float = 0.0,
    offset: float = 0.0,
    turn_rate: float | None = None,
) -> TrackabilityBound:
    """Whether a new tube is trackable from the current state, with the bound it rests on.

    Args:
        rho: the tube radius rho(s, 0) >= 0 [m].
        heading_error: delta_0 = |wrap(psi - theta_0)|, the robot's heading off the expert's
            direction psi [rad] (any angle; wrapped here).
        input_set: U (the policy uses commands of U only).
        expert_speed: sigma, the centre's speed bound [m/s] (Section V: 0.2).
        dt: the hold time [s] (rps: 0.033).
        period: the re-query period [s] (Section V: 0.25).
        alpha: the gain of the held-step condition h_{k+1} >= (1 - alpha dt) h_k [1/s],
            0 <= alpha dt <= 1 (Section V: 2; 0: h may not decrease, see the module docstring).
        lipschitz: L (Section V: 1).
        Q: (3, 3) or (3,) weights blockdiag(Q_p, 0); None: diag(1, 1, 0).
        hold: the centre holds still for this long after the query [s] (turn_first).
        bend: the centre's directions stay within this angle of psi until the next query [rad].
        offset: ||p_0 - s_p(0)|| at the query [m] (0 when x0 is the robot's position).
        turn_rate: the policy's omega_bar [rad/s]; None: the best of TURN_RATE_GRID + 1 rates
            from 0 to U's largest (smallest D_N, then smallest heading error left).

    Returns:
        a :class:`TrackabilityBound`.

    Raises:
        FilterError: for a negative or non-finite argument, alpha dt outside [0, 1], a Q with a
            heading weight (the bound is for q_theta = 0), or a turn rate U does not allow.
    """
    values = {
        "rho": rho,
        "expert_speed": expert_speed,
        "alpha": alpha,
        "lipschitz": lipschitz,
        "hold": hold,
        "bend": bend,
        "offset": offset,
    }
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise FilterError(f"{name} = {value!r}: expected a finite number >= 0")
    if not math.isfinite(heading_error):
        raise FilterError(f"heading_error = {heading_error!r}: expected a finite angle [rad]")
    steps = hold_steps(period, dt)
    if not 0.0 <= alpha * dt <= 1.0:
        raise FilterError(
            f"alpha dt = {alpha} * {dt} = {alpha * dt:g}: expected 0 <= alpha dt <= 1 "
            "(alpha <= 1 / dt)"
        )
    q_min, q_max = _position_weights(Q)
    L2, adt = lipschitz * lipschitz, alpha * dt
    delta = abs((heading_error + math.pi) % (2.0 * math.pi) - math.pi)
    top = _largest_turn_rate(input_set)
    if turn_rate is None:
        rates = [top * j / TURN_RATE_GRID for j in range(TURN_RATE_GRID + 1)]
    else:
        if not (math.isfinite(turn_rate) and 0.0 <= turn_rate <= top * (1.0 + 1e-12)):
            raise FilterError(
                f"turn_rate = {turn_rate!r}: U allows turning in place at up to {top:.6g} rad/s"
            )
        rates = [float(turn_rate)]
    best = None
    for rate in rates:
        D, headings = _distances(
            delta, rate, input_set, expert_speed, dt, steps, hold, bend, offset
        )
        g = np.diff(D)
        need = np.maximum(
            L2 * q_max * g**2, L2 * q_max * D[1:] ** 2 - (1 - adt) * L2 * q_min * D[:-1] ** 2
        )
        k = int(np.argmax(need))
        candidate = (_min_radius(float(need[k]), adt), float(headings[-1]))
        # ties (e.g. a centre that holds all period): the rate that leaves the smallest error
        if best is None or candidate < best[0]:
            best = (candidate, k, rate, D, headings)
    (min_radius, _), k, rate, D, headings = best
    return TrackabilityBound(
        trackable=bool(rho >= min_radius),
        bound=float(D[-1]),
        min_radius=min_radius,
        binding_step=k,
        turn_rate=rate,
        steps=steps,
        distances=D,
        headings=headings,
    )


def _min_radius(need: float, adt: float) -> float:
    """rho_min = sqrt(need / (alpha dt)): the smallest rho with need <= alpha dt rho^2.

    alpha = 0 (h may not decrease): the condition need <= 0 does not involve rho, so every rho
    (rho_min = 0) or none (rho_min = inf) certifies the tube.
    """
    if adt > 0.0:
        return math.sqrt(max(need, 0.0) / adt)
    return 0.0 if need <= 0.0 else math.inf


def is_trackable(rho: float, heading_error: float, **kwargs: Any) -> bool:
    """``trackability_bound(rho, heading_error, **kwargs).trackable`` (same arguments)."""
    return trackability_bound(rho, heading_error, **kwargs).trackable


def turn_then_track(
    pose: Sequence[float],
    s_next: Sequence[float],
    direction: float,
    turn_rate: float,
    input_set: InputSet,
    dt: float = 0.033,
) -> tuple[float, float]:
    """The policy of the trackability proof: turn towards psi, drive to the nearest point.

    omega = sign(wrap(psi - theta)) min(omega_bar, |wrap(psi - theta)| / dt); v = the speed of U
    at that omega whose held step ends nearest s_p(t_{k+1}) (Euclidean).

    Args:
        pose: (3,) x_k [m, m, rad].
        s_next: (>= 2,) the tube's centre s(t_{k+1}) [m].
        direction: psi, the expert's direction [rad].
        turn_rate: omega_bar [rad/s].
        input_set: U.
        dt: the hold time [s].

    Returns:
        (v, omega), a command of U.
    """
    theta = float(pose[2])
    error = (direction - theta + math.pi) % (2.0 * math.pi) - math.pi
    omega = math.copysign(min(turn_rate, abs(error) / dt), error)
    c, s = math.cos(theta), math.sin(theta)
    ahead = c * (float(s_next[0]) - float(pose[0])) + s * (float(s_next[1]) - float(pose[1]))
    chord = input_set.chord2(0.0, omega, 1.0, 0.0)
    if chord is None:
        raise FilterError(f"U has no command with omega = {omega:.6g}; lower the turn rate")
    v = min(max(ahead / dt, chord[0]), chord[1])
    return v, omega


@dataclass(frozen=True)
class ExpertMotion:
    """The centre's motion over the first seconds of an expert, as (A1) describes it.

    Attributes:
        direction: psi, the middle of the range of the moving segments' directions [rad] (the
            one that makes ``bend`` smallest); None if the centre never moves.
        hold: how long the centre stays at s(0) [s].
        bend: the largest angle between a moving segment's direction and psi [rad].
        speed: the largest segment speed [m/s].
    """

    direction: float | None
    hold: float
    bend: float
    speed: float


def expert_motion(values: Any, dt: float, duration: float, tol: float = 1e-12) -> ExpertMotion:
    """(A1)'s data of a piecewise-linear expert over [0, duration] (e.g. N dt after a query).

    Args:
        values: (T, >= 2) expert samples s_k = s(k dt), positions first [m].
        dt: their period [s].
        duration: the time span to describe [s] (the tube's N held steps: N dt).
        tol: segments shorter than this count as holding [m].

    Returns:
        an :class:`ExpertMotion` (the last sample is held beyond the signal, as in ExpertTube).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] < 2 or len(values) < 1:
        raise FilterError(f"values has shape {values.shape}; expected (T, >= 2) samples")
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(duration) and duration >= 0):
        raise FilterError(f"dt = {dt!r}, duration = {duration!r}: expected dt > 0, duration >= 0")
    count = min(len(values) - 1, math.ceil(duration / dt - 1e-9))
    steps = np.diff(values[: count + 1, :2], axis=0)  # segments starting before `duration`
    lengths = np.hypot(steps[:, 0], steps[:, 1]) if count > 0 else np.zeros(0)
    moving = np.flatnonzero(lengths > tol)
    if len(moving) == 0:
        return ExpertMotion(direction=None, hold=float(duration), bend=0.0, speed=0.0)
    angles = np.arctan2(steps[moving, 1], steps[moving, 0])
    relative = (angles - angles[0] + math.pi) % (2.0 * math.pi) - math.pi
    lo, hi = float(np.min(relative)), float(np.max(relative))
    return ExpertMotion(
        direction=float(angles[0]) + 0.5 * (lo + hi),
        hold=float(moving[0] * dt),
        bend=0.5 * (hi - lo),
        speed=float(np.max(lengths) / dt),
    )


def _position_weights(Q: Any) -> tuple[float, float]:
    """(q_min, q_max), the eigenvalues of Q_p of Q = blockdiag(Q_p, 0)."""
    if Q is None:
        return 1.0, 1.0
    Q = np.asarray(Q, dtype=float)
    if Q.shape == (3,):
        Q = np.diag(Q)
    if Q.shape != (3, 3) or not np.all(np.isfinite(Q)):
        raise FilterError(f"Q = {Q.tolist()}: expected a finite (3, 3) matrix or diagonal (3,)")
    if np.any(Q[2] != 0.0) or np.any(Q[:, 2] != 0.0):
        raise FilterError(
            f"Q = {Q.tolist()} weights the heading; the trackability bound is for "
            "Q = blockdiag(Q_p, 0) (the maze's diag(1, 1, 0))"
        )
    eig = np.linalg.eigvalsh(Q[:2, :2])
    if eig[0] < -1e-12:
        raise FilterError(f"Q = {Q.tolist()} is not positive semidefinite")
    return max(float(eig[0]), 0.0), float(eig[1])
