"""The sampled-data step (our addition, ``TrialParameters.sampled_data``).

The paper's filter enforces the continuous-time condition dh/dt >= -alpha h at the start of each
0.033 s step and the command is then zero-order held (Section V, "Implementation"). Over the hold
h can fall below what the condition promises, and at a query step (e = 0) no margin on dh/dt can
act at all. :func:`sampled_data_step` corrects the filtered speed on the exact one-step value of
h instead (derivation in its docstring); :func:`heading_tolerance` is the heading error with
which the first held step after a query can keep that condition (used by ``turn_first``).
"""

from __future__ import annotations

import math
from typing import Any

from stl_cbf.maze.robot import BASE_LENGTH, MAX_WHEEL_VELOCITY, V_MAX, WHEEL_MARGIN, WHEEL_RADIUS


def sampled_data_step(
    x: list[float],
    s_next: Any,
    h: float,
    rho: float,
    v: float,
    omega: float,
    alpha: float,
    dt: float,
    v_max: float = V_MAX,
    lipschitz: float = 1.0,
) -> tuple[float, float, int]:
    """Keep the held command's one-step tube value: h(x_{k+1}, t + dt) >= (1 - alpha dt) h(x_k, t).

    The paper's filter enforces the continuous-time condition dh/dt >= -alpha h at the start of
    each 0.033 s step, and the command is then held (Section V). Over the held step the Robotarium
    moves the ego by forward Euler with the pre-step heading (rps ``step()``; the shim too):
    p_{k+1} = p_k + dt v c, c = (cos theta_k, sin theta_k) -- omega does not move p in one step.
    With L = 1 and Q = diag(1, 1, 0) (Eq. (29)) the exact next value is

        h_{k+1} = rho^2 - L^2 |p_{k+1} - s(t + dt)|^2
                = h_k - 2 L^2 dt e^T (v c - s_bar) - L^2 dt^2 |v c - s_bar|^2,

    e = p_k - s(t), s_bar = (s(t + dt) - s(t)) / dt the reference's mean velocity over the step.
    The filter's linear condition differs from this in two terms:

    * s_bar instead of the right derivative s_dot(t): the expert's 0.05 s knots fall inside the
      0.033 s steps, and where the expert stops at a knot the two differ by up to its speed;
    * the second-order term -L^2 dt^2 |v c - s_bar|^2 <= 0: up to dt^2 (v_max + sigma)^2 =
      0.033^2 0.4^2 = 1.7e-4 m^2, the square of a 13 mm tube. At e = 0 -- every query step, the
      tube starts at x0 -- L_g h = 0: the continuous condition does not depend on u at all
      (Theorem 3, case (a)), so no margin epsilon folded into dh/dt can act there, while
      h_{k+1} = rho^2 - L^2 dt^2 |v c - s_bar|^2 is exactly this loss.

    So the command is corrected on the exact one-step value instead: the discrete-time CBF
    condition h_{k+1} >= (1 - alpha dt) h_k (the forward-Euler form of dh/dt >= -alpha h, a
    standard sampled-data CBF), with e' = p_k - s(t + dt), a = c^T e', b^2 = |e'|^2 - a^2 and
    R^2 = rho^2 - (1 - alpha dt) h_k, reads (a + dt v)^2 + b^2 <= R^2 / L^2, an interval of v:

        v in [(-a - r) / dt, (-a + r) / dt],   r = sqrt(R^2 / L^2 - b^2).

    The filtered v is clipped to it (omega kept; the smallest change of the filtered command), then
    to the box and the wheel cap |v| + |omega| B / 2 <= r_w 12.5 * 0.99 (omega is reduced if v
    needs the room). If b^2 > R^2 / L^2 no speed keeps the condition (the reference moves across
    the ego's heading faster than the tube allows): then the same interval for h_{k+1} >= 0
    (R^2 = rho^2), and if even that is empty v = -a / dt, the speed that ends nearest to
    s(t + dt), clipped (best effort, returned code 2). No held speed can help then: h_{k+1} =
    rho^2 - L^2 ((a + dt v)^2 + b^2) < 0 for every v once b^2 > rho^2 / L^2; the cause is
    upstream, a thin tube whose reference leaves across the ego's heading, which
    :func:`turn_first` must catch (it looks min(5 cm, rho) ahead for that reason).

    Args:
        x: (3,) ego pose [m, m, rad] at the step's start.
        s_next: (>= 2,) reference s(t + dt) of the tube in force [m].
        h: h(x_k, t) of that tube.
        rho: its radius rho(s, 0) [m].
        v, omega: the filtered command (inside U) [m/s, rad/s].
        alpha: the class-K gain (alpha(h) = alpha h) [1/s].
        dt: the hold time [s].
        v_max: U's speed bound [m/s].
        lipschitz: L_psi (1 in Section V).

    Returns:
        (v, omega, code): the command to send; code 0 unchanged, 1 corrected, 2 best effort.
    """
    ex = x[0] - float(s_next[0])
    ey = x[1] - float(s_next[1])
    c, sn = math.cos(x[2]), math.sin(x[2])
    a = c * ex + sn * ey
    b2 = max(ex * ex + ey * ey - a * a, 0.0)
    room = (rho * rho - (1.0 - alpha * dt) * h) / (lipschitz * lipschitz) - b2
    step = a + dt * v
    if room >= 0.0 and step * step <= room:
        return v, omega, 0
    code = 1
    if room < 0.0:  # no decay-rate-alpha step: keep h_{k+1} >= 0 at least (R^2 = rho^2)
        room = rho * rho / (lipschitz * lipschitz) - b2
        code = 2
    if room >= 0.0:
        r = math.sqrt(room) * (1.0 - 1e-6)  # strictly inside: rounding never lands outside
        lo, hi = (-a - r) / dt, (-a + r) / dt
    else:
        lo = hi = -a / dt
    wheel_v = WHEEL_RADIUS * MAX_WHEEL_VELOCITY * WHEEL_MARGIN  # [m/s] one wheel's cap
    top = min(v_max, wheel_v)  # |v| allowed with omega = 0
    if lo > top or hi < -top:  # even omega = 0 leaves no room: nearest speed, best effort
        return (top if lo > top else -top), 0.0, 2
    v_new = min(max(v, lo), hi)
    v_new = min(max(v_new, -top), top)
    spare = wheel_v - abs(v_new)  # [m/s] left for the turn: |omega| B / 2 <= spare
    w_cap = max(spare, 0.0) / (BASE_LENGTH / 2.0)
    if abs(omega) > w_cap:
        omega = math.copysign(w_cap, omega)
    return v_new, omega, code


