"""Hold tubes that start where the lagged robot can be (``TrialParameters.reachable_hold``).

When the expert holds (rho(s, 0) = 0: no signal from x0 does better than staying at x0), the
paper's tube is the point x0 and h = -L^2 ||x - x0||^2 <= 0, = 0 only at x0. Under a command
latency of d steps and a first-order lag (latency.py's model) the robot cannot stay there: the
d commands already sent act first, and the applied speed then decays by (1 - beta) per step
whatever is sent, so from 0.2 m/s it coasts dt v (1 - beta) / beta = 17 mm (tau = 0.1 s). No
command keeps a point tube (docs/hardware_like.md, "Reachable hold tubes", Eq. (H1)-(H7)).

The reachable hold instead takes as reference the actuation model's own trajectory under an
open-loop command sequence, from the measured pose, the applied speed and the pending commands:

    u_j = (sigma v_c, 0) for j < N,  u_j = 0 for j >= N      (j = 0: the command of this step)

i.e. the coast-down of the current speed followed by a creep of N steps at v_c along the heading
(sigma = +1 forward, -1 backward), and the coast-down of the creep. Its states are the model's
predicted states x_hat_{k+j}, so with the model exact the robot that receives u_j lies on the
reference at every step (h = rho^2): the tube contains every state the lagged robot reaches under
these commands, and it is trackable by construction. The creep exists to make rho(s, 0) > 0: psi
reads Delta P = P(x0) - ||s(10) - c|| and OA, so a reference that ends ``target`` closer to the
goal centre c, with OA >= target along the way, has rho = target > 0 (Theorem 3's tube is then a
real tube, and measurement errors up to about rho are tolerated). Among sigma in {+1, -1} and
N = 0, 1, ..., the first (smallest N, forward first) reaching ``target`` is taken, else the
largest rho; if no candidate has rho > 0 the paper's point tube is kept.

rho is the formula's own robustness (``spec.robustness``) of the reference resampled at the
expert's 0.05 s, taken min with OA at every control-step state (so no state between samples is
less safe than rho says).

:func:`lag_trackable` is the same model's check of any new tube (Eq. (H1)): whether its first
query period is certifiable from the state the lagged robot is in; the controller replaces a
tube that fails it by the reachable hold (when that has rho > 0).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance

CREEP_SPEED = 0.05  # [m/s] v_c: the creep's command (a quarter of U's speed: lag ~ 5 mm)
MAX_CREEP = 0.1  # [m] the longest creep tried (half a cell side)
SETTLE_FRACTION = 1e-12  # a candidate is scored once the lag keeps less than this of a speed


@dataclass(frozen=True)
class HoldReference:
    """A reachable hold reference.

    Attributes:
        values: (n, 3) the model's poses x_hat_{k+j}, j = 0..n-1, one per control step dt.
        dt: the control step [s].
        commands: (n, 2) the open-loop commands u_j (v, omega) that produce ``values``.
        rho: rho(s, 0) of the reference (> 0), the tube radius.
        creep_steps: N; ``direction``: sigma (+1 forward, -1 backward).
        spread: k, the creep sent as k N steps at v_c / k (``slow_creep``); 1: as N steps at v_c.
        turn_steps: M, the steps of the turn in place before the creep (``turning_hold``).
    """

    values: np.ndarray
    dt: float
    commands: np.ndarray
    rho: float
    creep_steps: int
    direction: int
    spread: int = 1
    turn_steps: int = 0


def open_loop_poses(
    pose, speed, pending, commands, beta: float, dt: float
) -> np.ndarray:  # fmt: skip
    """The actuation model's poses under pending then new commands (latency.py's model).

    Args:
        pose: (3,) the measured pose x_k [x, y, theta].
        speed: (2,) the applied speed w_{k-1} [v, omega].
        pending: the d commands (v, omega) sent before step k that act at k, ..., k + d - 1.
        commands: (m, 2) the commands u_0, u_1, ... sent from step k on.
        beta: the lag's blend per step (``latency.lag_blend``).
        dt: the step [s].

    Returns:
        (d + m + 1, 3) poses x_k, x_{k+1}, ..., x_{k+d+m} (theta wrapped to (-pi, pi]).
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    wv, ww = float(speed[0]), float(speed[1])
    out = [(x, y, th)]
    for uv, uw in [*pending, *np.asarray(commands, dtype=float).tolist()]:
        wv += beta * (uv - wv)
        ww += beta * (uw - ww)
        x += dt * wv * math.cos(th)
        y += dt * wv * math.sin(th)
        th = math.atan2(math.sin(th + dt * ww), math.cos(th + dt * ww))
        out.append((x, y, th))
    return np.array(out)


def coast_distance(v: float, beta: float, dt: float) -> float:
    """D = dt |v| (1 - beta) / beta: how far the lag carries speed v once zero is sent [m]
    (Eq. (H2); the geometric series dt v sum_{j>=1} (1 - beta)^j)."""
    return 0.0 if beta >= 1.0 else dt * abs(v) * (1.0 - beta) / beta


