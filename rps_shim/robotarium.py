"""Mirror of ``rps.robotarium`` (rps 2.1.0): the ``Robotarium`` simulator, fast and headless.

``Robotarium(**kwargs)`` is keyword-only and takes rps 2.1.0's keyword arguments with rps's
defaults: ``number_of_robots`` (-1), ``show_figure`` (False), ``initial_conditions``
(``np.array([])``: random poses), ``use_distance_sensors`` (False), ``obstacles`` (None; M×2×2
segments, drawn and seen by the distance sensors, never collided with), ``sim_in_real_time``
(True), ``skip_initialization`` (False) and the drawing flags ``show_arena_boundaries``,
``show_robot_patches``, ``show_distance_endpoints``, ``show_obstacles`` (True) and
``show_distance_rays`` (False). rps's type checks and messages are
kept (raised as ``RpsAssertionError``, an ``AssertionError`` that is also a ``TypeError``/
``ValueError``).

Construction, as rps: robots are placed at random charger poses along the long walls, then (unless
``skip_initialization``) driven to the initial conditions with the hybrid pose controller through
the unicycle barrier certificate until every robot is within 5 cm / 0.2 rad (same printed
messages, same deadlock breaker, validation off meanwhile). ``step()``: validate the pre-step poses
and the raw commands → ``_iteration += 1`` → clip each wheel to ±12.5 rad/s → forward Euler with
dt = 0.033 s and the pre-step heading → wrap the heading with atan2 → distance sensors (if
enabled) → encoders → draw → pace to 0.033 s of wall time with ``time.sleep`` if
``sim_in_real_time``.

Error bookkeeping, as rps 2.1.0 stores it (read it after a run):

* ``r._errors``: dict with ``'robots_too_close'`` (pair-steps), ``'robots_outside_boundaries'``
  (steps) and ``'exceeded_actuator_limits'`` (steps); a key is present only once counted, so use
  ``r._errors.get(key, 0)``. Initialization steps are never counted.
* ``r._iteration``: steps taken, initialization steps included (``debug()``'s time base).

Shim differences (docs/rps_shim.md): unknown keyword arguments are ignored as in rps, with a
warning that names them; ``initial_conditions`` must be 3×N and ``obstacles`` (M, 2, 2) (rps
fails later or not at all); all randomness comes from the generator current at construction
(``rps_shim.seed`` / ``rps_shim.rng_scope``), captured for the robotarium's life; the headless
override (``rps_shim.set_headless`` / ``RPS_SHIM_HEADLESS``) forces ``sim_in_real_time=False`` and
either ``show_figure=False`` or (``keep_figures``) figure objects that are never rendered.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from rps_shim import hardware_like as _hardware_like_module
from rps_shim._config import is_headless, keeps_figures
from rps_shim._errors import require
from rps_shim._initialization import drive
from rps_shim._rng import RpsStreams, get_rng, using
from rps_shim.hardware_like import attach as _attach_hardware_like
from rps_shim.robotarium_abc import ARobotarium
from rps_shim.utilities.barrier_certificates import create_uni_barrier_certificate
from rps_shim.utilities.controllers import create_pose_controller_hybrid
from rps_shim.utilities.misc import (
    create_at_pose,  # noqa: F401  (rps surface)
    determine_font_size,
    generate_initial_poses,
    generate_random_poses,
)
from rps_shim.utilities.sensors import simulate_distance_sensors  # noqa: F401  (rps surface)

# rps's per-step IMU simulations, in its order (after the encoders)
_IMU_SIMULATIONS = (
    "simulate_accelerations",
    "simulate_gyros",
    "simulate_magnetometers",
    "simulate_orientations",
)
_SMALL = 8  # up to this many robots step() runs on Python floats (cheaper than numpy calls)

KWARGS = (
    "number_of_robots",
    "show_figure",
    "initial_conditions",
    "use_distance_sensors",
    "obstacles",
    "sim_in_real_time",
    "skip_initialization",
    "show_arena_boundaries",
    "show_robot_patches",
    "show_distance_endpoints",
    "show_distance_rays",
    "show_obstacles",
)


def _warn_unknown_keywords(kwargs: dict) -> None:
    """rps 2.1.0 (and the testbed) ignore keyword arguments they do not know; the shim runs such
    a script too, but warns, naming each one (and the accepted keyword it probably means)."""
    import difflib
    import warnings

    for name in sorted(set(kwargs) - set(KWARGS)):
        close = difflib.get_close_matches(name, KWARGS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        warnings.warn(
            f"Robotarium: unknown keyword argument {name!r}{hint} is ignored, as rps 2.1.0 "
            f"ignores it; accepted: {', '.join(KWARGS)}",
            stacklevel=3,
        )


class Robotarium(ARobotarium):
    """Robotarium simulator (rps 2.1.0 API); see the module docstring for the keyword arguments.

    Loop contract: ``x = r.get_poses()`` (3, N) → ``r.set_velocities(ids, dxu)`` (2, N) →
    ``r.step()``, alternating; ``r.debug()`` at the end prints rps's report.
    """

    def __init__(self, **kwargs):
        _warn_unknown_keywords(kwargs)
        # All of this robotarium's randomness comes from the generator current now (seed,
        # rng_scope), for its whole life: concurrent trials in threads never share a stream.
        self._rng = get_rng()
        self._rps_order = isinstance(self._rng, RpsStreams)  # draw as rps, in rps's order
        number_of_robots = kwargs.get("number_of_robots", -1)
        show_figure = kwargs.get("show_figure", False)
        initial_conditions = kwargs.get("initial_conditions", np.array([]))
        use_distance_sensors = kwargs.get("use_distance_sensors", False)
        obstacles = kwargs.get("obstacles")
        sim_in_real_time = kwargs.get("sim_in_real_time", True)
        skip_initialization = kwargs.get("skip_initialization", False)

        require(
            isinstance(number_of_robots, int),
            f"NumberOfRobots must be an integer. Received type {type(number_of_robots).__name__}.",
        )
        require(
            isinstance(show_figure, bool),
            f"ShowFigure must be a boolean. Received type {type(show_figure).__name__}.",
        )
        require(
            isinstance(sim_in_real_time, bool),
            f"SimInRealTime must be a boolean. Received type {type(sim_in_real_time).__name__}.",
        )
        require(
            isinstance(use_distance_sensors, bool),
            "UseDistanceSensors must be a boolean. Received type "
            f"{type(use_distance_sensors).__name__}.",
        )
        require(
            isinstance(initial_conditions, np.ndarray),
            "InitialConditions must be a numpy ndarray. Received type "
            f"{type(initial_conditions).__name__}.",
        )
        self._offscreen = False  # figure objects kept, canvas never rendered (headless)
        if is_headless():
            sim_in_real_time = False
            self._offscreen = show_figure and keeps_figures()
            show_figure = self._offscreen

        with using(self._rng):
            initial_poses = generate_initial_poses(
                number_of_robots,
                width=ARobotarium.BOUNDARIES[1]
                - ARobotarium.BOUNDARIES[0]
                - ARobotarium.ROBOT_DIAMETER,
                height=ARobotarium.BOUNDARIES[3]
                - ARobotarium.BOUNDARIES[2]
                - ARobotarium.ROBOT_DIAMETER,
            )
            if initial_conditions.size == 0:
                initial_conditions = generate_random_poses(
                    number_of_robots, spacing=0.5, width=2.75, height=1.75
                )
        if initial_conditions.shape != (3, number_of_robots):
            raise ValueError(
                f"initial_conditions must be a 3xN array with N = number_of_robots = "
                f"{number_of_robots}; got shape {initial_conditions.shape}"
            )
        initial_conditions = np.array(initial_conditions, dtype=float)

        super().__init__(
            number_of_robots=number_of_robots,
            show_figure=show_figure,
            initial_conditions=initial_poses,
            use_distance_sensors=use_distance_sensors,
            obstacles=obstacles,
            show_arena_boundaries=kwargs.get("show_arena_boundaries", True),
            show_robot_patches=kwargs.get("show_robot_patches", True),
            show_distance_endpoints=kwargs.get("show_distance_endpoints", True),
            show_distance_rays=kwargs.get("show_distance_rays", False),
            show_obstacles=kwargs.get("show_obstacles", True),
        )

        self._sim_in_real_time = sim_in_real_time
        self._previous_render_time = time.perf_counter()
        self._called_step_already = True
        self._checked_poses_already = False
        self._errors = {}
        self._iteration = 0
        # hardware-like mode (rps_shim/hardware_like.py; None unless turned on): pose noise,
        # latency, actuator lag, saturation, dead zone -- all its logic lives in that module
        self._hardware_like = _attach_hardware_like(self)

        if skip_initialization:
            self._poses = initial_conditions.copy()
            if self.show_figure:
                self._draw_robots()
        else:
            self.initialize(initial_conditions)
        self.initializing = False

    def initialize(self, initial_conditions: NDArray[np.floating]) -> None:
        """Drive every robot from its charger pose to ``initial_conditions`` (3, N).

        rps's routine (the one the Robotarium uses before every experiment): hybrid pose
        controller (ω limit π/3, 5 cm / 0.1 rad, ε = 3 cm) through
        ``create_uni_barrier_certificate()``
        until ``create_at_pose(0.05, 0.2)`` holds for all; a robot that has moved less than 0.1 m
        in 150 steps is sent to a random waypoint within ±0.25 m until it gets unstuck. The
        steps are ordinary ``step()`` calls (iterations count), without validation. rps's
        bookkeeping quirks are kept so the same situations unfold the same way: convergence is
        tested on the pose before the last step, and the stuck-robot scan skips the ids that
        ``np.isin(ids, done_flags)`` matches (0 and/or 1).
        """
        N = self.number_of_robots
        print(f"Initializing {N} robots to initial conditions...")
        init_label = None
        if self.show_figure:
            font_size = determine_font_size(self, 0.1)
            init_label = self._axes_handle.text(
                0,
                -0.5,
                "...INITIALIZING...",
                fontsize=font_size,
                color="b",
                fontweight="bold",
                horizontalalignment="center",
                verticalalignment="center",
                zorder=999,
            )

        # the hardware-like mode may keep a robot from converging: cap it there only
        cap = (
            None if self._hardware_like is None else _hardware_like_module.MAX_INITIALIZATION_STEPS
        )
        barrier = create_uni_barrier_certificate()
        controller = create_pose_controller_hybrid(
            angular_velocity_limit=np.pi / 3.0,
            position_epsilon=0.03,
            position_error=0.05,
            rotation_error=0.1,
        )
        # at_pose = create_at_pose(position_error=0.05, rotation_error=0.2), inlined in drive()
        with using(self._rng):  # the waypoints generate_random_poses draws inside drive()
            drive(self, initial_conditions, controller, barrier, self._rng, max_steps=cap)

        print("At initial conditions... Starting Experiment")
        if init_label is not None:
            init_label.remove()

    def get_poses(self) -> NDArray[np.floating]:
        """A copy of the (3, N) poses ``[x; y; θ]`` [m, m, rad]; once per ``step()``."""
        if self._checked_poses_already:
            require(False, "Can only call get_poses() once per call of step()!")
        self._called_step_already = False
        self._checked_poses_already = True
        if self._hardware_like is not None:
            return self._hardware_like.measure(self._poses)
        return self._poses.copy()

    def step(self) -> None:
        """Advance every robot one ``TIME_STEP`` with the staged (thresholded) velocities.

        rps's order: check the call order → ``_validate`` on the pre-step poses and the raw
        commands (not while initializing) → ``_iteration += 1`` → clip each wheel to
        ±``MAX_WHEEL_VELOCITY`` → forward Euler with the pre-step heading → wrap the heading →
        distance sensors (if enabled) → encoders → draw → real-time pacing. Fused here so that
        cos/sin of the heading and the wheel speeds are computed once per step.
        """
        if self._called_step_already:
            require(False, "Make sure you call get_poses before calling step()!")
        self._called_step_already = True
        self._checked_poses_already = False

        if self._hardware_like is not None:
            wheels = self._hardware_like.advance(self)
        elif self.number_of_robots <= _SMALL:
            wheels = self._advance_small()
        else:
            wheels = self._advance()
        if self._distance_sensors_enabled:
            self.simulate_distances()
        self._imu_ready = True
        if self._rps_order:
            self._simulate_in_rps_order()
        else:
            self._encoder_backlog.append(wheels)  # clipped wheel speeds; noise drawn in batches
            if len(self._encoder_backlog) >= self._ENCODER_BATCH:
                self._flush_encoders()

        if self.show_figure:
            self._draw_robots()
            if self._distance_sensors_enabled and not self.initializing:
                self._draw_distances()

        if self._sim_in_real_time:
            remaining = self.TIME_STEP - (time.perf_counter() - self._previous_render_time)
            if remaining > 0:
                time.sleep(remaining)
            self._previous_render_time = time.perf_counter()

    def _simulate_in_rps_order(self) -> None:
        """Encoders, accelerometer, gyro, magnetometer and orientation, every step and in that
        order, as rps does (with ``RpsStreams``: the same numbers drawn as in rps)."""
        self.simulate_encoder_readings()
        for simulate in _IMU_SIMULATIONS:
            getattr(self, simulate)()
            self._sensor_stamps[simulate] = self._iteration

    def _advance(self):
        """Validate, count, threshold and integrate one step, vectorised; returns the clipped
        wheel speeds (2, N) [rad/s]."""
        poses = self._poses
        theta = poses[2]
        c = np.cos(theta)
        s = np.sin(theta)
        wheels = self._uni_to_diff(self._velocities)  # raw command, (2, N) [rad/s]
        if not self.initializing:
            self._count_errors(c, s, wheels)
        self._iteration += 1

        limit = self.MAX_WHEEL_VELOCITY
        np.minimum(wheels, limit, out=wheels)
        np.maximum(wheels, -limit, out=wheels)
        v = self._diff_to_uni(wheels)
        self._velocities = v
        self._velocities_old = v.copy()

        travel = self.TIME_STEP * v[0]
        poses[0] += travel * c
        poses[1] += travel * s
        theta += self.TIME_STEP * v[1]
        np.arctan2(np.sin(theta), np.cos(theta), out=theta)
        return wheels

    def _advance_small(self):
        """``_advance`` on Python floats: cheaper than numpy calls for a handful of robots.

        Same arithmetic, same order: wheel speeds (2v ∓ Lω)/(2r) of the raw command, the three
        counts on the pre-step poses, clipping, (v, ω) = (r(φ_L + φ_R)/2, r(φ_R − φ_L)/L), Euler
        with the pre-step heading, atan2 wrap.
        """
        xs, ys, ts = self._poses.tolist()
        vs, ws = self._velocities.tolist()
        N = len(xs)
        r = self.WHEEL_RADIUS
        base = self.BASE_LENGTH
        k = 1 / (2 * r)
        left = [k * (2 * v - base * w) for v, w in zip(vs, ws, strict=True)]
        right = [k * (2 * v + base * w) for v, w in zip(vs, ws, strict=True)]
        cs = [math.cos(t) for t in ts]
        ss = [math.sin(t) for t in ts]
        limit = self.MAX_WHEEL_VELOCITY

        if not self.initializing and N:
            errors = self._errors
            x_min, x_max, y_min, y_max = self.BOUNDARIES.tolist()
            # element-wise comparisons, as rps: a NaN pose is never outside and hides no other
            # robot (min()/max() over a list with a NaN depend on where the NaN sits)
            outside = any(x < x_min or x > x_max for x in xs) or any(
                y < y_min or y > y_max for y in ys
            )
            if outside:
                errors["robots_outside_boundaries"] = errors.get("robots_outside_boundaries", 0) + 1
            offset = self.COLLISION_OFFSET
            diameter = self.COLLISION_DIAMETER
            cx = [x + offset * c for x, c in zip(xs, cs, strict=True)]
            cy = [y + offset * s for y, s in zip(ys, ss, strict=True)]
            close = 0
            for i in range(N - 1):
                xi, yi = cx[i], cy[i]
                for j in range(i + 1, N):
                    dx = xi - cx[j]
                    dy = yi - cy[j]
                    if math.sqrt(dx * dx + dy * dy) <= diameter:
                        close += 1
            if close:
                errors["robots_too_close"] = errors.get("robots_too_close", 0) + close
            if any(abs(w) > limit for w in left) or any(abs(w) > limit for w in right):
                errors["exceeded_actuator_limits"] = errors.get("exceeded_actuator_limits", 0) + 1
        self._iteration += 1

        left = [min(max(w, -limit), limit) for w in left]
        right = [min(max(w, -limit), limit) for w in right]
        half_r = r / 2
        r_over_l = r / base
        v_new = [half_r * (a + b) for a, b in zip(left, right, strict=True)]
        w_new = [r_over_l * (b - a) for a, b in zip(left, right, strict=True)]
        dt = self.TIME_STEP
        for i in range(N):
            travel = dt * v_new[i]
            xs[i] += travel * cs[i]
            ys[i] += travel * ss[i]
            t = ts[i] + dt * w_new[i]
            ts[i] = math.atan2(math.sin(t), math.cos(t))
        self._poses[0] = xs
        self._poses[1] = ys
        self._poses[2] = ts
        self._velocities = np.array((v_new, w_new))
        self._velocities_old = np.array((v_new, w_new))
        return np.array((left, right))

    def debug(self) -> None:
        """Print rps 2.1.0's end-of-experiment report (time, hard errors, actuator warnings)."""
        elapsed = self._iteration * self.TIME_STEP
        print(f"Your simulation took approximately {elapsed:.2f} real seconds to execute.\n")

        too_close = self._errors.get("robots_too_close", 0)
        out_of_bounds = self._errors.get("robots_outside_boundaries", 0)
        actuator = self._errors.get("exceeded_actuator_limits", 0)
        hard_errors = too_close + out_of_bounds

        if hard_errors == 0 and actuator == 0:
            print(
                "No errors or warnings in your simulation!  "
                "Your script will run on the Robotarium!\n"
            )
        elif hard_errors == 0:
            print("No hard errors detected, your script will run on the Robotarium!\n")
            print(
                f"WARNING: {actuator} out of {self._iteration} "
                f"(~{100 * actuator / max(self._iteration, 1):.0f}%) timesteps had velocity "
                f"command(s) exceed actuator limits.\n"
                f"         A large percentage of exceeded actuator commands will cause noticeable\n"
                f"         differences between this simulation and the physical Robotarium."
            )
        else:
            print("Errors detected, your script will NOT run on the Robotarium!\n")
            print("Errors:")
            if too_close:
                print(
                    f"\t Simulation had {too_close} time steps where robots were too close "
                    "(potential collision)."
                )
            if out_of_bounds:
                print(
                    f"\t Simulation had {out_of_bounds} time steps where robots were outside "
                    "boundaries."
                )
            print(
                "\nPlease fix the noted errors in your simulation; otherwise, your experiment "
                "will be rejected."
            )
