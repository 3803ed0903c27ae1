"""The latency predictor (our addition, ``TrialParameters.latency_predictor``), and the one object
through which the maze controller uses it and the robust margin (:class:`HoldCompensation`).

The actuation model (docs/hardware_like.md, "The predictor"): a command u_k = (v, omega) sent at
step k starts to act d = ``latency_steps`` steps later, through a first-order lag of time
constant tau on the applied speeds (the same lag on each wheel is the same lag on (v, omega),
the map between them being linear), held over each step of dt and integrated as rps does
(forward Euler, pre-step heading):

    w_j = w_{j-1} + beta (u_{j-d} - w_{j-1}),   beta = 1 - exp(-dt / tau)  (1 for tau = 0),
    p_{j+1} = p_j + dt w_j^v c(theta_j),   theta_{j+1} = theta_j + dt w_j^omega.

At step k the commands u_{k-d}, ..., u_{k-1} are sent but have not all acted, and w_{k-1} follows
from all commands sent so far (w = 0 before the first). So the pose x_{k+d} at which u_k starts
to act, and the speed w_{k+d-1} it is blended with, are known functions of the measured pose x_k
and the command history: :meth:`LatencyPredictor.predict` runs the model forward d steps. It is
exact when the model is (no pose noise, the true d and tau, commands inside the wheel cap so that
neither saturation nor a dead zone acts): tests/stl_cbf/maze/test_latency.py checks it against
the shim's hardware-like mode to 1e-12.

The controller then filters for that state: the tracker, the CBF filter and the sampled-data step
are evaluated at x_{k+d} and tube time tau + d dt, and the sampled-data step asks for the applied
speed w_{k+d} = (1 - beta) w_{k+d-1} + beta u_k, an affine function of the command, so its interval
of admissible speeds becomes an interval of commands (:meth:`HoldCompensation.hold_step`). The
record keeps h, the reference and the signal time of the measured state.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.reachable_hold import MAX_CREEP
from stl_cbf.maze.robot import BASE_LENGTH, MAX_WHEEL_VELOCITY, WHEEL_MARGIN, WHEEL_RADIUS
from stl_cbf.maze.robust_margin import h_error, hold_margin, robust_sampled_data_step

MAX_LATENCY_STEPS = 30  # ~1 s: beyond the robots' own 0.5 s command timeout, not a latency


def lag_blend(dt: float, time_constant: float) -> float:
    """beta = 1 - exp(-dt / tau): the fraction of a speed change applied over one step."""
    return 1.0 if time_constant == 0.0 else -math.expm1(-dt / time_constant)


class LatencyPredictor:
    """The state at which the next command acts, from the command history (module docstring).

    Args:
        latency_steps: d, whole steps between sending a command and its first acting.
        time_constant: tau of the first-order lag of the applied speeds [s] (0: none).
        dt: the step [s].

    Attributes:
        beta: the lag's blend per step (:func:`lag_blend`).
        speed: [v, omega], the applied speed w_{k-1} of the last step (model estimate).
        pending: the d commands sent and not yet acting, oldest first (:meth:`pending`).
    """

    def __init__(self, latency_steps: int, time_constant: float, dt: float) -> None:
        self.latency_steps = int(latency_steps)
        self.dt = float(dt)
        self.beta = lag_blend(self.dt, float(time_constant))
        self._pending: deque[tuple[float, float]] = deque(
            (0.0, 0.0) for _ in range(self.latency_steps)
        )
        self.speed = [0.0, 0.0]

    @property
    def pending(self) -> list[tuple[float, float]]:
        """The d commands (v, omega) sent and not yet acting, oldest first (a copy)."""
        return list(self._pending)

    def predict(self, pose: list[float]) -> tuple[list[float], list[float]]:
        """(x_{k+d}, w_{k+d-1}): the pose at which the next command acts and the applied speed
        it is blended with, from the measured pose x_k [x, y, theta] (theta wrapped as rps)."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        wv, ww = self.speed
        b = self.beta
        for uv, uw in self._pending:
            wv += b * (uv - wv)
            ww += b * (uw - ww)
            x += self.dt * wv * math.cos(th)
            y += self.dt * wv * math.sin(th)
            th = math.atan2(math.sin(th + self.dt * ww), math.cos(th + self.dt * ww))
        return [x, y, th], [wv, ww]

    def sent(self, v: float, omega: float) -> None:
        """Record the command sent at this step; advance the model by one step."""
        self._pending.append((float(v), float(omega)))
        uv, uw = self._pending.popleft()  # the command acting over this step
        self.speed = [
            self.speed[0] + self.beta * (uv - self.speed[0]),
            self.speed[1] + self.beta * (uw - self.speed[1]),
        ]


