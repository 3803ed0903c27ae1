"""PatrolParameters: every number of a patrol trial, validated when built.

Units: metres, seconds, radians. The arena is the Robotarium's, x in [-1.6, 1.6], y in [-1, 1]
(rps 2.1.0 ``ARobotarium.BOUNDARIES``); one control step is its ``TIME_STEP`` = 0.033 s.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from stl_cbf.errors import ScenarioError

ARENA = (-1.6, 1.6, -1.0, 1.0)  # [m] x_min, x_max, y_min, y_max (rps BOUNDARIES)
TIME_STEP = 0.033  # [s] rps ARobotarium.TIME_STEP
MAX_ROBOTS = 10
MAX_HORIZON = 600.0  # [s] longest spec horizon (and window end) of a trial
COORDINATIONS = ("spacetime", "delays", "grid")  # PatrolParameters.coordination


@dataclasses.dataclass(frozen=True)
class PatrolParameters:
    """The parameters of one patrol trial (generator, planner, controller, Robotarium).

    Attributes:
        instance_seed: Seed of the random instance (starts, regions, discs); >= 0.
        n_robots: Controlled robots N, in [1, 10].
        window_a: [a, b] s: visit A_i at some time in it.
        window_b: [c, d] s: then visit B_i at some time in it; d is the spec's horizon.
        n_discs: Keep-out discs of a generated instance.
        disc_radius: [min, max] radius of a generated disc [m].
        start_spacing: Starts of a generated instance keep this distance [m] (rps 2.1.0 spaces
            its own random initial conditions 0.5 m apart; its initialization phase can stall
            for starts 0.3-0.4 m apart).
        max_leg: Longest straight distance start -> A_i and A_i -> B_i of a generated
            instance [m].
        region_radius: Radius of the regions A_i, B_i [m].
        arena_margin: The spec's ``arena`` box is the arena shrunk by this [m].
        clearance: The planner keeps its paths this far from discs and from the ``arena`` box,
            and aims at the region centres, so a demonstration's rho is about
            min(clearance, region_radius) [m].
        grid: Cell size of the planner's grid [m].
        plan_speed: Speed of a demonstration along its path [m/s] (U allows 0.2).
        turn_rate: The demonstration waits |heading change| / turn_rate at every corner [rad/s].
        separation: Demonstrations of two robots keep their centres this far apart at every
            sample [m]. Below ``robot_distance`` demonstrations may come closer than the
            inter-robot barrier lets robots go (the tubes then give way to the barriers: a
            stress setting the barrier tests use, accepted on purpose).
        robot_distance: The inter-robot barrier keeps centres this far apart [m] (rps counts a
            collision at 0.135 m between points 0.025 m ahead of the centres: >= 0.185 m
            between centres is safe).
        max_delay: Longest start or dwell delay the planner tries [s].
        coordination: How the planner keeps demonstrations ``separation`` apart:
            ``"spacetime"`` (prioritized planning, each robot's path timed sample by sample
            against the robots planned before it, ``stl_cbf.patrol.spacetime``), ``"grid"``
            (prioritized planning of walks on the space-time grid, which side-step, wait and
            park off the others' paths, ``stl_cbf.patrol.gridtime``) or ``"delays"`` (a start
            delay and a dwell at A_i only, ``stl_cbf.patrol.planner.plan_robot``).
        strict_separation: The generator keeps only draws whose demonstrations keep
            ``separation`` (False: every robot has a demonstration with rho > 0; at run time the
            barriers and re-planning keep the robots apart). The controller's own plan always
            falls back to the demonstration that comes closest.
        plan_requested_starts: The controller's plan at step 0 is the plan at the instance's
            requested starts (the one the generator checked), each demonstration led in from
            the pose the Robotarium's initialization left (``planner.plan_from_requested``,
            ``planner.lead_in``; the plan at those poses instead if the led-in one is not
            ``separation`` apart and that one keeps its closest pair farther apart). False:
            the plan at those poses.
        tube_alpha: Class-K gain of the tube CBF (the paper: 2).
        robot_alpha: Class-K gain of each robot's half of a pairwise barrier.
        tube_shrink: The filter uses a tube of radius tube_shrink * rho (in (0, 1]); the
            verdicts use the full rho. Margin for the held 0.033 s step.
        tracking_gain: Lyapunov decay rate of the tracker [1/s] (the paper: 2).
        heading_gain: Turn rate per radian of heading error [1/s].
        omega_max: |omega| bound of the input box [rad/s] (and the wheel limit).
        replan: Re-plan a robot's demonstration when its filter cannot keep every row.
        replan_period: At most one re-plan per robot in this time [s].
        replan_grid: Re-plan first on the space-time grid (``gridtime.GridReplanner.replan``: walks
            that side-step, wait and park, against the others' remaining demonstrations and
            current positions), then as without it (the straight-path re-planner of
            ``coordination``, then start delays). Needs ``replan``.
        show_figure: Draw the arena figure (patrol.py).
        sim_in_real_time: Robotarium ``sim_in_real_time``.
        skip_initialization: Robotarium ``skip_initialization`` (debugging, campaigns).
    """

    instance_seed: int = 0
    n_robots: int = 4
    window_a: tuple[float, float] = (0.0, 20.0)
    window_b: tuple[float, float] = (20.0, 40.0)
    n_discs: int = 3
    disc_radius: tuple[float, float] = (0.12, 0.2)
    start_spacing: float = 0.5
    max_leg: float = 1.5
    region_radius: float = 0.12
    arena_margin: float = 0.12
    clearance: float = 0.12
    grid: float = 0.04
    plan_speed: float = 0.15
    turn_rate: float = 1.0
    separation: float = 0.3
    robot_distance: float = 0.2
    max_delay: float = 10.0
    coordination: str = "spacetime"
    strict_separation: bool = True
    plan_requested_starts: bool = False
    tube_alpha: float = 2.0
    robot_alpha: float = 1.0
    tube_shrink: float = 0.85
    tracking_gain: float = 2.0
    heading_gain: float = 4.0
    omega_max: float = 2.0
    replan: bool = True
    replan_period: float = 1.0
    replan_grid: bool = False
    show_figure: bool = False
    sim_in_real_time: bool = False
    skip_initialization: bool = False

    def __post_init__(self) -> None:
        def bad(name: str, want: str) -> ScenarioError:
            return ScenarioError(
                f"PatrolParameters {name} = {getattr(self, name)!r}: must be {want}"
            )

        for name in ("instance_seed", "n_robots", "n_discs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                want = (
                    "an integer >= 0" if name != "n_robots" else f"an integer in [1, {MAX_ROBOTS}]"
                )
                raise bad(name, want)
        if not 1 <= self.n_robots <= MAX_ROBOTS:
            raise bad("n_robots", f"in [1, {MAX_ROBOTS}] (the arena holds about 10)")
        for name in ("window_a", "window_b", "disc_radius"):
            pair = getattr(self, name)
            if not (
                isinstance(pair, tuple | list)
                and len(pair) == 2
                and all(_real(v) and v >= 0 for v in pair)
                and pair[0] <= pair[1]
            ):
                raise bad(name, "a pair [low, high] of finite numbers with 0 <= low <= high")
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))
        if self.window_b[1] > MAX_HORIZON:
            raise bad("window_b", f"within {MAX_HORIZON:g} s")
        if self.window_a[1] > self.window_b[1]:  # duration = window_b's end: A's window too
            raise bad(
                "window_b",
                f"ending no earlier than window_a = {list(self.window_a)} (the robots visit "
                "A_i, then B_i; window_b's end is the trial's duration)",
            )
        positive = (
            "start_spacing", "max_leg", "region_radius", "arena_margin", "clearance", "grid",
            "plan_speed", "turn_rate",
            "separation", "robot_distance", "tube_alpha", "robot_alpha", "tube_shrink",
            "tracking_gain", "heading_gain", "omega_max", "replan_period",
        )  # fmt: skip
        for name in positive:
            if not (_real(getattr(self, name)) and getattr(self, name) > 0):
                raise bad(name, "a finite number > 0")
        if not _real(self.max_delay) or self.max_delay < 0:
            raise bad("max_delay", "a finite number >= 0")
        if self.coordination not in COORDINATIONS:
            raise bad("coordination", f"one of {', '.join(map(repr, COORDINATIONS))}")
        if self.tube_shrink > 1:
            raise bad("tube_shrink", "in (0, 1]")
        if self.plan_speed > 0.2:
            raise bad("plan_speed", "<= 0.2 m/s (the Robotarium's MAX_LINEAR_VELOCITY)")
        if self.grid > 0.2:
            raise bad("grid", "<= 0.2 m")
        flags = ("replan", "replan_grid", "strict_separation", "plan_requested_starts")
        for name in (*flags, "show_figure", "sim_in_real_time", "skip_initialization"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, "true or false")
        if self.replan_grid and not self.replan:
            raise ScenarioError(
                "PatrolParameters replan_grid = True re-plans on the space-time grid, but "
                "replan = False never re-plans: it needs replan = true (or set replan_grid = "
                "false)"
            )

    @property
    def duration(self) -> float:
        """[s] the spec's horizon d: the experiment's length."""
        return self.window_b[1]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of every field (pairs as lists)."""
        out = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def _real(value: Any) -> bool:
    """A finite int or float (not bool); an int too large for a float is not one."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # math.isfinite converts an int to float: 10**400 overflows
        return False