def hold_reference(
    query,
    pose,
    speed,
    pending,
    *,
    beta: float,
    dt: float,
    target: float,
    static_centers: np.ndarray,
    samples: int,
    creep_speed: float = CREEP_SPEED,
    spread: bool = False,
    turn_rate: float = 0.0,
) -> HoldReference | None:
    """The reachable hold reference of a query whose expert holds (module docstring).

    Args:
        query: the ``ExpertQuery`` (its spec, signal's exogenous data, path distance, obstacles).
        pose: (3,) the measured ego pose at the query.
        speed: (2,) the model's applied speed w_{k-1}.
        pending: the d pending commands (oldest first).
        beta: the lag's blend per step; dt: the control step [s].
        target: the rho wanted [m] (> 0): the creep stops at the first N reaching it.
        static_centers: (S, 2) static obstacle centres (OA).
        samples: rows of the tube's reference (the tube window in control steps).
        creep_speed: v_c [m/s].
        spread: (``TrialParameters.slow_creep``) the chosen creep of N steps at v_c is sent as
            k N steps at v_c / k, k = floor((m - settle) / N) (m: the commands of the horizon):
            the same distance along the same heading, spread over psi's horizon, which reads
            Delta P only at its end (docs/hardware_like.md, Eq. (S1)-(S3)); used when its own
            rho is at least min(rho of the fast creep, ``target``), else the fast creep.
        turn_rate: (``TrialParameters.turning_hold``; 0: off) when no straight creep reaches
            ``target``, also the creeps after a turn in place at this rate [rad/s] that points
            the creep at the goal centre (Eq. (T1)); the best of all is kept.

    Returns:
        The :class:`HoldReference` with rho > 0, or None when no candidate has rho > 0.
    """
    pending = [tuple(map(float, u)) for u in pending]
    horizon = query.dt * (query.values.shape[0] - 1)  # 10 s: psi's F[10,10]
    total = max(samples, math.ceil(horizon / dt - 1e-9) + 1)
    m = total - 1 - len(pending)  # commands from step k on, so that d + m + 1 = total poses
    pd = query.path_distance
    obstacles = query.obstacles
    max_n = max(1, math.ceil(MAX_CREEP / (creep_speed * dt)))
    settle = 1 if beta >= 1.0 else math.ceil(math.log(SETTLE_FRACTION) / math.log1p(-beta))

    def score_of(cmd: np.ndarray) -> float:
        poses = open_loop_poses(pose, speed, pending, cmd, beta, dt)
        oa = float(np.min(obstacle_avoidance(poses, static_centers, obstacles)))
        return min(float(pd.difference(poses[-1, :2])), oa)

    best = None  # (score, n, sigma, turn steps M, turn rate)
    for n in range(max_n + 1):
        for sigma in (1, -1) if n else (1,):
            # scored on the first d + n + settle steps: after ``settle`` steps of zero the lag
            # keeps < 1e-12 of any speed, so the end point is the 10 s one to below a nanometre
            score = score_of(_creep_commands(min(m, n + settle), 0, 0.0, n, sigma * creep_speed))
            if best is None or score > best[0] + 1e-12:
                best = (score, n, sigma, 0, 0.0)
            if score >= target:
                break
        if best[0] >= target:
            break
    if turn_rate and best[0] < target:  # turning_hold: turn towards the goal centre first
        turn = _turn_towards(pose, speed, pending, pd.center, beta, dt, settle, turn_rate)
        if turn is not None:
            steps, rate, sigma = turn
            for n in range(1, min(max_n, m - steps - settle) + 1):
                cmd = _creep_commands(steps + n + settle, steps, rate, n, sigma * creep_speed)
                score = score_of(cmd)
                if score > best[0] + 1e-12:
                    best = (score, n, sigma, steps, rate)
                if score >= target:
                    break
    if best[0] <= 0.0:
        return None
    _, n, sigma, steps, rate = best
    cmd = _creep_commands(m, steps, rate, n, sigma * creep_speed)
    poses = open_loop_poses(pose, speed, pending, cmd, beta, dt)
    fast = _finish(query, poses, cmd, n, sigma, dt, samples, static_centers, steps)
    k = (m - settle - steps) // n if spread and n else 1
    if fast is None or k <= 1:
        return fast
    # the slow creep (Eq. (S2)): k n steps at v_c / k cover the creep's n dt v_c (the lag has
    # unit gain) and settle within the horizon, so psi's Delta P at 10 s is the fast creep's
    cmd = _creep_commands(m, steps, rate, n * k, sigma * creep_speed / k)
    poses = open_loop_poses(pose, speed, pending, cmd, beta, dt)
    slow = _finish(query, poses, cmd, n, sigma, dt, samples, static_centers, steps)
    if slow is not None and slow.rho >= min(fast.rho, target):
        return dataclasses.replace(slow, spread=k)
    return fast


def _creep_commands(length: int, turn: int, rate: float, n: int, v: float) -> np.ndarray:
    """(length, 2) commands: ``turn`` steps of (0, rate), then n steps of (v, 0), then zero."""
    cmd = np.zeros((length, 2))
    cmd[:turn, 1] = rate
    cmd[turn : turn + n, 0] = v
    return cmd


