"""PatrolController: what one control step does for N robots (patrol.py's loop calls it).

At step k (time t = k * 0.033 s), with the poses x (3, N) read by ``get_poses()``:

1. At k = 0: one demonstration per robot from the poses (``planner.plan_all``, falling back to
   the demonstration that comes closest to ``separation`` when none keeps it; with
   ``plan_requested_starts`` the plan at the instance's requested starts, led in from the poses,
   ``planner.plan_from_requested``) and its tube
   h_i(x, t) = rho_i^2 - ||x - s_i(t)||^2_Q, Q = diag(1, 1, 0), L = 1 (``ExpertTube.from_spec``,
   Eq. (18)). Otherwise: h_i of the tube in force at x_k is logged (the verdict
   of the state after the previous step).
2. Each robot's nominal command tracks its s_i (``stl_cbf.LyapunovTracker``, the maze's law:
   d = ds/dt - lambda (p - s), v = heading . d, omega = k_theta wrap(atan2 d - theta), fading to
   the reference's heading when d is small, so a robot turns in place while its demonstration
   rests).
3. **One QP per robot** (``SafetyFilter``, mode ``"qp"``, backend ``"numpy"``): its tube
   (``TubeBarrier``, alpha = 2, radius ``tube_shrink`` * rho: a margin for the held step; a
   soft row of penalty 1e4, so that it gives way to the hard rows only), the four arena walls
   0.05 m inside the boundary (``HalfspaceBarrier``) and each other robot as a disc of radius
   ``robot_distance`` at its current position
   (``DiscBarrier``, alpha = ``robot_alpha``): robot i keeps 2 e_ij . p_i_dot >= -alpha h_ij, so
   the pair's sum gives h_ij_dot >= -2 alpha h_ij, the pairwise distance barrier shared in
   halves. U = [-0.19, 0.19] x [-omega_max, omega_max] & the wheel limit |v +- 0.055 omega| <= 0.196
   (``BoxInputSet & WheelSpeedLimit``, 2 % inside rps's limits so that rounding never crosses
   them): every command is one the Robotarium executes unchanged.
   Why per robot and not one joint QP: each problem has 2 variables and N rows, which the exact
   numpy backend solves (no cvxopt on the loop's path, the same answer everywhere); a joint QP has
   2N variables (the numpy backend's limit is 12: N <= 6) and couples robots the testbed runs
   side by side anyway.
4. **Re-planning**: if a robot's QP cannot keep every row (status ``RELAXED``, or ``SOFTENED``:
   the tube gave way) and ``replan`` is on, its demonstration is re-planned from its current
   pose, at most once per ``replan_period``: with ``replan_grid`` first on the space-time grid
   (``gridtime.GridReplanner``: a walk that side-steps, waits and parks, against the others'
   remaining demonstrations and current positions; its tables are stamped at k = 0); then
   (without it, or if that finds none) by the planner of ``coordination``: with
   ``"spacetime"`` or ``"grid"`` ``spacetime.replan_spacetime`` times a path around the other
   robots' current positions against their remaining demonstrations (``robot_distance`` +
   0.05 m apart), and if
   that finds none, or with ``"delays"``, ``planner.plan_robot`` tries start delays (else the
   closest); the executed samples are the past. The new tube is centred on the robot now
   (h = rho^2), and the command is filtered again against it. A failed re-plan keeps the old
   tube.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from stl_cbf import (
    BoxInputSet,
    DiscBarrier,
    ExpertTube,
    FilterStatus,
    HalfspaceBarrier,
    SafetyFilter,
    Signal,
    STLCBFError,
    TubeBarrier,
    Unicycle,
    WheelSpeedLimit,
)
from stl_cbf.patrol.gridtime import GridReplanner
from stl_cbf.patrol.instance import Disc, PatrolInstance
from stl_cbf.patrol.parameters import ARENA, TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import (
    Demonstration,
    closest_pair,
    plan_all,
    plan_from_requested,
    plan_robot,
)
from stl_cbf.patrol.record import PatrolRecord
from stl_cbf.patrol.spacetime import replan_spacetime
from stl_cbf.robotarium import robotarium_error_counts, robotarium_iterations
from stl_cbf.tracking import LyapunovTracker

Q = np.array([1.0, 1.0, 0.0])  # the tube weights the position only (the paper's Q)
TUBE_PENALTY = 1e4  # cost of the tube row's slack: it gives way only to a robot or a wall
WALL_MARGIN = 0.05  # [m] the wall rows keep the centres this far inside the arena
REPLAN_STATUSES = (FilterStatus.RELAXED, FilterStatus.SOFTENED)


class PatrolController:
    """The control law of the patrol experiment (module docstring).

    Args:
        instance: The instance (tasks, discs).
        params: Parameters (planner, filter, re-planning).
        attempt: Which draw of the instance seed this is (recorded).
    """

    def __init__(self, instance: PatrolInstance, params: PatrolParameters, attempt: int = 0):
        self.instance = instance
        self.params = params
        self.attempt = attempt
        self.specs = instance.specs()
        self.N = instance.n_robots
        self.dt = TIME_STEP
        self.n_steps = instance.horizon_samples
        box = BoxInputSet([-0.19, -params.omega_max], [0.19, params.omega_max])
        # 2 % below rps's 12.5 rad/s: a command on the limit's face must not round over it
        self.input_set = box & WheelSpeedLimit(max_wheel_speed=0.98 * 12.5)
        self.record = PatrolRecord.empty(self.n_steps, self.N)
        self.tracker = LyapunovTracker(gain=params.tracking_gain, heading_gain=params.heading_gain)
        self.demos: list[Demonstration] = []
        self.tubes: list[ExpertTube] = []
        self.filters: list[SafetyFilter] = []
        self._tube_barriers: list[TubeBarrier] = []
        self._robot_barriers: list[list[DiscBarrier]] = []
        self._last_replan = np.full(self.N, -math.inf)
        self.rho_history: list[list[float]] = []
        self.replans_failed = 0
        self.solver_failures: list[str] = []
        # a re-plan starts near the robots that blocked it: it keeps their barrier's distance
        # plus 5 cm from their demonstrations, not the plan's full separation
        self._replan_params = dataclasses.replace(
            params, separation=min(params.separation, params.robot_distance + 0.05)
        )
        self._grid: GridReplanner | None = None  # the replan_grid planner (step 0)
        self.step0: dict[str, Any] = {}  # the step-0 plan: its closest pair [m], led in or not
        self._start = time.perf_counter()

    def initial_poses(self) -> np.ndarray:
        """(3, N) the instance's start poses (the Robotarium's ``initial_conditions``)."""
        return self.instance.initial_poses()

    # --- tubes ---------------------------------------------------------------------------------
    def _set_demo(self, i: int, demo: Demonstration) -> None:
        tube = ExpertTube.from_spec(self.specs[i], demo.signal, Q)
        shrunk = ExpertTube(
            demo.values, dt=demo.dt, rho=self.params.tube_shrink * tube.rho, lipschitz=1.0, Q=Q
        )
        if i < len(self.demos):
            self.demos[i], self.tubes[i] = demo, tube
            self._tube_barriers[i].reset(shrunk, 0.0)
            self.rho_history[i].append(demo.rho)
            return
        self.demos.append(demo)
        self.tubes.append(tube)
        self.rho_history.append([demo.rho])
        barrier = TubeBarrier(
            shrunk, alpha=self.params.tube_alpha, soft=True, penalty=TUBE_PENALTY, name="tube"
        )
        others = [
            DiscBarrier(
                [0.0, 0.0],
                self.params.robot_distance,
                alpha=self.params.robot_alpha,
                name=f"robot{j}",
            )
            for j in range(self.N)
            if j != i
        ]
        x0, x1, y0, y1 = (v - WALL_MARGIN * np.sign(v) for v in ARENA)
        walls = [
            HalfspaceBarrier([1.0, 0.0], x0, name="wall x-"),
            HalfspaceBarrier([-1.0, 0.0], -x1, name="wall x+"),
            HalfspaceBarrier([0.0, 1.0], y0, name="wall y-"),
            HalfspaceBarrier([0.0, -1.0], -y1, name="wall y+"),
        ]
        self._tube_barriers.append(barrier)
        self._robot_barriers.append(others)
        self.filters.append(
            SafetyFilter(
                Unicycle(),
                [barrier, *others, *walls],
                input_set=self.input_set,
                mode="qp",
                backend="numpy",
            )
        )

    def _replan(self, i: int, x: np.ndarray, k: int) -> bool:
        prefix = self.record.poses[:k, :, i].copy()
        others = [self.demos[j].values[k:] for j in range(self.N) if j != i]
        # the robots around it now are obstacles of the new path (clearance + radius = the
        # barrier's distance + 5 cm), so that it does not lead into the robot that blocked it
        radius = max(1e-3, self.params.robot_distance + 0.05 - self.params.clearance)
        rests = [Disc(float(x[0, j]), float(x[1, j]), radius) for j in range(self.N) if j != i]
        demo = None
        if self.params.replan_grid:
            if self._grid is None:  # (built at step 0)
                self._grid = GridReplanner(self.instance, self._replan_params)
            demos = {j: self.demos[j].values for j in range(self.N) if j != i}
            now = {j: x[:2, j] for j in range(self.N) if j != i}
            demo = self._grid.replan(i, self.specs[i], x[:, i], demos, now, k, prefix)
        if demo is None and self.params.coordination in ("spacetime", "grid"):
            moving = [self.demos[j].values[k:, :2] for j in range(self.N) if j != i]
            demo = replan_spacetime(
                i, self.instance, self._replan_params, self.specs[i], x[:, i], moving, k,
                prefix, rests,
            )  # fmt: skip
        if demo is None:
            demo = plan_robot(
                i, self.instance, self.params, self.specs[i], x[:, i], others, k_now=k,
                prefix=prefix, min_rho=1e-3, rests=rests, strict=False,
            )  # fmt: skip
        self._last_replan[i] = k * self.dt
        if demo is None:
            self.replans_failed += 1
            return False
        self._set_demo(i, demo)
        return True

    # --- the step --------------------------------------------------------------------------------
    def step(self, x: np.ndarray, t: float) -> np.ndarray:
        """The (2, N) commands [v; omega] for poses x (3, N) at t = k * dt (module docstring)."""
        started = time.perf_counter()
        x = np.asarray(x, dtype=float)
        k = round(t / self.dt)
        rec = self.record
        rec.t[k] = k * self.dt
        rec.poses[k] = x
        if k == 0:
            led_in = False
            if self.params.plan_requested_starts:
                demos, led_in = plan_from_requested(self.instance, self.params, self.specs, x)
            else:
                demos = plan_all(self.instance, self.params, self.specs, x, strict=False)
            for i, demo in enumerate(demos):
                self._set_demo(i, demo)
            # whether a failure was known at step 0: two demonstrations closer than separation
            closest = closest_pair(demos)
            self.step0 = {"closest_pair": closest if closest < math.inf else None, "led_in": led_in}
            if self.params.replan_grid and self.params.replan:
                # the planning step stamps every demonstration's re-planning table, so that a
                # step that re-plans pays for the sweeps only
                self._grid = GridReplanner(self.instance, self._replan_params)
                for i, demo in enumerate(self.demos):
                    self._grid.table(i, demo.values)
        rec.h[k] = [self.tubes[i].value(x[:, i], k * self.dt) for i in range(self.N)]
        commands = np.zeros((2, self.N))
        for i in range(self.N):
            others = [j for j in range(self.N) if j != i]
            for barrier, j in zip(self._robot_barriers[i], others, strict=True):
                barrier.move(x[:2, j], t=k * self.dt)
            u_nom = self._nominal(i, x[:, i], k)
            res = self._filter(i, x[:, i], k, u_nom)
            if (
                res.status in REPLAN_STATUSES
                and self.params.replan
                and k * self.dt - self._last_replan[i] >= self.params.replan_period
            ):
                rec.h_outgoing[k, i] = rec.h[k, i]
                if self._replan(i, x, k):
                    rec.replan[k, i] = True
                    u_nom = self._nominal(i, x[:, i], k)
                    res = self._filter(i, x[:, i], k, u_nom)
            commands[:, i] = res.u
            values = self.demos[i].values
            rec.reference[k, :, i] = values[min(k, len(values) - 1)]
            rec.rho[k, i] = self.demos[i].rho
            rec.u_nominal[k, :, i] = u_nom
            rec.status[k, i] = int(res.status.value)
        rec.commands[k] = commands
        if self.N > 1:
            gaps = np.hypot(*(x[:2, :, None] - x[:2, None, :]))
            rec.min_distance[k] = float(np.min(gaps[np.triu_indices(self.N, 1)]))
        rec.compute_time[k] = time.perf_counter() - started
        return commands

    def _filter(self, i: int, pose: np.ndarray, k: int, u_nom: np.ndarray):
        """Robot i's QP; a solver failure stops the robot (u = 0 is in U) and is counted."""
        try:
            return self.filters[i].filter(pose, k * self.dt, u_nom)
        except (RuntimeError, STLCBFError) as exc:
            self.solver_failures.append(f"step {k}, robot {i}: {type(exc).__name__}: {exc}")
            return _Stopped()

    def _nominal(self, i: int, pose: np.ndarray, k: int) -> np.ndarray:
        values = self.demos[i].values
        s = values[min(k, len(values) - 1)]
        s_next = values[min(k + 1, len(values) - 1)]
        s_dot = (s_next - s) / self.dt
        v, omega = self.tracker.command(pose, s, s_dot)
        return np.array([v, omega])

    def finish(self, x: np.ndarray, r: Any = None, rps: str = "rps") -> PatrolRecord:
        """Judge the final state x (3, N), read the Robotarium's counts, return the record."""
        x = np.asarray(x, dtype=float)
        rec = self.record
        t_end = self.n_steps * self.dt
        final_h = [self.tubes[i].value(x[:, i], t_end) for i in range(self.N)] if self.tubes else []
        executed = np.concatenate([rec.poses, x[None]], axis=0)  # (K + 1, 3, N)
        rho = [
            float(self.specs[i].robustness(Signal(executed[:, :, i], dt=self.dt), 0))
            for i in range(self.N)
        ]
        rec.metadata.update(
            {
                "params": self.params.to_dict(),
                "instance": self.instance.to_dict(),
                "attempt": self.attempt,
                "specs": [str(spec) for spec in self.specs],
                "rho_demonstrations": self.rho_history,
                "step0_plan": self.step0,
                "replans": int(rec.replan.sum()),
                "replans_failed": self.replans_failed,
                "solver_failures": self.solver_failures[:20],
                "solver_failure_count": len(self.solver_failures),
                "executed_rho": rho,
                "final_pose": x.tolist(),
                "final_h": final_h,
                "robotarium": robotarium_error_counts(r),
                "iterations": robotarium_iterations(r),
                "rps": rps,
                "wall_time": time.perf_counter() - self._start,
            }
        )
        return rec


class _Stopped:
    """The result used when a QP solve fails: u = 0, status RELAXED."""

    u = np.zeros(2)
    status = FilterStatus.RELAXED