class HoldCompensation:
    """The robust margin and/or the latency predictor, as the maze controller calls them.

    Args:
        params: the ``TrialParameters`` (``robust_margin``, ``latency_predictor``, the bounds
            ``pose_error_bound``, ``heading_error_bound`` and the actuation model
            ``actuation_latency``, ``actuation_time_constant``).
        dt: the step [s].

    Attributes:
        predictor: the :class:`LatencyPredictor` (None: the latency predictor is off).
        margin: w_bar of one hold (0 with ``robust_margin`` off), ``robust_margin.hold_margin``.
        eps: the position error of the filtered state behind gamma.
    """

    def __init__(self, params: Any, dt: float) -> None:
        p = params
        self.dt = float(dt)
        self.v_max = float(p.v_max)
        self.omega_max = float(p.omega_max)
        self.wheels = bool(p.wheel_limit)
        self.lipschitz = 1.0  # L_psi of Section V's spec (the controller asserts nothing else)
        self.predictor = (
            LatencyPredictor(p.actuation_latency, p.actuation_time_constant, self.dt)
            if p.latency_predictor
            else None
        )
        self.margin = self.eps = 0.0
        if p.robust_margin:
            self.margin, self.eps = hold_margin(
                p.pose_error_bound,
                p.heading_error_bound,
                dt=self.dt,
                v_max=self.v_max,
                latency_steps=p.actuation_latency,
                time_constant=p.actuation_time_constant,
                predicted=p.latency_predictor,
                reference_speed=p.expert_speed,
            )
        self._speed = [0.0, 0.0]  # w_{k+d-1} of the last prediction

    def hold(self, query: Any, pose: list[float], target: float, static_centers: Any,
             samples: int, spread: bool = False, turn: bool = False) -> Any:  # fmt: skip
        """The reachable hold reference of a holding query from the measured ``pose``
        (``reachable_hold.hold_reference``, the predictor's speed and pending commands; ``spread``:
        the slow creep of ``slow_creep``; ``turn``: the turn of ``turning_hold``, at U's
        omega_max), or None."""
        from stl_cbf.maze.reachable_hold import hold_reference

        pr = self.predictor
        return hold_reference(
            query, pose, pr.speed, pr.pending, beta=pr.beta, dt=self.dt, target=target,
            static_centers=static_centers, samples=samples, spread=spread,
            turn_rate=self.omega_max if turn else 0.0,
        )  # fmt: skip

    def trackable(self, tube: Any, pose: list[float], alpha: float, steps: int) -> bool:
        """Whether the tube's first ``steps`` held steps are certifiable under the lag from the
        measured ``pose`` (``reachable_hold.lag_trackable``, Eq. (H1))."""
        from stl_cbf.maze.reachable_hold import lag_trackable

        pr = self.predictor
        return lag_trackable(
            tube, pose, pr.speed, pr.pending, beta=pr.beta, dt=self.dt, alpha=alpha,
            v_max=self.v_max, omega_max=self.omega_max, steps=steps,
        )  # fmt: skip

    def applied(self, v: float, omega: float) -> tuple[float, float]:
        """(1 - beta) w_{k+d-1} + beta u: the applied speed over the hold of the command u."""
        b, (wv, ww) = self.predictor.beta, self._speed
        return (1.0 - b) * wv + b * v, (1.0 - b) * ww + b * omega

    def state(self, pose: list[float], tau: float) -> tuple[list[float], float]:
        """The pose and tube time to filter for: predicted d steps ahead, or as measured."""
        if self.predictor is None:
            return pose, tau
        ahead, self._speed = self.predictor.predict(pose)
        return ahead, tau + self.predictor.latency_steps * self.dt

    def sent(self, v: float, omega: float) -> None:
        """Record the ego command sent this step (every step, also a held zero command)."""
        if self.predictor is not None:
            self.predictor.sent(v, omega)

    def unlag(self, v: float, omega: float) -> tuple[float, float]:
        """The command, inside U, whose blend with w_{k+d-1} is nearest the applied speed
        (v, omega) wanted over the hold (exactly it when inside U). Without a lag: (v, omega),
        the filter's command, unchanged (it is in U already)."""
        if self.predictor is None or self.predictor.beta == 1.0:
            return v, omega
        b, (wv, ww) = self.predictor.beta, self._speed
        return self._clip((v - (1.0 - b) * wv) / b, (omega - (1.0 - b) * ww) / b)

    def _clip(self, v: float, omega: float) -> tuple[float, float]:
        top_v, top_w = self.v_max, self.omega_max
        if self.wheels:  # |v| + |omega| B / 2 <= r_w 12.5 * 0.99 (robot.ego_input_set)
            cap = WHEEL_RADIUS * MAX_WHEEL_VELOCITY * WHEEL_MARGIN
            top_v = min(top_v, cap)
            v = min(max(v, -top_v), top_v)
            top_w = min(top_w, max(cap - abs(v), 0.0) / (BASE_LENGTH / 2.0))
        return min(max(v, -top_v), top_v), min(max(omega, -top_w), top_w)

    def hold_step(
        self,
        x: list[float],
        s_next: Any,
        h: float,
        rho: float,
        v: float,
        omega: float,
        alpha: float,
        dt: float,
        v_max: float,
    ) -> tuple[float, float, int]:
        """The sampled-data step for the filtered state, on the command through the lag, on the
        robust ball (``robust_margin.robust_sampled_data_step``; margin 0: the plain ball).

        The applied speed over the hold is (1 - beta) w + beta u (w = w_{k+d-1} predicted, u the
        command), so the move dt ((1 - beta) w^v + beta u^v) c is the step's move of the command u
        from the pose shifted by dt (1 - beta) w^v c, with hold dt beta and gain alpha / beta
        (alpha dt, hence the ball, unchanged): the maze step then returns the command.
        """
        u_v, u_w = self.unlag(v, omega)
        gamma = h_error(rho, self.eps, self.lipschitz) if self.margin else 0.0
        if self.predictor is not None and self.predictor.beta != 1.0:
            b, free = self.predictor.beta, dt * (1.0 - self.predictor.beta) * self._speed[0]
            x = [x[0] + free * math.cos(x[2]), x[1] + free * math.sin(x[2]), x[2]]
            alpha, dt = alpha / b, dt * b
        return robust_sampled_data_step(
            x, s_next, h, rho, u_v, u_w, alpha, dt, self.margin, gamma, v_max=v_max,
            lipschitz=self.lipschitz,
        )  # fmt: skip