def _turn_towards(pose, speed, pending, centre, beta, dt, settle, turn_rate):
    """(M, rate, sigma) of the turn in place that points the creep at ``centre`` (Eq. (T1)):
    the heading the model settles at once zero is sent, turned by M steps of ``rate`` (the lag
    has unit gain: M dt rate) to face the centre (sigma = +1) or to face away from it (sigma =
    -1, the creep backward), whichever is the smaller turn, in the fewest steps M with
    |rate| <= ``turn_rate``; None if the turn is under half a step of ``turn_rate``."""
    rest = open_loop_poses(pose, speed, pending, np.zeros((settle, 2)), beta, dt)[-1]
    bearing = math.atan2(centre[1] - rest[1], centre[0] - rest[0])
    delta = math.atan2(math.sin(bearing - rest[2]), math.cos(bearing - rest[2]))
    sigma = 1
    if abs(delta) > math.pi / 2:  # backing up needs the smaller turn
        sigma = -1
        delta = math.atan2(math.sin(delta - math.pi), math.cos(delta - math.pi))
    if abs(delta) < 0.5 * dt * turn_rate:  # under half a step of the rate: no turn
        return None
    # the fewest steps with |rate| <= turn_rate (U's omega_max: no command the filter would clip)
    steps = math.ceil(abs(delta) / (dt * turn_rate) - 1e-9)
    return steps, math.copysign(abs(delta) / (steps * dt), delta), sigma


def _finish(
    query, poses, cmd, n, sigma, dt, samples, static_centers, turn=0
) -> HoldReference | None:
    """rho of the chosen reference from the formula itself, min OA at every control step."""
    from stl_cbf.signal import Signal

    times = np.arange(query.values.shape[0]) * query.dt
    grid = np.arange(poses.shape[0]) * dt
    resampled = np.column_stack(
        [np.interp(times, grid, poses[:, i]) for i in range(2)]
        + [np.interp(times, grid, np.unwrap(poses[:, 2]))]
    )
    signal = Signal(resampled, query.dt, exogenous=query.signal.exogenous)
    rho = float(query.spec.robustness(signal, 0))
    rho = min(rho, float(np.min(obstacle_avoidance(poses, static_centers, query.obstacles))))
    if not rho > 0.0:
        return None
    d = poses.shape[0] - 1 - cmd.shape[0]
    commands = np.vstack([cmd, np.zeros((d, 2))])[:samples]
    return HoldReference(
        values=poses[:samples].copy(),
        dt=float(dt),
        commands=commands,
        rho=rho,
        creep_steps=int(n),
        direction=int(sigma),
        turn_steps=int(turn),
    )


def lag_trackable(
    tube,
    pose,
    speed,
    pending,
    *,
    beta: float,
    dt: float,
    alpha: float,
    v_max: float,
    omega_max: float,
    steps: int,
) -> bool:
    """Whether a new tube's first ``steps`` held steps are certifiable under the lag, Eq. (H1):
    h(x_{j+1}) >= (1 - alpha dt) h(x_j) along the model's states from the measured ``pose``.

    The d pending commands move the ego regardless of the tube (their steps are checked as they
    are); from then on each step is given the command whose applied speed (1 - beta) w + beta u, u
    in [-v_max, v_max], lands nearest the reference's next position (the ball of
    docs/hardware_like.md Eq. (1) is reached iff this nearest point is in it), the turn rate
    steering towards the reference's heading. True proves a certifiable sequence exists (a
    sufficient test: a False may be
    pessimistic).

    Args:
        tube: the new ``ExpertTube`` (tube time 0 at ``pose``).
        pose: (3,) the measured pose; ``speed``: (2,) the applied speed w_{k-1}; ``pending``:
            the d pending commands.
        beta, dt, alpha: the lag's blend, the step [s], the class-K gain (alpha(h) = alpha h).
        v_max, omega_max: U's bounds (the wheel cap is not applied here); ``steps``: how
            many steps to check.
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    wv, ww = float(speed[0]), float(speed[1])
    h = tube.value([x, y, th], 0.0)
    queue = [tuple(map(float, u)) for u in pending]
    decay = 1.0 - alpha * dt
    for j in range(steps):
        s_next = tube.reference((j + 1) * dt)[0]
        c, s = math.cos(th), math.sin(th)
        if j < len(queue):
            uv, uw = queue[j]
        else:  # the speed command nearest the next reference position, then the turn rate
            free = (1.0 - beta) * wv
            along = ((s_next[0] - x) * c + (s_next[1] - y) * s) / dt
            uv = min(max((along - free) / beta, -v_max), v_max)
            err = math.atan2(math.sin(s_next[2] - th), math.cos(s_next[2] - th))
            uw = min(max(err / dt, -omega_max), omega_max)
        wv += beta * (uv - wv)
        ww += beta * (uw - ww)
        x += dt * wv * c
        y += dt * wv * s
        th = math.atan2(math.sin(th + dt * ww), math.cos(th + dt * ww))
        h_next = tube.value([x, y, th], (j + 1) * dt)
        if h_next < decay * h or h_next < 0.0:
            return False
        h = h_next
    return True
