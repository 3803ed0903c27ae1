"""TrialParameters: every number and switch of one maze trial, with the paper's values marked.

Two kinds of fields:

* the paper's numbers (Section V): re-query period 0.25 s, 10 s horizon, alpha(h) = 2 h, the
  tracker's dV/dt = -2 V, U = [-0.2, 0.2] x [-pi/4, pi/4] (``stl_cbf.maze.robot``), the filter's
  ``project`` mode, and the scenario's choices where the paper is silent (obstacle speed, goal
  tolerance, basing schedule);
* the switches of our additions, listed in :data:`ADDITIONS`: on by default (the ``paper_fig3``
  config) except those of :data:`OFF_BY_DEFAULT`: the three of :data:`GUARANTEE`
  (docs/guarantee.md; on in the ``guarantee`` config) and ``robust_margin``,
  ``latency_predictor``, ``reachable_hold``, ``clearance_tubes``, ``slow_creep`` and
  ``turning_hold`` (for the hardware-like mode, docs/hardware_like.md: they need bounds and an
  actuation model); all off is the
  paper's method as it states it
  (:meth:`TrialParameters.paper_literal`, the ``paper_literal`` config). Each switch names the
  function that implements it, whose docstring says what it does, why, and its derivation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.latency import check_parameters as check_hold_compensation
from stl_cbf.maze.robot import MAX_LINEAR_VELOCITY, OMEGA_MAX, V_MAX

BASING_SCHEDULES = ("never", "at_time", "on_goal")
FILTER_BACKENDS = ("closed_form", "cvxopt", "cvxpy")
FILTER_MODES = ("project", "qp")
#: [s] The longest experiment the Robotarium runs, "each experiment may take up to 15 minutes
#: (900 seconds)" (Robotarium user guide, §2.7.10): the upper limit of every duration a user
#: gives (main.py --duration, a campaign's [trial] duration and basing_time, bundle/verify).
MAX_DURATION = 900.0

#: Our additions to the paper's method: switch name -> where it is implemented. Off, the trial
#: is the paper's pipeline: expert -> tube -> tracker -> CBF filter (``project``) -> box U, and
#: obstacles that obey rule 4 only.
ADDITIONS: dict[str, str] = {
    "sampled_data": "stl_cbf.maze.sampled_data.sampled_data_step",
    "turn_first": "stl_cbf.maze.shaping.turn_first",
    "keep_course": "stl_cbf.maze.shaping.keep_course",
    "wheel_limit": "stl_cbf.maze.robot.ego_input_set",
    "obstacles_yield": "stl_cbf.maze.moving_obstacles.MovingObstacles.yield_velocities",
    "obstacle_replan": "stl_cbf.maze.moving_obstacles.MovingObstacles.nominal_velocities",
    "obstacle_retreat": "stl_cbf.maze.moving_obstacles.MovingObstacles.retreat_velocity",
    "obstacle_turn_away": "stl_cbf.maze.moving_obstacles.turn_away",
    "obstacle_give_way": "stl_cbf.maze.moving_obstacles.give_way",
    "obstacle_no_approach": "stl_cbf.maze.moving_obstacles.no_approach",
    "obstacle_wheel_scale": "stl_cbf.maze.moving_obstacles.wheel_scale",
    "held_step": "stl_cbf.maze.guarantee.held_step_command",
    "trackable_switch": "stl_cbf.maze.guarantee.TrackableSwitch",
    "obstacles_keep_clear": "stl_cbf.maze.moving_obstacles.keep_clear",
    "robust_margin": "stl_cbf.maze.robust_margin.robust_sampled_data_step",  # off by default
    "latency_predictor": "stl_cbf.maze.latency.LatencyPredictor",  # off by default
    "reachable_hold": "stl_cbf.maze.reachable_hold.hold_reference",  # off by default
    "clearance_tubes": "stl_cbf.maze.controller.MazeController._reachable_hold",  # off by default
    "slow_creep": "stl_cbf.maze.reachable_hold.hold_reference",  # off by default
    "turning_hold": "stl_cbf.maze.reachable_hold.hold_reference",  # off by default
}
#: The guarantee stage (docs/guarantee.md): off by default (the maze's default results stay
#: those of the stage before it), on in experiments/configs/guarantee.toml.
GUARANTEE = ("held_step", "trackable_switch", "obstacles_keep_clear")

#: The compensations of the hardware-like mode (docs/hardware_like.md; they need bounds and an
#: actuation model).
HARDWARE_COMPENSATION = (
    "robust_margin",
    "latency_predictor",
    "reachable_hold",
    "clearance_tubes",
    "slow_creep",
    "turning_hold",
)

#: The additions that are off by default: "ours" (paper_fig3) runs without them.
OFF_BY_DEFAULT = frozenset(GUARANTEE + HARDWARE_COMPENSATION)


@dataclass(frozen=True)
class TrialParameters:
    """All numbers of one maze trial; defaults: the paper's values, and every addition on.

    The paper's numbers (Section V):

    Attributes:
        env_seed: seed of the environment E(seed) and of every random choice of the trial.
        duration: time limit [s] of the experiment (after the initialization phase).
        expert_period: expert re-query period [s] (paper: 0.25).
        horizon: expert horizon [s] (paper: 10; psi's windows are [0, 10]).
        expert_speed: the single-integrator expert's speed [m/s] (<= 0.2).
        alpha: class-K gain, alpha(h) = alpha * h (paper: 2).
        lyapunov_gain: decay rate of the tracking Lyapunov function, dV/dt = -gain V (paper: 2).
        heading_gain: turn rate per radian of heading error of the tracker [1/s] (tracking.py;
            the paper's V = ||x - s|| leaves the unicycle's turn open).
        filter_backend: "closed_form", "cvxopt" or "cvxpy" (the server has no cvxpy).
        filter_mode: "project" (paper: unbounded QP, then projection onto U) or "qp".
        v_max: linear speed bound of U [m/s] (paper: 0.2).
        omega_max: angular speed bound of U [rad/s] (paper: pi/4).
        basing: basing-signal schedule, "never", "at_time" or "on_goal" (paper: a basing signal
            exists or not; it does not say when).
        basing_time: time [s] at which B turns true for ``basing="at_time"``.
        goal_tolerance: the ego has reached a goal within this distance [m] of its centre
            (paper: path distances converge below 0.2, half a cell side).
        stop_at_final_goal: end the run when the final goal is reached (else run to ``duration``).
        tube_window: the tube is built on the first ``tube_window`` seconds of each expert
            signal [s] (>= 2 re-query periods): h is identical there, and a tube kept after a
            query with rho < 0 expires at the window's end.
        obstacle_speed: linear speed limit of the moving obstacles [m/s] (the paper does not give
            it; it calls them "faster-moving", i.e. able to outrun the ego's reaction if rule 4
            did not stop them).
        number_of_robots: N = 5 (ego + 4 moving obstacles, Section V).
        show_figure: Robotarium ``show_figure`` (draws the maze, tube and path on the arena).
        sim_in_real_time: Robotarium ``sim_in_real_time``.
        skip_initialization: rps 2.1.0 ``skip_initialization`` (the testbed always initializes).
        draw_every: redraw the maze overlay every this many steps (show_figure only).

    Our additions (:data:`ADDITIONS`; each is off in :meth:`paper_literal`):

    Attributes:
        sampled_data: correct the filtered speed so that the held 0.033 s step keeps
            h(x_{k+1}) >= (1 - alpha dt) h(x_k) (sampled_data.py).
        turn_first: re-time a thin tube's expert so the ego turns in place first (shaping.py).
        turn_threshold: heading error [rad] above which ``turn_first`` delays the expert.
        turn_rho: ``turn_first`` applies only to tubes thinner than this [m] (a thick tube
            absorbs the unicycle's turn).
        keep_course: when a new expert leaves x0 opposite to the previous plan, continue the
            previous path instead if it is good enough (shaping.py).
        keep_course_ratio: the continued path is used if its rho(s, 0) >= this times the new
            expert's rho.
        wheel_limit: intersect U with the rps wheel-speed cap (robot.py), so the ego never
            commands what rps would clip.
        obstacles_yield: while the ego's expert holds for want of a path, obstacles on its
            static shortest path drive off it.
        obstacle_replan: an obstacle stuck for 3 s re-plans to a target away from other robots.
        obstacle_retreat: a halted obstacle that re-plans may move, never towards the ego.
        obstacle_turn_away: an obstacle facing the ego inside 0.25 m turns away in place.
        obstacle_give_way: an obstacle inside 0.19 m of the ego backs away at 0.05 m/s.
        obstacle_no_approach: after rps's certificate, no obstacle drives forward towards the
            ego inside 0.21 m (nor towards an obstacle so stopped inside 0.25 m).
        obstacle_wheel_scale: the obstacles' commands share one scale factor that keeps every
            wheel under the cap (no actuator event).
        robust_margin: (off by default) the sampled-data step on a ball shrunk by the
            disturbance of one hold, from the bounds below (robust_margin.py).
        latency_predictor: (off by default) filter for the pose at which the command will act,
            predicted from the command history by the actuation model below (latency.py).
        pose_error_bound: bound on the position measurement error [m] (robust_margin).
        heading_error_bound: bound on the heading measurement error [rad] (robust_margin).
        actuation_latency: whole steps between sending a command and its acting.
        actuation_time_constant: first-order lag of the applied speeds [s] (0: none).
        reachable_hold: (off by default) when the expert holds, the tube follows the actuation
            model's own trajectory: the coast-down of the current speed, then a creep that makes
            rho > 0 (reachable_hold.py); needs ``latency_predictor``.
        hold_radius: the rho the reachable hold creeps for [m] (reachable_hold).
        clearance_tubes: (off by default) tubes at least ``clearance_radius`` thick where the
            scene allows: a new expert tube thinner than the radius is replaced by the
            reachable hold when that is thicker (docs/hardware_like.md, "Tubes thicker than
            the noise"); needs ``reachable_hold``.
        clearance_planner: with ``clearance_tubes``, the expert also ranks its candidates with
            every obstacle inflated by ``clearance_radius`` (``ExpertPlanner(inflation=...)``),
            so its signals stay that much clearer of them.
        clearance_radius: the radius L (2 nu_bar + phi_bar D) of Eq. (H5) [m] (clearance_tubes).
        slow_creep: (off by default) the reachable hold's creep of N steps at v_c is sent as
            k N steps at v_c / k over psi's 10 s horizon: the same end point and rho, the ego
            k times slower along it, so each query spends 1/k of the progress that keeps
            rho at ``hold_radius`` (docs/hardware_like.md, "The slow creep"); needs
            ``reachable_hold``.
        turning_hold: (off by default) when no creep along the heading reaches
            ``hold_radius``, the reachable hold also tries a turn in place towards the goal
            centre before the creep (docs/hardware_like.md, Eq. (T1)); needs ``reachable_hold``.

    The guarantee stage (:data:`GUARANTEE`, docs/guarantee.md; off by default):

    Attributes:
        held_step: replace ``sampled_data`` by the exact held-step set of rps's step
            (``stl_cbf.held_step.HeldStepCBF``): the command nearest the filtered one with
            h(x_{k+1}) >= (1 - alpha dt) h(x_k), U with the wheel cap (docs/guarantee.md §1).
        trackable_switch: at each query install the first trackable candidate (new expert,
            re-timed expert, held tube at x0; §2.5), and at each step keep the state certified
            (else the proof's turn-then-track command; guarantee.py).
        obstacles_keep_clear: obstacles near the ego at a query move, until the next one, only
            inside the retreat cone of ``stl_cbf.obstacle_motion.keeps_clear`` (§3.3).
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
    obstacle_replan: bool = True
    obstacle_retreat: bool = True
    obstacle_turn_away: bool = True
    obstacle_give_way: bool = True
    obstacle_no_approach: bool = True
    obstacle_wheel_scale: bool = True
    held_step: bool = False
    trackable_switch: bool = False
    obstacles_keep_clear: bool = False
    robust_margin: bool = False
    latency_predictor: bool = False
    pose_error_bound: float = 0.0  # [m]
    heading_error_bound: float = 0.0  # [rad]
    actuation_latency: int = 0  # [steps]
    actuation_time_constant: float = 0.0  # [s]
    reachable_hold: bool = False
    hold_radius: float = 0.0  # [m]
    clearance_tubes: bool = False
    clearance_planner: bool = False
    clearance_radius: float = 0.0  # [m]
    slow_creep: bool = False
    turning_hold: bool = False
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
        for name in ("v_max", "expert_speed", "obstacle_speed"):
            if getattr(self, name) > MAX_LINEAR_VELOCITY + 1e-12:
                raise ScenarioError(
                    f"{name} = {getattr(self, name)} exceeds the Robotarium's "
                    f"{MAX_LINEAR_VELOCITY} m/s; use a value <= {MAX_LINEAR_VELOCITY}"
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
            *ADDITIONS,
            "clearance_planner",
            "stop_at_final_goal",
            "show_figure",
            "sim_in_real_time",
            "skip_initialization",
        )
        for name in flags:
            if not isinstance(getattr(self, name), bool):
                raise ScenarioError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if isinstance(self.draw_every, bool) or not isinstance(self.draw_every, int):
            raise ScenarioError(f"draw_every must be an int >= 1, got {self.draw_every!r}")
        if self.draw_every < 1:
            raise ScenarioError(f"draw_every must be >= 1, got {self.draw_every}")
        check_hold_compensation(self)  # robust_margin, latency_predictor (latency.py)
        compensating = [name for name in HARDWARE_COMPENSATION if getattr(self, name)]
        stage = [name for name in ("held_step", "trackable_switch") if getattr(self, name)]
        if compensating and stage:
            # the guarantee stage certifies rps's ideal held step from the measured pose; the
            # compensations act on a predicted pose through a lag model: not derived together
            raise ScenarioError(
                f"{' and '.join(compensating)} cannot be combined with {' and '.join(stage)}: "
                "the guarantee stage (docs/guarantee.md) assumes the ideal held step, the "
                "compensations (docs/hardware_like.md) a lagged one; switch one side off"
            )

    @classmethod
    def paper_literal(cls, **changes: Any) -> TrialParameters:
        """The paper's method as it states it: every switch of :data:`ADDITIONS` off."""
        return cls(**{**dict.fromkeys(ADDITIONS, False), **changes})

    def additions(self) -> dict[str, bool]:
        """Which of our additions are on: switch name -> bool."""
        return {name: getattr(self, name) for name in ADDITIONS}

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