def compensation_for(params: Any, dt: float) -> HoldCompensation | None:
    """The controller's :class:`HoldCompensation`, or None when both switches are off."""
    if not (params.robust_margin or params.latency_predictor):
        return None
    return HoldCompensation(params, dt)


#: the switches that only act through the reachable hold, and what each does with it
_NEEDS_REACHABLE_HOLD = {
    "turning_hold": "adds turned creeps to the reachable hold",
    "slow_creep": "spreads the reachable hold's creep over the horizon",
    "clearance_tubes": "falls back on the reachable hold for tubes thinner than its radius",
}


def check_parameters(params: Any) -> None:
    """Validate the fields of the robust margin and the latency predictor (``TrialParameters``).

    Raises:
        ScenarioError: naming the bad value and the fix.
    """
    p = params
    for name in (
        "pose_error_bound",
        "heading_error_bound",
        "actuation_time_constant",
        "hold_radius",
        "clearance_radius",
    ):
        value = getattr(p, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{name} must be a number, got {value!r}")
        if not (math.isfinite(value) and value >= 0):
            raise ScenarioError(f"{name} must be finite and >= 0 (0: none), got {value!r}")
    d = p.actuation_latency
    if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= MAX_LATENCY_STEPS:
        raise ScenarioError(
            f"actuation_latency must be an int in [0, {MAX_LATENCY_STEPS}] (whole steps), got {d!r}"
        )
    if p.robust_margin and not p.sampled_data:
        raise ScenarioError(
            "robust_margin shrinks the sampled-data step's ball: it needs sampled_data = true"
        )
    if p.reachable_hold and not p.latency_predictor:
        raise ScenarioError(
            "reachable_hold follows the latency predictor's model and command history: it needs "
            "latency_predictor = true"
        )
    if p.reachable_hold and not p.hold_radius > 0:
        raise ScenarioError(
            "reachable_hold needs hold_radius > 0 [m] (the rho it creeps for), "
            f"got {p.hold_radius!r}"
        )
    for name in ("hold_radius", "clearance_radius"):
        value = getattr(p, name)
        if value > MAX_CREEP:
            raise ScenarioError(
                f"{name} = {value!r} m is more than the reachable hold can reach: its creep is at "
                f"most {MAX_CREEP} m (reachable_hold.MAX_CREEP), so its rho stays below that; give "
                f"a radius in (0, {MAX_CREEP}] m"
            )
    if p.hold_radius and not p.reachable_hold:
        raise ScenarioError(
            f"hold_radius = {p.hold_radius!r} is used only by reachable_hold, which is off: switch "
            "it on or leave the value at 0"
        )
    for switch, what in _NEEDS_REACHABLE_HOLD.items():
        if getattr(p, switch) and not p.reachable_hold:
            raise ScenarioError(f"{switch} {what}: it needs reachable_hold = true")
    if p.clearance_tubes and not p.clearance_radius > 0:
        raise ScenarioError(
            "clearance_tubes needs clearance_radius > 0 [m] (Eq. (H5)'s L (2 nu_bar + phi_bar D)), "
            f"got {p.clearance_radius!r}"
        )
    if p.clearance_planner and not p.clearance_tubes:
        raise ScenarioError(
            "clearance_planner inflates the expert's obstacles by clearance_radius: it needs "
            "clearance_tubes = true"
        )
    if p.clearance_radius and not p.clearance_tubes:
        raise ScenarioError(
            f"clearance_radius = {p.clearance_radius!r} is used only by clearance_tubes, which is "
            "off: switch it on or leave the value at 0"
        )
    used = {
        "pose_error_bound": p.robust_margin,
        "heading_error_bound": p.robust_margin,
        "actuation_latency": p.robust_margin or p.latency_predictor,
        "actuation_time_constant": p.robust_margin or p.latency_predictor,
    }
    for name, on in used.items():
        if getattr(p, name) and not on:
            raise ScenarioError(
                f"{name} = {getattr(p, name)!r} is used only by "
                f"{'robust_margin' if 'error' in name else 'robust_margin or latency_predictor'}, "
                "which is off: switch it on or leave the value at 0"
            )