def heading_tolerance(rho: float, alpha: float, dt: float, speed: float) -> float:
    """Largest heading error [rad] with which the ego can leave x0 inside a tube of radius rho.

    At a query the tube starts at e = 0 (h = rho^2). Over the first held step the reference
    moves dt s_dot, |s_dot| = ``speed``, at an angle delta to the ego's heading c; the ego can
    only move along c, so (with the notation of :func:`sampled_data_step`) the part of the
    reference's step across c stays: b = dt speed sin(delta), and R^2 = alpha dt rho^2. The step
    keeps h_{k+1} >= (1 - alpha dt) h_k only if b^2 <= R^2, i.e.

        sin(delta) <= rho sqrt(alpha / dt) / speed.

    Half of that bound is returned (the next steps start with e != 0 and the turn is not over),
    so ``turn_first`` turns the ego in place first when its heading error is larger. For rho >=
    0.05 m (rho sqrt(alpha / dt) / 2 >= speed at 0.2 m/s) there is no bound: pi.

    This is a one-step argument and does not certify the whole period until the next query: it
    admits delta = 0.62 rad at rho = 3 cm where the N-step trackability bound
    (``stl_cbf.trackability.trackability_bound``, docs/guarantee.md §2.6) asks rho >= 6.6 cm.
    ``TrialParameters.trackable_switch`` closes that gap: it installs a tube only if the N-step
    bound certifies it (else the re-timed or the held tube), whatever this tolerance admitted.

    Args:
        rho: the tube radius rho(s, 0) [m].
        alpha: class-K gain [1/s].
        dt: hold time [s].
        speed: the expert's speed [m/s].
    """
    ratio = 0.5 * rho * math.sqrt(alpha / dt) / speed
    return math.asin(ratio) if ratio < 1.0 else math.pi
