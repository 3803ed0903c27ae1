"""One maze trial of Section V, start to end: THE trial loop (main.py and the campaign call it).

``run_trial(params, bindings)`` builds the environment E(seed), a Robotarium with N = 5 robots
(robot 0 is the ego, robots 1..4 the moving obstacles) from the injected rps modules, and runs the
standard rps loop until the final goal is reached or the time limit passes::

    x = r.get_poses(); ...; r.set_velocities(np.arange(N), dxu); r.step()

Per step (t = k * 0.033 s, the Robotarium's TIME_STEP; every command is held for one step):

1. Basing signal B(t) from the schedule (``TrialParameters.basing``): ``"never"``, ``"at_time"``
   (B = t >= basing_time) or ``"on_goal"`` (B turns true once a goal of G is reached). B selects
   the goal set (False: G, True: the home cells H) of the spec psi, Eq. (eq:example_spec).
2. Every ``expert_period`` = 0.25 s of experiment time (at the first step k with
   floor(k dt / 0.25) larger than at step k - 1, so the mean period is exactly 0.25 s) the expert
   is re-queried from the current state x(t_r): signal time reset to 0 and x0 = x(t_r) for the path
   distance; moving obstacles frozen at t_r. A query with rho(s, 0) > 0 gives a new tube
   h^s_psi(x, tau) = rho^2 - (x - s(tau))^T Q (x - s(tau)), Q = diag(1, 1, 0), tau = t - t_r,
   Eq. (eq:example_barrier_filter), built on the first ``tube_window`` = 0.5 s of s. For a thin
   tube (rho < 0.1 m) and a heading far from the expert's direction, the expert is first
   re-timed so the ego can turn in place (:func:`turn_first`; rho recomputed). If the new
   expert leaves x0 opposite to the previous plan, the previous path continued from x0 is
   used instead when its rho is >= half the new one (:func:`keep_course`; rho recomputed);
   a detour is never continued (:func:`continuable`).
   A query with rho(s, 0) = 0 -- the expert holds at x0 (no feasible path, or no progress
   possible; expert.py) -- gives the degenerate tube h = -||x - x0||_Q^2: the ego stays exactly
   where it is (u_v = 0) and h = 0. A query with rho(s, 0) < 0 (the ego is already closer than
   OA allows, OA(x0) < 0): the previous tube stays in force while it is still valid at the
   current state (h(x, tau) >= 0 and tau <= its horizon); otherwise there is no tube and the ego
   HOLDS (v = omega = 0) until a later query succeeds (``filter_status`` = -1, h = NaN there).
3. Ego: u_v from the Lyapunov tracker (stl_cbf/maze/tracking.py) for s(tau), filtered by the CBF
   filter with alpha(h) = 2 h, Eq. (eq:example_controller), and limited to U = [-0.2, 0.2] x
   [-pi/4, pi/4] and the wheel-speed limit (so the Robotarium never counts an actuator event).
   Sampled data (a deviation, ``sampled_data``): the filter's continuous-time condition is
   checked at the step's start, the command is then held for 0.033 s; its speed is corrected so
   that the held forward-Euler step keeps h(x_{k+1}) >= (1 - 2 dt) h(x_k) exactly
   (:func:`sampled_data_step` derives why a margin on dh/dt cannot do this), and for thin tubes
   ``turn_first`` uses the heading tolerance that makes the first step feasible
   (:func:`heading_tolerance`).
4. Moving obstacles: ``MovingObstacles.commands`` (stl_cbf/maze/moving_obstacles.py: rule-4
   stop logic, the rps functions taken from the bindings). While the expert holds for want of a
   path (and ``YIELD_RELEASE`` = 4 s after), obstacles on the ego's static shortest path leave it
   (``obstacles_yield``, :meth:`MovingObstacles.ego_blocked`, commands step 1b).
5. The run ends when the ego is within ``goal_tolerance`` of the centre of the current goal of the
   final goal set (H if the schedule ever turns B on, else G), or at ``duration``.

Everything is recorded in a TrialRecord (stl_cbf/maze/record.py); ``compute_time`` per step is the
timing hook used by benchmarks/control_loop.py and the deploy preflight.

stl_cbf never imports rps: the caller passes the modules in a RobotariumBindings.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.moving_obstacles import (
    BASE_LENGTH,
    MAX_WHEEL_VELOCITY,
    TIME_STEP,
    WHEEL_MARGIN,
    WHEEL_RADIUS,
    MovingObstacles,
)
from stl_cbf.maze.obstacle_avoidance import MOVING_MARGIN, STATIC_MARGIN
from stl_cbf.maze.record import HELD, TrialRecord
from stl_cbf.maze.tracking import LyapunovTracker

#: TIME_STEP (0.033 s, rps TIME_STEP) is used if the Robotarium object does not say; it and the
#: rps 2.1.0 wheel model (WHEEL_RADIUS, BASE_LENGTH, MAX_WHEEL_VELOCITY, WHEEL_MARGIN) are
#: defined once in stl_cbf/maze/moving_obstacles.py (the obstacles are Robotarium robots too).
#: The paper's input box U = [-0.2, 0.2] x [-pi/4, pi/4] (Section V, "Implementation").
V_MAX = 0.2  # [m/s]
OMEGA_MAX = math.pi / 4  # [rad/s]

BASING_SCHEDULES = ("never", "at_time", "on_goal")
FILTER_BACKENDS = ("closed_form", "cvxopt", "cvxpy")
FILTER_MODES = ("project", "qp")


@dataclass(frozen=True)
class TrialParameters:
    """All numbers of one maze trial; defaults are the paper's values (Section V).

    Attributes:
        env_seed: seed of the environment E(seed) and of every random choice of the trial.
        duration: time limit [s] of the experiment (after the initialization phase).
        expert_period: expert re-query period [s] (paper: 0.25).
        horizon: expert horizon [s] (paper: 10; psi's windows are [0, 10]).
        expert_speed: the single-integrator expert's speed [m/s] (paper: <= 0.2).
        alpha: class-K gain, alpha(h) = alpha * h (paper: 2).
        lyapunov_gain: decay rate of the tracking Lyapunov function, dV/dt = -gain V (paper: 2).
        heading_gain: turn rate per radian of heading error of the tracker [1/s] (tracking.py).
        filter_backend: "closed_form", "cvxopt" or "cvxpy" (the server has no cvxpy).
        filter_mode: "project" (paper: unbounded QP, then projection onto U) or "qp".
        v_max: linear speed bound of U [m/s] (paper: 0.2).
        omega_max: angular speed bound of U [rad/s] (paper: pi/4).
        wheel_limit: also enforce the rps wheel-speed cap (so no actuator event is counted).
        basing: basing-signal schedule, "never", "at_time" or "on_goal".
        basing_time: time [s] at which B turns true for ``basing="at_time"``.
        goal_tolerance: the ego has reached a goal within this distance [m] of its centre
            (paper: path distances converge below 0.2, half a cell side).
        stop_at_final_goal: end the run when the final goal is reached (else run to ``duration``).
        turn_first: let the ego turn in place before the expert sets off (see ``turn_first``).
        turn_threshold: heading error [rad] above which ``turn_first`` delays the expert.
        turn_rho: ``turn_first`` applies only to tubes thinner than this [m] (a thick tube
            absorbs the unicycle's turn; delaying every expert makes the ego spin in place when
            consecutive experts disagree on the direction).
        tube_window: the tube is built on the first ``tube_window`` seconds of each expert
            signal [s] (>= 2 re-query periods): h is identical there, construction is ~7x cheaper
            than on all 10 s, and a tube kept after a failed query expires at the window's end.
        sampled_data: correct the filtered command so that the held step keeps the
            discrete-time CBF condition h(x_{k+1}) >= (1 - alpha dt) h(x_k)
            (:func:`sampled_data_step`; False: the paper's continuous-time filter only).
        obstacles_yield: while the expert holds for want of a path, moving obstacles on the
            ego's static shortest path drive off it (:meth:`MovingObstacles.ego_blocked`).
        keep_course: at each query also try the previous expert's path continued from the new
            x0 (:func:`keep_course`), so the ego does not turn back and forth when the expert's
            choice flips between consecutive queries.
        keep_course_ratio: the continued path is used if its rho(s, 0) >= this times the new
            expert's rho.
        obstacle_speed: linear speed limit of the moving obstacles [m/s].
        number_of_robots: N = 5 (ego + 4 moving obstacles, Section V).
        show_figure: Robotarium ``show_figure`` (draws the maze, tube and path on the arena).
        sim_in_real_time: Robotarium ``sim_in_real_time``.
        skip_initialization: rps 2.1.0 ``skip_initialization`` (the testbed always initializes).
        draw_every: redraw the maze overlay every this many steps (show_figure only).
    """

    env_seed: int = 0
    duration: float = 60.0  # [s]
    expert_period: float = 0.25  # [s]
    horizon: float = 10.0  # [s]
    expert_speed: float = 0.2  # [m/s]
    alpha: float = 2.0  # [1/s]
    lyapunov_gain: float = 2.0  # [1/s]
    heading_gain: float = 4.0  # [1/s]
    filter_backend: str = "closed_form"
    filter_mode: str = "project"
    v_max: float = V_MAX  # [m/s]
    omega_max: float = OMEGA_MAX  # [rad/s]
    wheel_limit: bool = True
    basing: str = "on_goal"
    basing_time: float = 30.0  # [s]
    goal_tolerance: float = 0.2  # [m]
    stop_at_final_goal: bool = True
    turn_first: bool = True
    turn_threshold: float = 0.3  # [rad]
    turn_rho: float = 0.1  # [m]
    tube_window: float = 0.5  # [s]
    sampled_data: bool = True
    obstacles_yield: bool = True
    keep_course: bool = True
    keep_course_ratio: float = 0.5
    obstacle_speed: float = 0.1  # [m/s]
    number_of_robots: int = 5
    show_figure: bool = False
    sim_in_real_time: bool = False
    skip_initialization: bool = False
    draw_every: int = 1

    def __post_init__(self) -> None:
        """Validate every field (ScenarioError naming the value and the fix)."""
        if isinstance(self.env_seed, bool) or not isinstance(self.env_seed, (int, np.integer)):
            raise ScenarioError(f"env_seed must be an int, got {self.env_seed!r}")
        if self.env_seed < 0:
            raise ScenarioError(f"env_seed must be >= 0, got {self.env_seed}")
        positive = (
            "duration",
            "expert_period",
            "horizon",
            "expert_speed",
            "alpha",
            "lyapunov_gain",
            "heading_gain",
            "v_max",
            "omega_max",
            "goal_tolerance",
            "obstacle_speed",
            "tube_window",
            "turn_threshold",
            "turn_rho",
            "keep_course_ratio",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ScenarioError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ScenarioError(f"{name} must be finite and > 0, got {value!r}")
        if not (isinstance(self.basing_time, (int, float)) and math.isfinite(self.basing_time)):
            raise ScenarioError(
                f"basing_time must be a finite number [s], got {self.basing_time!r}"
            )
        if self.tube_window < 2 * self.expert_period:
            raise ScenarioError(
                f"tube_window = {self.tube_window} s is shorter than two expert periods "
                f"({2 * self.expert_period} s): use tube_window >= 2 * expert_period"
            )
        if self.v_max > V_MAX + 1e-12:
            raise ScenarioError(
                f"v_max = {self.v_max} exceeds the Robotarium's 0.2 m/s; use v_max <= 0.2"
            )
        if self.expert_speed > V_MAX + 1e-12:
            raise ScenarioError(
                f"expert_speed = {self.expert_speed} exceeds 0.2 m/s; use a value <= 0.2"
            )
        if self.obstacle_speed > V_MAX + 1e-12:
            raise ScenarioError(
                f"obstacle_speed = {self.obstacle_speed} exceeds 0.2 m/s; use a value <= 0.2"
            )
        choices = (
            ("filter_backend", FILTER_BACKENDS),
            ("filter_mode", FILTER_MODES),
            ("basing", BASING_SCHEDULES),
        )
        for name, options in choices:
            if getattr(self, name) not in options:
                raise ScenarioError(f"{name} must be one of {options}, got {getattr(self, name)!r}")
        if self.number_of_robots != 5 or isinstance(self.number_of_robots, bool):
            raise ScenarioError(
                "number_of_robots must be 5 (ego + 4 moving obstacles), "
                f"got {self.number_of_robots!r}"
            )
        flags = (
            "wheel_limit",
            "sampled_data",
            "obstacles_yield",
            "keep_course",
            "stop_at_final_goal",
            "turn_first",
            "show_figure",
            "sim_in_real_time",
        )
        for name in (*flags, "skip_initialization"):
            if not isinstance(getattr(self, name), bool):
                raise ScenarioError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if isinstance(self.draw_every, bool) or not isinstance(self.draw_every, int):
            raise ScenarioError(f"draw_every must be an int >= 1, got {self.draw_every!r}")
        if self.draw_every < 1:
            raise ScenarioError(f"draw_every must be >= 1, got {self.draw_every}")

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain JSON-serializable dict."""
        return {
            k: (v.item() if isinstance(v, np.generic) else v)
            for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrialParameters:
        """Inverse of ``to_dict``; unknown keys are errors."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ScenarioError(f"unknown TrialParameters keys {unknown}; known: {sorted(known)}")
        return cls(**values)

    def replace(self, **changes: Any) -> TrialParameters:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class RobotariumBindings:
    """The rps modules a trial uses, injected by the caller (stl_cbf never imports rps).

    Attributes:
        robotarium: module ``rps.robotarium`` (provides ``Robotarium``).
        barrier_certificates: module ``rps.utilities.barrier_certificates``.
        controllers: module ``rps.utilities.controllers``.
        transformations: module ``rps.utilities.transformations``.
        misc: module ``rps.utilities.misc``.
    """

    robotarium: ModuleType | Any
    barrier_certificates: ModuleType | Any
    controllers: ModuleType | Any
    transformations: ModuleType | Any
    misc: ModuleType | Any

    def __post_init__(self) -> None:
        """Check that the robotarium module provides a Robotarium class."""
        if not hasattr(self.robotarium, "Robotarium"):
            raise ScenarioError(
                f"RobotariumBindings.robotarium must be the module rps.robotarium "
                f"(with a Robotarium class), got {self.robotarium!r}"
            )

    @property
    def flavour(self) -> str:
        """``"rps_shim"`` if the modules are the shim's, else ``"rps"``."""
        name = getattr(self.robotarium, "__name__", "")
        return "rps_shim" if name.startswith("rps_shim") else "rps"


# ---------------------------------------------------------------------------------------------
# Robotarium helpers (V1/V2 feature detection)
# ---------------------------------------------------------------------------------------------


def make_robotarium(bindings: RobotariumBindings, params: TrialParameters, ic: np.ndarray) -> Any:
    """Construct the Robotarium by keyword (rps 2.1.0 is keyword-only), dropping unknown kwargs.

    Args:
        bindings: the rps modules.
        params: trial parameters (figure, real time, initialization flags).
        ic: (3, N) initial poses.
    """
    cls = bindings.robotarium.Robotarium
    kwargs: dict[str, Any] = {
        "number_of_robots": int(params.number_of_robots),
        "show_figure": bool(params.show_figure),
        "sim_in_real_time": bool(params.sim_in_real_time),
        "initial_conditions": np.array(ic, dtype=float),
        "skip_initialization": bool(params.skip_initialization),
    }
    try:
        sig = inspect.signature(cls.__init__)
        accepts_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        if not accepts_any:
            kwargs = {k: v for k, v in kwargs.items() if k in sig.parameters}
    except (TypeError, ValueError):  # pragma: no cover - builtins without signatures
        pass
    return cls(**kwargs)


def robotarium_error_counts(r: Any) -> dict[str, int]:
    """Collision, boundary and actuator counts read from a Robotarium after the run.

    rps 2.1.0 (and the shim) keep them in ``r._errors`` with keys ``robots_too_close``,
    ``robots_outside_boundaries`` and ``exceeded_actuator_limits``; classic rps keeps
    ``r._errors["collision"]``/``["boundary"]`` as dicts robot -> count and ``["actuator"]``.
    Missing attributes give -1 (unknown), never an exception.
    """
    errors = getattr(r, "_errors", None)
    out = {"collisions": -1, "boundary": -1, "actuator": -1}
    if not isinstance(errors, dict):
        return out
    keys = {
        "collisions": ("robots_too_close", "collision"),
        "boundary": ("robots_outside_boundaries", "boundary"),
        "actuator": ("exceeded_actuator_limits", "actuator"),
    }
    for name, candidates in keys.items():
        value = 0  # rps 2.x and the shim add a key only once it is counted: absent = never
        for key in candidates:
            if key in errors:
                value = errors[key]
                break
        if isinstance(value, dict):  # classic rps: robot id -> count
            value = max(value.values(), default=0)
        try:
            out[name] = int(value)
        except (TypeError, ValueError):
            out[name] = -1
    return out


def report(r: Any) -> None:
    """Print the Robotarium's end-of-script report: ``debug()`` (rps 2.x) or, on classic rps
    only, ``call_at_scripts_end()`` (feature-detected)."""
    if hasattr(r, "debug"):
        r.debug()
    elif hasattr(r, "call_at_scripts_end"):
        r.call_at_scripts_end()


# ---------------------------------------------------------------------------------------------
# The trial
# ---------------------------------------------------------------------------------------------


def query_steps(n_steps: int, dt: float, period: float) -> np.ndarray:
    """(n_steps,) bool: the steps k at which the expert is re-queried.

    Step 0 and every step k with floor(k dt / period) > floor((k - 1) dt / period), i.e. the first
    step at or after each multiple of ``period``: with dt = 0.033 s and period = 0.25 s the gaps are
    7 or 8 steps and the mean period is exactly 0.25 s.
    """
    k = np.arange(n_steps)
    # the small epsilon keeps k dt = m period (up to rounding) on the query side
    slot = np.floor(k * dt / period + 1e-9)
    out = np.ones(n_steps, dtype=bool)
    out[1:] = slot[1:] > slot[:-1]
    return out


@dataclass
class TrialControllers:
    """Everything the loop calls, built once by :func:`build_controllers`.

    Attributes:
        env: the MazeEnvironment E(seed).
        tracker: the Lyapunov tracker u_v (tracking.py).
        ego_filter: the CBFFilter with alpha(h) = 2 h and U (box & wheel limit).
        planner: the expert (single-integrator planner) for s(t).
        obstacles: the moving obstacles' driver (``MovingObstacles``: rule-4 stop logic,
            the rps certificate; ``commands(poses)`` per step).
    """

    env: Any
    tracker: LyapunovTracker
    ego_filter: Any
    planner: Any
    obstacles: MovingObstacles


def input_set(params: TrialParameters) -> Any:
    """The ego's input set U: the paper's box, intersected with the rps wheel-speed cap.

    The wheel cap uses rps 2.1.0's base length 0.11 m (classic rps: 0.105 m, which gives smaller
    wheel speeds for the same command) and ``WHEEL_MARGIN`` of 12.5 rad/s, so no command the ego
    sends is ever counted as an actuator event by the Robotarium.
    """
    from stl_cbf.input_sets import BoxInputSet, WheelSpeedLimit

    box = BoxInputSet([-params.v_max, -params.omega_max], [params.v_max, params.omega_max])
    if not params.wheel_limit:
        return box
    wheels = WheelSpeedLimit(
        max_wheel_speed=MAX_WHEEL_VELOCITY * WHEEL_MARGIN,
        wheel_radius=WHEEL_RADIUS,
        base_length=BASE_LENGTH,
    )
    return box & wheels


def build_controllers(
    params: TrialParameters, bindings: RobotariumBindings, env: Any = None
) -> TrialControllers:
    """Build the environment, ego tracker and filter, expert and moving obstacles of a trial.

    Args:
        params: the trial parameters.
        bindings: the rps modules (the moving obstacles use rps's transformations and barrier
            certificates from here).
        env: a MazeEnvironment to use instead of ``generate_environment(params.env_seed)``.
    """
    from stl_cbf.dynamics import Unicycle
    from stl_cbf.maze.environment import generate_environment
    from stl_cbf.maze.expert import ExpertPlanner
    from stl_cbf.safety_filter import CBFFilter

    if env is None:
        env = generate_environment(params.env_seed)
    tracker = LyapunovTracker(gain=params.lyapunov_gain, heading_gain=params.heading_gain)
    ego_filter = CBFFilter(
        dynamics=Unicycle(),
        alpha=params.alpha,  # alpha(h) = 2 h, Eq. (eq:example_controller)
        input_set=input_set(params),
        mode=params.filter_mode,
        backend=params.filter_backend,
    )
    planner = ExpertPlanner(env, speed=params.expert_speed, horizon=params.horizon)
    obstacles = MovingObstacles(
        env,
        rng=np.random.default_rng(np.random.SeedSequence([int(params.env_seed), 4])),
        speed=params.obstacle_speed,
        # rps's own tools, as in the rps examples (robotarium.md §2.3, §2.5): SI -> unicycle map
        # and the unicycle barrier certificate with the arena boundary (SI radius 0.18 m at
        # points 0.03 m ahead); the ego's position joins it as an obstacle point
        si_to_uni=bindings.transformations.create_si_to_uni_dynamics(),
        barrier=bindings.barrier_certificates.create_uni_barrier_certificate_with_boundary(),
    )
    return TrialControllers(
        env=env, tracker=tracker, ego_filter=ego_filter, planner=planner, obstacles=obstacles
    )


#: Obstacles keep yielding until the ego's expert has found paths for this long [s] (the
#: expert's feasibility can alternate between consecutive queries while an obstacle leaves).
#: 145 paper seeds reaching home, initialization on / off: 0 s 140/-, 2 s 144/141, 3 s 143/142,
#: 4 s 143/144 (the experiments' paper_fig3 config skips the initialization).
YIELD_RELEASE = 4.0


def _make_artist(r: Any, env: Any) -> Any:
    """A MazeArtist on the Robotarium's axes (rps 2.x ``_axes_handle``, classic ``axes``)."""
    ax = getattr(r, "_axes_handle", None) or getattr(r, "axes", None)
    if ax is None:  # e.g. the shim's headless override turned the figure off
        return None
    from stl_cbf.maze.drawing import MazeArtist

    return MazeArtist(ax, env)


def run_trial(
    params: TrialParameters,
    bindings: RobotariumBindings,
    *,
    robotarium: Any = None,
    controllers: TrialControllers | None = None,
) -> TrialRecord:
    """Run one maze trial (the module docstring lists what happens each step).

    Args:
        params: the trial parameters.
        bindings: the rps (or rps_shim) modules.
        robotarium: an already constructed Robotarium with ``params.number_of_robots`` robots
            at ``initial_conditions(env)`` (main.py builds it itself, like an rps example);
            None: built here with :func:`make_robotarium`.
        controllers: from :func:`build_controllers` (None: built here).

    Returns:
        The TrialRecord; ``record.metadata["robotarium"]`` is the Robotarium object's error
        counts. The Robotarium itself is left after its last ``get_poses()`` so the caller can
        call ``report(r)`` (``r.debug()``).
    """
    from stl_cbf.tube import ExpertTube

    wall_start = time.perf_counter()
    c = controllers if controllers is not None else build_controllers(params, bindings)
    env = c.env
    n_robots = params.number_of_robots
    r = robotarium
    if r is None:
        r = make_robotarium(bindings, params, initial_conditions(env, c.planner))
    dt = float(getattr(r, "TIME_STEP", getattr(r, "time_step", TIME_STEP)))
    n_steps = math.floor(params.duration / dt + 1e-9)
    rec = TrialRecord.empty(n_steps, n_robots)
    queries = query_steps(n_steps, dt, params.expert_period)
    artist = _make_artist(r, env) if params.show_figure else None
    perf = time.perf_counter
    ids = np.arange(n_robots)
    dxu = np.zeros((2, n_robots))
    static_xy = [(float(o[0]), float(o[1])) for o in env.static_centers]
    Q = np.diag([1.0, 1.0, 0.0])  # Section V: Q = diag(1, 1, 0)
    ego_filter, tracker, planner, obstacles = c.ego_filter, c.tracker, c.planner, c.obstacles
    lipschitz = float(planner.spec.lipschitz_bound(Q).constant)  # L_psi = 1 (Section V)
    window = None  # samples of each expert signal the tube is built on (tube_window)
    final_basing = params.basing != "never"

    tube = None
    t_reset = 0.0
    plan, t_plan = None, 0.0  # the last moving expert signal and its reset time (keep_course)
    blocked_at = -math.inf  # [s] the last query whose expert held for want of a path
    basing = False
    goal_reached_time: list[float] = []
    counts = {
        "queries": 0,
        "infeasible_queries": 0,
        "negative_rho": 0,
        "kept_tube": 0,
        "hold_queries": 0,
        "turn_first": 0,
        "sampled_data": 0,
        "sampled_data_infeasible": 0,
        "keep_course": 0,
    }
    goal_reached = False
    k = 0
    goal_x = goal_y = math.nan  # centre c of the current goal of P (from the last query)
    for k in range(n_steps):
        x = r.get_poses()
        start = perf()
        t = k * dt
        rows = x.tolist()  # plain floats: cheaper than numpy for 3-vectors
        ego = [rows[0][0], rows[1][0], rows[2][0]]
        moving_x, moving_y = rows[0][1:], rows[1][1:]
        p_now = math.hypot(ego[0] - goal_x, ego[1] - goal_y)  # P(x) [m] (NaN before a query)

        # -- goal check and basing signal B(t) (the goal set switches G -> H when B turns true)
        at_goal = p_now <= params.goal_tolerance
        switch = False
        if at_goal:
            if basing or not final_basing:
                goal_reached = True
                goal_reached_time.append(t)
                if params.stop_at_final_goal:
                    break
            elif params.basing == "on_goal":
                goal_reached_time.append(t)
                basing = switch = True
        if params.basing == "at_time" and not basing and t >= params.basing_time:
            basing = switch = True

        # -- expert re-query every 0.25 s (and at once when B switches): signal time and x0 reset
        if queries[k] or switch:
            counts["queries"] += 1
            result = planner.query(x[:, 0], x[:2, 1:].T, basing)
            goal_x, goal_y = (float(v) for v in result.path_distance.center)
            p_now = math.hypot(ego[0] - goal_x, ego[1] - goal_y)
            values, rho = result.values, float(result.rho)
            if params.keep_course and plan is not None and result.feasible and rho > 0.0:
                kept = keep_course(result, plan, t - t_plan, params.expert_speed)
                if (
                    kept is not None
                    and kept[1] >= params.keep_course_ratio * rho
                    and reverses(values, kept[0])
                ):
                    values, rho, kept_signal = kept
                    result = dataclasses.replace(
                        result, values=values, rho=rho, signal=kept_signal, kind="keep-course"
                    )
                    counts["keep_course"] += 1
            if params.turn_first and result.feasible and 0.0 < rho < params.turn_rho:
                threshold = params.turn_threshold
                if params.sampled_data:
                    threshold = min(
                        threshold, heading_tolerance(rho, params.alpha, dt, params.expert_speed)
                    )
                values, rho, delayed = turn_first(
                    result,
                    ego[2],
                    params.omega_max,
                    threshold,
                    heading_gain=params.heading_gain if params.sampled_data else None,
                )
                counts["turn_first"] += delayed
            rec.query[k] = True
            rec.rho[k] = rho
            if not result.feasible:
                counts["infeasible_queries"] += 1
            if params.obstacles_yield:  # obstacles' step 1b, released YIELD_RELEASE later
                if not result.feasible:
                    obstacles.ego_blocked(ego_path(env, ego, basing))
                    blocked_at = t
                elif t - blocked_at >= YIELD_RELEASE:
                    obstacles.ego_blocked(None)
            if rho >= 0.0:  # a tube (rho = 0: the expert holds, the ego stays put with h = 0)
                if rho == 0.0:
                    counts["hold_queries"] += 1
                if window is None:
                    window = math.ceil(params.tube_window / result.dt - 1e-9) + 1
                tube = ExpertTube(values[:window], result.dt, rho=rho, lipschitz=lipschitz, Q=Q)
                t_reset = t
                plan, t_plan = (values, t) if continuable(values, rho, result.kind) else (None, t)
                if artist is not None:
                    artist.update(expert=values)
            else:  # rho < 0: the ego is already too close to an obstacle (OA(x0) < 0)
                counts["negative_rho"] += 1
                if tube is not None:
                    tau = t - t_reset
                    if tau <= tube.horizon and tube.value(ego, tau) >= 0.0:
                        counts["kept_tube"] += 1
                    else:
                        tube = None

        # -- ego: Lyapunov tracking input, CBF filter (Eq. (eq:example_controller)), projection
        if tube is not None:
            tau = t - t_reset
            s, s_dot = tube.reference(tau)
            v_nom, w_nom = tracker.command(ego, s, s_dot)
            h, dh_dx, dh_dt = tube.evaluate_floats(ego, tau)
            res = ego_filter.filter(ego, (v_nom, w_nom), h, dh_dx, dh_dt)
            v_cmd, w_cmd = float(res.u[0]), float(res.u[1])
            if params.sampled_data:
                s_next = tube.reference(tau + dt)[0]
                v_cmd, w_cmd, fixed = sampled_data_step(
                    ego, s_next, h, tube.rho, v_cmd, w_cmd, params.alpha, dt, params.v_max
                )
                if fixed:
                    counts["sampled_data"] += 1
                    if fixed > 1:
                        counts["sampled_data_infeasible"] += 1
            dxu[0, 0] = v_cmd
            dxu[1, 0] = w_cmd
            rec.u_nominal[k, 0] = v_nom
            rec.u_nominal[k, 1] = w_nom
            rec.h[k] = h
            rec.filter_status[k] = int(res.status)
            rec.rho_active[k] = tube.rho
            rec.signal_time[k] = tau
            rec.reference[k] = s
        else:  # no valid tube: hold position until a query succeeds
            dxu[:, 0] = 0.0
            rec.u_nominal[k] = 0.0
            rec.filter_status[k] = HELD

        # -- moving obstacles: their own controller, certificate and rule 4 stop logic
        dxu[:, 1:] = obstacles.commands(x)

        r.set_velocities(ids, dxu)
        rec.poses[k] = x
        rec.commands[k] = dxu
        rec.basing[k] = basing
        rec.oa[k] = oa_point(ego[0], ego[1], static_xy, moving_x, moving_y)
        rec.path_distance[k] = p_now
        rec.compute_time[k] = perf() - start
        if artist is not None and k % params.draw_every == 0:
            artist.update(
                poses=x,
                reference=rec.reference[k],
                rho=rec.rho_active[k],
                path=rec.poses[: k + 1, :2, 0],
                basing=basing,
            )
        r.step()
    else:
        k = n_steps
    rec.truncate(k)
    rec.t[:] = np.arange(k) * dt
    rec.metadata = {
        "params": params.to_dict(),
        "env_seed": int(params.env_seed),
        "environment": _environment_dict(env),
        "goal_reached": goal_reached,
        "goal_time": goal_reached_time[-1] if goal_reached else None,
        "goal_times": goal_reached_time,
        "basing_time": _first_true_time(rec),
        "steps": len(rec),
        "time_step": dt,
        "counts": counts,
        "robotarium": robotarium_error_counts(r),
        "iterations": int(getattr(r, "_iteration", -1)),
        "rps": bindings.flavour,
        "wall_time": time.perf_counter() - wall_start,
    }
    return rec


#: turn_first aims at the first expert sample at least this far (or rho, if smaller) from x0 [m].
TURN_LOOKAHEAD = 0.05
#: ... or at its farthest sample if it never gets that far, unless that is closer than this [m].
TURN_MIN_MOVE = 1e-3


def turn_first(
    query: Any,
    theta: float,
    omega_max: float,
    threshold: float,
    *,
    heading_gain: float | None = None,
) -> tuple[np.ndarray, float, bool]:
    """Delay the expert until the unicycle has turned to its direction (a choice of ours).

    The expert is a single integrator: it leaves x0 at full speed in its path's direction at
    once, and a unicycle heading elsewhere cannot follow -- with a thin tube (rho of a few cm,
    e.g. next to a halted obstacle) h turns negative within 0.1 s. If the heading error
    delta = |wrap(psi - theta)| exceeds ``threshold`` -- psi the direction from x0 to the first
    expert sample min(``TURN_LOOKAHEAD`` = 5 cm, rho) away (or to its farthest sample, for an
    expert that stops sooner; samples closer than rho to x0 cannot leave a waiting ego's tube,
    while a 5 cm chord in a thinner tube can average a first leg across the heading with the
    next one: the 1000-trial stress campaign had h < 0 in 4 trials that way, none since) -- the
    expert signal is re-timed: it holds x0
    (heading psi) for n = ceil(delta / omega_max / dt) samples, then follows the
    same samples (the last n dropped, so it stays 10 s long). While it holds, the tracker turns
    the ego in place (tracking.py) and h = rho^2 does not decrease. The re-timed signal is a
    valid expert (same path, speed <= the expert's), and its own rho(s, 0) is computed with the
    same formula psi and exogenous data; it is used if that rho is > 0. A detour cut short can
    lose its progress (rho <= 0): then the ego turns in place on a held signal (x0 for the whole
    horizon, heading psi; rho = 0, so h = 0 while it turns) and the next query plans from the
    turned pose. If even that has rho < 0, the expert's own signal is kept.

    Args:
        query: an ``ExpertQuery`` (``values`` (T, 3), ``dt``, ``rho``, ``spec``, ``signal``).
        theta: the ego's heading at the query [rad].
        omega_max: the turn rate the ego can use [rad/s] (U's bound, pi/4).
        threshold: heading errors [rad] up to this are left to the tracker.
        heading_gain: the tracker's k_theta [1/s]; given, the hold lasts until its proportional
            turn omega = min(k_theta error, omega_max) is within ``threshold`` (:func:`turn_time`);
            None: delta / omega_max (a turn at the full rate).

    Returns:
        (values (T, 3), rho, delayed): the signal and robustness for the tube, and whether the
        signal was re-timed.
    """
    values = query.values
    # the direction that matters is the reference's until it is rho from x0 (closer, the ego
    # can still wait at x0 inside the tube): a 5 cm chord in a thinner tube can mix in the next
    # leg's direction (stress trials 354, 949: h < 0 after a 4 cm first leg at 100 deg)
    aim, gap = departure(values, min(TURN_LOOKAHEAD, max(float(query.rho), TURN_MIN_MOVE)))
    if aim is None:  # a short expert (it stops where its margin peaks): aim at its farthest sample
        aim = int(np.argmax(gap))
        if gap[aim] < TURN_MIN_MOVE:  # the expert holds: nothing to turn to
            return values, float(query.rho), False
    heading = math.atan2(values[aim, 1] - values[0, 1], values[aim, 0] - values[0, 0])
    delta = abs((heading - theta + math.pi) % (2.0 * math.pi) - math.pi)
    if delta <= threshold:
        return values, float(query.rho), False
    n = min(
        math.ceil(turn_time(delta, omega_max, threshold, heading_gain) / query.dt - 1e-9),
        values.shape[0] - 1,
    )
    hold = np.repeat(values[:1], n, axis=0)
    hold[:, 2] = heading
    retimed = np.concatenate([hold, values[: values.shape[0] - n]])
    from stl_cbf.signal import Signal

    signal = Signal(retimed, query.dt, exogenous=query.signal.exogenous)
    rho = float(query.spec.robustness(signal, 0))
    if rho > 0.0:
        return retimed, rho, True
    # the re-timed expert loses its progress (e.g. a detour cut short): turn in place instead,
    # x0 held for the whole horizon with heading psi (rho = min(0, OA(x0)) = 0, h = 0 while
    # the ego turns); the next query plans from the turned pose
    held = np.repeat(values[:1], values.shape[0], axis=0)
    held[:, 2] = heading
    rho = float(query.spec.robustness(Signal(held, query.dt, exogenous=query.signal.exogenous), 0))
    if rho >= 0.0:
        return held, rho, True
    return values, float(query.rho), False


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
    With L = 1 and Q = diag(1, 1, 0) (Eq. (eq:example_barrier_filter)) the exact next value is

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

    Args:
        rho: the tube radius rho(s, 0) [m].
        alpha: class-K gain [1/s].
        dt: hold time [s].
        speed: the expert's speed [m/s].
    """
    ratio = 0.5 * rho * math.sqrt(alpha / dt) / speed
    return math.asin(ratio) if ratio < 1.0 else math.pi


def turn_time(
    delta: float, omega_max: float, tolerance: float, heading_gain: float | None = None
) -> float:
    """Time [s] for the tracker to turn a heading error ``delta`` down to ``tolerance`` in place.

    The tracker turns at omega = k_theta error on a resting reference (tracking.py), limited to
    omega_max: at the full rate down to the error omega_max / k_theta, then exponentially at rate
    k_theta: t = (delta - e_s) / omega_max + ln(e_s / tolerance) / k_theta, e_s = min(delta,
    omega_max / k_theta) (the log term only while e_s > tolerance). Without a gain:
    delta / omega_max.

    Args:
        delta: heading error [rad] >= 0.
        omega_max: turn-rate bound [rad/s].
        tolerance: the error at which the turn counts as done [rad] > 0.
        heading_gain: k_theta [1/s], or None.
    """
    if heading_gain is None:
        return delta / omega_max
    knee = min(delta, omega_max / heading_gain)
    t = (delta - knee) / omega_max
    if knee > tolerance:
        t += math.log(knee / tolerance) / heading_gain
    return t


def ego_path(env: Any, ego: Any, basing: bool) -> tuple[int, ...]:
    """The ego's shortest path (flat cell indices) to its goal set through the static maze.

    The same BFS as P_⊙ (stl_cbf/maze/path_distance.py) with no moving obstacle blocked: the
    cells the moving obstacles must leave for the ego's expert to find a path again.

    Args:
        env: the MazeEnvironment.
        ego: (>= 2,) ego position [m].
        basing: B (True: the home set H, else G).
    """
    from stl_cbf.maze.path_distance import path_distances

    pd_g, pd_h = path_distances(
        np.array([float(ego[0]), float(ego[1])]),
        (env.goal_cells, env.home_cells),
        blocked_static=env.static_blocked,
    )
    pd = pd_h if basing else pd_g
    return tuple(pd.path) if pd.feasible else ()


def keep_course(
    query: Any, plan: np.ndarray, elapsed: float, speed: float
) -> tuple[np.ndarray, float, Any] | None:
    """The previous expert's path continued from the new x0, as a candidate expert signal.

    Near cell borders and next to obstacles the expert's best candidate can flip between
    consecutive queries (its own-centre variant against the direct one, or one of two equally
    short BFS routes), and the ego turns back and forth on the spot. This candidate keeps the
    course: the polyline from the new x0 (the ego's position, so the paper's reset x0 = x(t_r)
    holds) through the previous signal's positions from ``elapsed`` on, walked at the expert's
    ``speed`` (so it is a single-integrator signal with speed <= 0.2 m/s, like the expert's own
    candidates) and held at its end, heading as in the expert (``headings``). Its robustness is
    the same formula psi with the new query's exogenous data (x0, goals, frozen obstacles, B);
    the trial uses it only when the new expert leaves x0 in the opposite direction
    (:func:`reverses`) and its rho is at least ``keep_course_ratio`` = 0.5 times the new
    expert's (145 paper seeds: 140 -> 141 reach home, 11537 -> 10614 queries; using it whenever
    it is that good, or only when at least as good, was worse or no better). The previous
    signal is continued only if :func:`continuable` (not a detour, whose way back leads away
    from the goal).

    Args:
        query: the new ``ExpertQuery``.
        plan: (T, 3) the previous moving expert signal.
        elapsed: time since that signal's reset [s].
        speed: the expert's speed [m/s].

    Returns:
        (values (T, 3), rho, signal), or None when the old plan has no motion left.
    """
    from stl_cbf.maze.expert import headings
    from stl_cbf.signal import Signal

    dt = float(query.dt)
    k = min(int(elapsed / dt + 1e-9), plan.shape[0] - 1)
    points = np.vstack([query.x0[None, :2], plan[k:, :2]])
    seg = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    points = points[keep]
    if points.shape[0] < 2:
        return None
    arc = np.concatenate([[0.0], np.cumsum(seg[seg > 1e-12])])
    a = np.minimum(speed * dt * np.arange(plan.shape[0]), arc[-1])
    w = np.column_stack([np.interp(a, arc, points[:, 0]), np.interp(a, arc, points[:, 1])])
    values = np.column_stack([w, headings(w, float(query.x0[2]))])
    signal = Signal(values, dt, exogenous=query.signal.exogenous)
    return values, float(query.spec.robustness(signal, 0)), signal


def continuable(values: np.ndarray, rho: float, kind: str) -> bool:
    """Whether an expert signal may be continued by a later :func:`keep_course`.

    Only a signal that moves (rho > 0 and its end differs from x0) and heads for the goal: a
    detour (expert.py, ``kind`` "detour" or "detour-via-centre") goes out along the path and
    comes back to a tip a few cm from its x0; it is made for its first 0.25 s. Continued from a
    later x0, its way back leads the ego away from the goal for up to 5 s, and as each continued
    plan is the next query's plan the ego can circle for seconds (seed 97 of the paper campaign,
    t = 27 ... 35 s). 145 paper seeds reaching home, initialization on / off: 143 / 144 with
    detours continued, 144 / 145 without; paper_fig3 144 / 145 either way; the 1000-trial
    stress campaign (obstacles at 0.2 m/s) 999 -> 996 (outcomes there change chaotically with
    any change of the ego's path). Continuing a detour's outbound leg only: 142 / 145.

    Args:
        values: (T, >= 2) the signal the tube was built on [m].
        rho: its robustness rho(s, 0).
        kind: the expert's candidate kind (``ExpertQuery.kind``, or "keep-course").
    """
    if not (rho > 0.0) or kind.startswith("detour"):
        return False
    return bool(np.any(values[-1, :2] != values[0, :2]))


def departure(values: np.ndarray, lookahead: float = TURN_LOOKAHEAD) -> tuple[int | None, Any]:
    """Where an expert signal leaves x0 = ``values[0]``: its first sample ``lookahead`` away.

    The direction from x0 to that sample is the one the signal leaves in (not the first
    segment's heading: a first leg to the centre of x0's own cell can be a few mm long and point
    anywhere); used by :func:`turn_first` and :func:`reverses`.

    Args:
        values: (T, >= 2) signal samples [m].
        lookahead: [m].

    Returns:
        (index or None if no sample gets that far, gaps (T,) [m] of every sample from x0).
    """
    gap = np.hypot(values[:, 0] - values[0, 0], values[:, 1] - values[0, 1])
    far = np.flatnonzero(gap >= lookahead)
    return (int(far[0]) if far.size else None), gap


def reverses(new: np.ndarray, old: np.ndarray, lookahead: float = TURN_LOOKAHEAD) -> bool:
    """Whether two expert signals from the same x0 leave it in opposite directions (> 90 deg).

    The direction is that from x0 to the first sample ``lookahead`` away (:func:`departure`, as
    in ``turn_first``); a signal that never gets that far counts as not reversing.
    """
    dirs = []
    for values in (new, old):
        aim, _ = departure(values, lookahead)
        if aim is None:
            return False
        dirs.append(values[aim, :2] - values[0, :2])
    return float(dirs[0] @ dirs[1]) < 0.0


def oa_point(
    px: float,
    py: float,
    static_xy: list[tuple[float, float]],
    moving_x: list[float],
    moving_y: list[float],
) -> float:
    """OA(x, t) of Eq. (eq:obstacle_avoidance) at one point, in floats (the loop's fast path).

    Equal to ``stl_cbf.maze.obstacle_avoidance.obstacle_avoidance`` (tested); ~10x cheaper for a
    single point.

    Args:
        px, py: the point [m].
        static_xy: centres of the static obstacle cells [m].
        moving_x, moving_y: moving-obstacle positions [m].
    """
    best = math.inf
    for ox, oy in static_xy:
        d = max(abs(px - ox), abs(py - oy))
        if d < best:
            best = d
    best -= STATIC_MARGIN
    for ox, oy in zip(moving_x, moving_y, strict=True):
        d = math.hypot(px - ox, py - oy) - MOVING_MARGIN
        if d < best:
            best = d
    return best


def initial_conditions(env: Any, planner: Any = None) -> np.ndarray:
    """(3, 5) initial poses: the ego (column 0) and the 4 obstacles at their cell centres.

    The obstacles face +x. The ego faces +x too, or, given the expert ``planner``, the direction
    in which the expert's first signal from the start cell leaves it (so the ego does not begin by
    reversing). The Robotarium's initialization phase reaches these poses within 5 cm / 0.2 rad.
    """
    poses = np.array(env.initial_poses(), dtype=float)
    if planner is not None:
        first = planner.query(poses[:, 0], poses[:2, 1:].T, False)
        poses[2, 0] = float(first.values[0, 2])
    return poses


def _first_true_time(rec: TrialRecord) -> float | None:
    idx = np.flatnonzero(rec.basing)
    return float(rec.t[idx[0]]) if idx.size else None


def _environment_dict(env: Any) -> dict[str, Any]:
    def cells(name: str) -> list[list[int]]:
        return [[int(v) for v in c] for c in getattr(env, name, ())]

    return {
        "static_cells": cells("static_cells"),
        "obstacle_start_cells": cells("obstacle_start_cells"),
        "ego_start_cell": [int(v) for v in env.ego_start_cell],
        "goal_cells": cells("goal_cells"),
        "home_cells": cells("home_cells"),
    }
