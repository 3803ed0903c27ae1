"""The one-hold robust margin (our addition, ``TrialParameters.robust_margin``).

The sampled-data step (:func:`stl_cbf.maze.sampled_data.sampled_data_step`) keeps the exact
one-step tube value h(x_{k+1}, t + dt) >= (1 - alpha dt) h(x_k, t) for the undisturbed held move
p_{k+1} = p_k + dt v c: with e' = p_k - s(t + dt) the move must land in the ball

    L |e' + dt v c| <= R,    R^2 = rho^2 - (1 - alpha dt) h_k                         (1)

(docs/hardware_like.md). A true move that differs from the computed one by w, |w| <= w_bar (pose
measurement error, a latency or lag not predicted), and a measured h_k that may be off by up to
gamma, keep the condition for the true state if the computed move lands in the shrunk ball

    L |e' + dt v c| <= R_m - L w_bar,   R_m^2 = rho^2 - (1 - alpha dt) min(rho^2, h_k + gamma)  (3)

since then L |e' + dt v c + w| <= R_m for every |w| <= w_bar, and R_m is computed from an upper
bound of the true h_k. :func:`hold_margin` gives w_bar and the position error behind gamma from
bounds on the measurement error and on the actuation (latency, lag), with or without the latency
predictor (:mod:`stl_cbf.maze.latency`); :func:`robust_sampled_data_step` is the maze step on the
ball (3). Numpy-free (the Robotarium's Python 3.10 and its packages suffice).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from stl_cbf.errors import ScenarioError


def hold_margin(
    position_bound: float,
    heading_bound: float,
    *,
    dt: float,
    v_max: float,
    latency_steps: int = 0,
    time_constant: float = 0.0,
    predicted: bool = False,
    reference_speed: float = 0.0,
) -> tuple[float, float]:
    """(w_bar, eps): the disturbance of one hold and the position error of the filtered state.

    The filter runs on a measured pose: position error |nu| <= ``position_bound`` (nu_bar),
    heading error |phi| <= ``heading_bound`` (phi_bar). One held move dt v c computed with the
    measured heading differs from the true one by at most dt v_max phi_bar.

    * ``predicted`` (the latency predictor on, with the true latency d and lag tau): the filtered
      state is the pose predicted d steps ahead from the measured one by the command history;
      the d predicted moves carry the same heading error, so eps = nu_bar + d dt v_max phi_bar
      and w_bar = eps + dt v_max phi_bar = nu_bar + (d + 1) dt v_max phi_bar.
    * not predicted: eps = nu_bar; the command acts d steps late, over which the ego and the
      reference move by up to d dt (v_max + ``reference_speed``), and the lagged speed differs from
      the commanded one by up to exp(-dt / tau) 2 v_max (a step change across U's speed range
      decays by exp(-dt/tau) per hold), so w_bar = nu_bar + dt v_max phi_bar
      + d dt (v_max + reference_speed) + dt exp(-dt / tau) 2 v_max.

    Args:
        position_bound: nu_bar [m], bound on the norm of the 2-D position measurement error.
        heading_bound: phi_bar [rad], bound on the heading measurement error.
        dt: the hold [s].
        v_max: U's speed bound [m/s].
        latency_steps: d, whole steps between sending a command and its acting.
        time_constant: tau of the first-order lag of the applied speeds [s] (0: none).
        predicted: whether the latency predictor compensates d and tau.
        reference_speed: bound on the tube reference's speed [m/s] (the expert's speed).

    Returns:
        (w_bar [m], eps [m]); gamma of docs/hardware_like.md Eq. (3) is :func:`h_error` (rho, eps).

    Examples:
        >>> w, eps = hold_margin(0.003, 0.03, dt=0.033, v_max=0.2)
        >>> round(w, 6), eps   # 3 mm + 0.033 * 0.2 * 0.03
        (0.003198, 0.003)
    """
    dt_v = dt * v_max
    if predicted:
        eps = position_bound + latency_steps * dt_v * heading_bound
        return eps + dt_v * heading_bound, eps
    w = position_bound + dt_v * heading_bound
    w += latency_steps * dt * (v_max + reference_speed)
    if time_constant > 0.0:
        w += dt * math.exp(-dt / time_constant) * 2.0 * v_max
    return w, position_bound


def h_error(rho: float, eps: float, lipschitz: float = 1.0) -> float:
    """gamma = 2 L rho eps + L^2 eps^2: how far h = rho^2 - L^2 |p - s|^2 moves (up, at most)
    when p moves by eps inside the tube (|p - s| <= rho / L)."""
    return 2.0 * lipschitz * rho * eps + (lipschitz * eps) ** 2


def robust_sampled_data_step(
    x: list[float],
    s_next: Any,
    h: float,
    rho: float,
    v: float,
    omega: float,
    alpha: float,
    dt: float,
    margin: float,
    gamma: float = 0.0,
    *,
    v_max: float | None = None,
    lipschitz: float = 1.0,
    step: Callable[..., tuple[float, float, int]] | None = None,
) -> tuple[float, float, int]:
    """The sampled-data step on the shrunk ball (3): robust to |w| <= ``margin`` and to an error
    of the measured h of up to ``gamma``.

    The maze step reads its ball from (rho^2 - (1 - alpha dt) h) / L^2; passing it h' with
    rho^2 - (1 - alpha dt) h' = (R_m - L w_bar)^2 gives the ball (3), everything else unchanged
    (its fallback for an empty ball too). Where R_m <= L w_bar no robust step exists: the maze
    step's own result on the measured h is returned with code 2 (best effort, not robust).
    ``margin = gamma = 0`` is exactly the maze step (the same call).

    Args:
        x, s_next, h, rho, v, omega, alpha, dt: as :func:`sampled_data_step`.
        margin: w_bar [m] (:func:`hold_margin`).
        gamma: bound on how much the true h_k exceeds ``h`` (:func:`h_error`).
        v_max: U's speed bound [m/s] (None: the maze step's default).
        lipschitz: L_psi.
        step: the maze step to call (default :func:`sampled_data_step`).

    Returns:
        (v, omega, code) as :func:`sampled_data_step`; codes 0 and 1 guarantee
        h(x_{k+1}) >= (1 - alpha dt) h_k for the true state, for every |w| <= ``margin``.

    Raises:
        ScenarioError: for a negative or non-finite margin or gamma, or alpha dt >= 1.
    """
    if step is None:
        from stl_cbf.maze.sampled_data import sampled_data_step as step
    kwargs: dict[str, Any] = {"lipschitz": lipschitz}
    if v_max is not None:
        kwargs["v_max"] = v_max
    for name, value in (("margin", margin), ("gamma", gamma)):
        if not (math.isfinite(value) and value >= 0):
            raise ScenarioError(f"robust step: {name} = {value!r} must be finite and >= 0")
    if margin == 0.0 and gamma == 0.0:
        return step(x, s_next, h, rho, v, omega, alpha, dt, **kwargs)
    decay = 1.0 - alpha * dt
    if not decay > 0.0:
        raise ScenarioError(f"alpha dt = {alpha * dt!r}: the one-step condition needs alpha dt < 1")
    upper = min(rho * rho, h + gamma)  # an upper bound of the true h_k (h <= rho^2 always)
    shrunk = math.sqrt(max(rho * rho - decay * upper, 0.0)) - lipschitz * margin
    if shrunk <= 0.0:
        v, omega, _ = step(x, s_next, h, rho, v, omega, alpha, dt, **kwargs)
        return v, omega, 2
    h_robust = (rho * rho - shrunk * shrunk) / decay  # the maze step's ball is then R_m - L w_bar
    return step(x, s_next, h_robust, rho, v, omega, alpha, dt, **kwargs)
