"""MazeController: the Section V controller of all 5 robots, one ``step(poses, t)`` per rps step.

Used by main.py and by :func:`stl_cbf.maze.trial.run_trial` in the same rps loop::

    x = r.get_poses()
    for k in range(controller.n_steps):
        dxu = controller.step(x, k * r.TIME_STEP)   # None once the final goal is reached
        if dxu is None:
            break
        r.set_velocities(np.arange(5), dxu)
        r.step()
        x = r.get_poses()
    record = controller.finish(x, r)

Each step, top to bottom (the paper's pipeline, with our additions where switched on,
``TrialParameters`` and ``parameters.ADDITIONS``):

1. **Goal and basing signal B(t).** The ego has reached a goal within ``goal_tolerance`` of its
   centre. B follows ``TrialParameters.basing`` (``"on_goal"``: true once a goal of G is
   reached); it selects the goal set of psi, Eq. (23). At the final goal the run
   ends (``step`` returns None).
2. **Expert query** every ``expert_period`` = 0.25 s (the first step at or after each multiple,
   so the mean period is exactly 0.25 s) and when B switches: the expert plans from x(t_r)
   with the moving obstacles frozen (signal time and x0 reset, Section V). Then, ours:
   keep-course (``shaping.keep_course_stage``) and turn-first (``shaping.turn_first_stage``);
   with ``trackable_switch`` the first trackable candidate tube (guarantee.py, §2.5 of
   docs/guarantee.md); with ``obstacles_keep_clear`` the obstacles' keep-clear reference.
3. **Tube.** rho(s, 0) >= 0 gives the tube h = rho^2 - L^2 (x - s(tau))^T Q (x - s(tau)),
   tau = t - t_r, Eq. (29) (rho = 0: the expert holds at x0, h = 0). The
   outgoing tube's h at the current state is recorded (``h_outgoing``). rho < 0 (the ego is
   already inside OA's margin, so no signal from x0 satisfies psi): the previous tube stays while
   it still holds (h >= 0, within its window); otherwise the ego holds still (v = omega = 0).
4. **Ego command.** The Lyapunov tracker's u_v (tracking.py), the CBF filter with alpha(h) = 2 h,
   Eq. (30), in ``filter_mode`` (paper: ``project``, the unbounded QP then the
   projection onto U; U = the paper's box, with the wheel cap if ``wheel_limit``), then, ours,
   the sampled-data step (``sampled_data.sampled_data_step``) or, with ``held_step``, the exact
   held-step set (``guarantee.held_step_command``); with ``trackable_switch`` the command that
   keeps the state certified (``guarantee.TrackableSwitch.command``).
5. **Moving obstacles.** ``MovingObstacles.commands``: rule 4, rps's si-to-uni map and barrier
   certificate, and our obstacle rules where switched on; the yield rule is told here whether
   the ego's expert found a path.
6. **Record** the row (record.py documents every field); the next step (or :meth:`finish`)
   judges the post-step state under the tube that produced this command (``h_post``,
   ``oa_post``).

stl_cbf never imports rps: the rps functions come in a ``RobotariumBindings``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment, generate_environment
from stl_cbf.maze.expert import ExpertPlanner
from stl_cbf.maze.guarantee import TrackableSwitch, TubeCandidate, held_step_command
from stl_cbf.maze.latency import compensation_for
from stl_cbf.maze.moving_obstacles import MovingObstacles, ego_static_path
from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.record import HELD, TrialRecord
from stl_cbf.maze.robot import Q_MAZE, ego_input_set
from stl_cbf.maze.rps_adapter import RobotariumBindings, time_step
from stl_cbf.maze.sampled_data import sampled_data_step
from stl_cbf.maze.shaping import continuable, keep_course_stage, turn_first_stage
from stl_cbf.robotarium import robotarium_axes, robotarium_error_counts, robotarium_iterations
from stl_cbf.tracking import LyapunovTracker

#: Counts of the guarantee stage (docs/guarantee.md §4; record.py).
GUARANTEE_COUNTS = (
    "held_step_ok",
    "held_step_projected",
    "held_step_empty",
    "candidate_new",
    "candidate_retimed",
    "candidate_held",
    "candidate_none",
    "policy_fallback",
    "obstacle_steps_cut",
)

#: Counts of the reachable hold (reachable_hold.py; only with ``reachable_hold`` on).
REACHABLE_HOLD_COUNTS = (
    "reachable_hold",
    "reachable_hold_none",
    "untrackable_tube",
    "untrackable_replaced",
)
#: Counts of ``slow_creep`` and ``turning_hold`` (only with the switch on): reachable holds
#: sent as the slow creep, and those that turn in place first.
SLOW_CREEP_COUNTS = ("slow_creep",)
TURNING_HOLD_COUNTS = ("turning_hold",)

#: Counts of ``clearance_tubes`` (only with it on): trackable expert tubes with 0 < rho <
#: ``clearance_radius``, those replaced by a thicker reachable hold, and the queries (of every
#: kind with rho >= 0) whose installed tube is still thinner than the radius.
CLEARANCE_COUNTS = ("thin_tube", "thin_replaced", "below_clearance")

#: The yield rule holds until the ego's expert has found paths for this long [s] (its
#: feasibility can alternate between consecutive queries while an obstacle leaves).
YIELD_RELEASE = 4.0


class MazeController:
    """Expert queries, tube, tracker, CBF filter and obstacle driver of one maze trial.

    Args:
        params: the trial parameters.
        bindings: the rps modules (the obstacles use rps's ``create_si_to_uni_dynamics`` and
            ``create_uni_barrier_certificate_with_boundary`` from them; ``TIME_STEP`` is read
            from ``bindings.robotarium.Robotarium``).
        env: a MazeEnvironment to use instead of ``generate_environment(params.env_seed)``.

    Attributes:
        params, env, dt: the parameters, the environment E(seed), the step [s].
        n_steps: steps within ``params.duration``.
        planner: the expert (single-integrator planner), ``ExpertPlanner``.
        tracker: the Lyapunov tracker u_v, ``LyapunovTracker``.
        ego_filter: the ``CBFFilter`` (alpha(h) = 2 h, U).
        obstacles: the moving obstacles' driver, ``MovingObstacles``.
        record: the ``TrialRecord`` being filled.
        done: True once the final goal is reached.
    """

    def __init__(
        self,
        params: TrialParameters,
        bindings: RobotariumBindings,
        env: MazeEnvironment | None = None,
    ) -> None:
        from stl_cbf.dynamics import Unicycle
        from stl_cbf.safety_filter import CBFFilter

        self._wall_start = time.perf_counter()
        self.params = p = params
        self.env = env if env is not None else generate_environment(p.env_seed)
        self.dt = time_step(bindings.robotarium.Robotarium)
        self.n_steps = math.floor(p.duration / self.dt + 1e-9)
        self.flavour = bindings.flavour
        self.tracker = LyapunovTracker(gain=p.lyapunov_gain, heading_gain=p.heading_gain)
        self.ego_filter = CBFFilter(
            dynamics=Unicycle(),
            alpha=p.alpha,  # alpha(h) = 2 h, Eq. (30)
            input_set=ego_input_set(p.v_max, p.omega_max, wheels=p.wheel_limit),
            mode=p.filter_mode,
            backend=p.filter_backend,
        )
        self.planner = ExpertPlanner(
            self.env,
            speed=p.expert_speed,
            horizon=p.horizon,
            inflation=p.clearance_radius if p.clearance_planner else 0.0,
        )
        self.obstacles = MovingObstacles(
            self.env,
            rng=np.random.default_rng(np.random.SeedSequence([int(p.env_seed), 4])),
            speed=p.obstacle_speed,
            time_step=self.dt,
            # rps's own tools, as in the rps examples: the SI -> unicycle map and the unicycle
            # barrier certificate with the arena boundary; the ego joins as an obstacle point
            si_to_uni=bindings.transformations.create_si_to_uni_dynamics(),
            barrier=bindings.barrier_certificates.create_uni_barrier_certificate_with_boundary(),
            rules={
                "replan": p.obstacle_replan,
                "retreat": p.obstacle_retreat,
                "turn_away": p.obstacle_turn_away,
                "give_way": p.obstacle_give_way,
                "no_approach": p.obstacle_no_approach,
                "wheel_scale": p.obstacle_wheel_scale,
            },
        )
        self._setup_guarantee(p)
        self.lipschitz = float(self.planner.spec.lipschitz_bound(Q_MAZE).constant)  # L = 1
        self.record = TrialRecord.empty(self.n_steps, p.number_of_robots)
        self.done = False
        self.artist: Any = None
        self.compensation = compensation_for(p, self.dt)  # robust margin / latency predictor
        self.counts = dict.fromkeys(
            (
                "queries",
                "infeasible_queries",
                "negative_rho",
                "kept_tube",
                "hold_queries",
                "turn_first",
                "sampled_data",
                "sampled_data_infeasible",
                "keep_course",
                *GUARANTEE_COUNTS,
            ),
            0,
        )
        self._post: tuple[Any, float] | None = None  # (tube, t_r) that commanded the last step
        self._k = 0  # the next record row
        self._slot = -1  # the last step's re-query slot floor(t / expert_period)
        self._window: int | None = None  # samples of each expert signal the tube is built on
        self.tube: Any = None
        self._hold: np.ndarray | None = None  # the reachable hold's commands (reachable_hold.py)
        if p.reachable_hold:
            self.counts.update(dict.fromkeys(REACHABLE_HOLD_COUNTS, 0))
        if p.clearance_tubes:
            self.counts.update(dict.fromkeys(CLEARANCE_COUNTS, 0))
        if p.slow_creep:
            self.counts.update(dict.fromkeys(SLOW_CREEP_COUNTS, 0))
        if p.turning_hold:
            self.counts.update(dict.fromkeys(TURNING_HOLD_COUNTS, 0))
        self._t_reset = 0.0
        self._plan: np.ndarray | None = None  # the last continuable expert signal
        self._t_plan = 0.0
        self._blocked_at = -math.inf  # [s] the last query whose expert found no path
        self._basing = False
        self._goal_reached = False
        self._goal_times: list[float] = []
        self._goal = (math.nan, math.nan)  # centre of the current goal of P (last query)

    # ------------------------------------------------------------------ setup
    def initial_poses(self) -> np.ndarray:
        """(3, 5) initial conditions: the ego (column 0) and the 4 obstacles at cell centres.

        The obstacles face +x; the ego faces the direction in which its expert's first signal
        leaves the start cell (a choice of ours: the paper's expert and tube start there, and a
        reversing start wastes the first seconds). The Robotarium's initialization phase reaches
        these poses within 5 cm / 0.2 rad.
        """
        poses = np.array(self.env.initial_poses(), dtype=float)
        first = self.planner.query(poses[:, 0], poses[:2, 1:].T, False)
        poses[2, 0] = float(first.values[0, 2])
        return poses

    def draw_on(self, r: Any) -> None:
        """Draw the maze, tube and path on the Robotarium's figure (``robotarium_axes``: the
        figure rps 2.x projects onto the testbed), if it has one."""
        ax = robotarium_axes(r)
        if ax is not None:
            from stl_cbf.maze.drawing import MazeArtist

            self.artist = MazeArtist(ax, self.env)

    # ------------------------------------------------------------------ the step
    def step(self, poses: np.ndarray, t: float) -> np.ndarray | None:
        """The commands of all robots for the state ``poses`` at time ``t`` (module docstring).

        Args:
            poses: (3, N) poses from ``r.get_poses()`` [m, m, rad]; robot 0 is the ego.
            t: experiment time [s] (k * TIME_STEP).

        Returns:
            (2, N) commands ``[v; omega]`` for ``r.set_velocities``, or None once the final goal
            is reached (the run ends; call :meth:`finish`).

        Raises:
            ScenarioError: if called more than ``n_steps`` times (the record holds that many).
        """
        start = time.perf_counter()
        p, rec, k = self.params, self.record, self._k
        if k >= self.n_steps:
            raise ScenarioError(
                f"MazeController.step called for step {k + 1}, but duration {p.duration} s holds "
                f"n_steps = {self.n_steps}: loop `for k in range(controller.n_steps)`"
            )
        rows = poses.tolist()  # plain floats: cheaper than numpy for 3-vectors
        ego = [rows[0][0], rows[1][0], rows[2][0]]
        self._judge_post_step(poses, ego, t)

        # 1. goal and basing signal B(t)
        switch = self._goal_and_basing(ego, t)
        if self.done:
            return None

        # 2-3. expert query every 0.25 s (and when B switches), tube
        slot = math.floor(t / p.expert_period + 1e-9)
        if slot > self._slot or switch:
            self._query(poses, ego, t)
        self._slot = slot

        # 4. ego command: tracker -> CBF filter -> (sampled-data step)
        dxu = np.zeros((2, p.number_of_robots))
        dxu[:, 0] = self._ego_command(ego, t)
        if self.compensation is not None:  # the predictor's command history (latency.py)
            self.compensation.sent(dxu[0, 0], dxu[1, 0])

        # 5. moving obstacles: rule 4, rps si-to-uni and certificate, our rules
        dxu[:, 1:] = self.obstacles.commands(poses)

        # 6. record
        rec.t[k] = t
        rec.poses[k] = poses
        rec.commands[k] = dxu
        rec.basing[k] = self._basing
        rec.oa[k] = self._oa(poses)
        rec.path_distance[k] = self._path_distance(ego)
        rec.compute_time[k] = time.perf_counter() - start
        self._k = k + 1
        if self.artist is not None and k % p.draw_every == 0:
            self.artist.update(
                poses=poses,
                reference=rec.reference[k],
                rho=rec.rho_active[k],
                path=rec.poses[: k + 1, :2, 0],
                basing=self._basing,
            )
        return dxu

    def _goal_and_basing(self, ego: list[float], t: float) -> bool:
        """Step 1: goal check and B(t); returns whether B switched (a query follows)."""
        p = self.params
        switch = False
        if self._path_distance(ego) <= p.goal_tolerance:
            if self._basing or p.basing == "never":
                self._goal_reached = True
                self._goal_times.append(t)
                self.done = p.stop_at_final_goal
            elif p.basing == "on_goal":
                self._goal_times.append(t)
                self._basing = switch = True
        if p.basing == "at_time" and not self._basing and t >= p.basing_time:
            self._basing = switch = True
        return switch

    def _query(self, poses: np.ndarray, ego: list[float], t: float) -> None:
        """Steps 2-3: query the expert, shape its signal (ours), and replace the tube."""
        from stl_cbf.tube import ExpertTube

        p, rec, k, counts = self.params, self.record, self._k, self.counts
        counts["queries"] += 1
        query = self.planner.query(poses[:, 0], poses[:2, 1:].T, self._basing)
        self._goal = tuple(float(v) for v in query.path_distance.center)
        if p.keep_course:
            query, kept = keep_course_stage(
                query, self._plan, t - self._t_plan, p.expert_speed, p.keep_course_ratio
            )
            counts["keep_course"] += kept
        values, rho = query.values, float(query.rho)
        if p.turn_first:
            values, rho, delayed = turn_first_stage(query, ego[2], p, self.dt)
            counts["turn_first"] += delayed
        if p.trackable_switch:
            values, rho = self._trackable_candidate(query, values, rho, poses, ego)
        if p.obstacles_keep_clear:
            self.obstacles.query(poses)
        rec.query[k] = True
        rec.rho[k] = rho
        if not query.feasible:
            counts["infeasible_queries"] += 1
        if p.obstacles_yield:  # the yield rule, released YIELD_RELEASE after the last block
            if not query.feasible:
                self.obstacles.ego_blocked(ego_static_path(self.env, ego, self._basing))
                self._blocked_at = t
            elif t - self._blocked_at >= YIELD_RELEASE:
                self.obstacles.ego_blocked(None)
        old, tau_old = self.tube, t - self._t_reset
        if old is not None and tau_old <= old.horizon:  # the state after the old tube's last step
            rec.h_outgoing[k] = old.value(ego, tau_old)
        if rho >= 0.0:  # a tube (rho = 0: the expert holds, the ego stays put with h = 0)
            self._hold = None
            if rho == 0.0:
                counts["hold_queries"] += 1
            if self._window is None:
                self._window = math.ceil(p.tube_window / query.dt - 1e-9) + 1
            self.tube = ExpertTube(
                values[: self._window],
                query.dt,
                rho=rho,
                lipschitz=self.lipschitz,
                Q=Q_MAZE,
                degenerate=rho == 0.0,  # the hold tube is deliberate (DegenerateTubeWarning)
            )
            hold = self._reachable_hold(query, rho, ego) if p.reachable_hold else None
            if hold is not None:  # the model's own trajectory, rho > 0 (reachable_hold.py)
                self._hold = hold.commands
                values, rho = hold.values, hold.rho
                rec.rho[k] = rho
                self.tube = ExpertTube(values, hold.dt, rho=rho, lipschitz=self.lipschitz, Q=Q_MAZE)
            self._t_reset = t
            moving = hold is None and continuable(values, rho, query.kind)
            self._plan, self._t_plan = (values, t) if moving else (None, t)
            if self.artist is not None:
                self.artist.update(expert=values)
        else:  # rho < 0: the ego is already too close to an obstacle (OA(x0) < 0)
            counts["negative_rho"] += 1
            if old is not None and not p.trackable_switch:  # the switch never keeps a tube
                if tau_old <= old.horizon and old.value(ego, tau_old) >= 0.0:
                    counts["kept_tube"] += 1
                    rec.h_outgoing[k] = np.nan  # the tube stays: ``h`` holds this value
                else:
                    self.tube = None
            else:
                self.tube = None

    def _reachable_hold(self, query: Any, rho: float, ego: list[float]) -> Any:
        """The reachable hold reference (reachable_hold.py) that replaces the new tube: when the
        expert holds (rho = 0), or when the new tube's first query period is not certifiable
        under the lag (Eq. (H1), ``lag_trackable``) and the hold has rho > 0, or (with
        ``clearance_tubes``) when the new tube is thinner than ``clearance_radius`` and the
        hold is thicker (docs/hardware_like.md, Eq. (C1)-(C3)); else None."""
        p, comp, counts = self.params, self.compensation, self.counts
        steps = math.ceil(p.expert_period / self.dt - 1e-9)
        # clearance_tubes: a tube thinner than the noise cannot keep the measured h >= 0
        # (Eq. (H5)); the hold is tried for it too, and kept only if it is thicker
        thin = p.clearance_tubes and 0.0 < rho < p.clearance_radius
        trackable = True
        if rho > 0.0:
            trackable = comp.trackable(self.tube, ego, p.alpha, steps)
            if trackable and not thin:
                return None
            if not trackable:
                counts["untrackable_tube"] += 1
        samples = math.ceil(p.tube_window / self.dt - 1e-9) + 1
        # slow_creep, turning_hold (Eq. (S2), (T1)): passed only when on, the call is as before
        extra = {"spread": True} if p.slow_creep else {}
        if p.turning_hold:
            extra["turn"] = True
        hold = comp.hold(query, ego, p.hold_radius, self.env.static_centers, samples, **extra)
        if rho > 0.0 and not trackable:
            counts["untrackable_replaced"] += hold is not None
        elif rho > 0.0:  # thin and trackable: the thicker of the two tubes
            counts["thin_tube"] += 1
            hold = hold if hold is not None and hold.rho > rho else None
            counts["thin_replaced"] += hold is not None
        else:
            counts["reachable_hold" if hold is not None else "reachable_hold_none"] += 1
        if p.slow_creep and hold is not None:
            counts["slow_creep"] += hold.spread > 1
        if p.turning_hold and hold is not None:
            counts["turning_hold"] += hold.turn_steps > 0
        if p.clearance_tubes:  # no tube with rho >= the radius was found (Eq. (C2))
            counts["below_clearance"] += (rho if hold is None else hold.rho) < p.clearance_radius
        return hold

    def _ego_command(self, ego: list[float], t: float) -> tuple[float, float]:
        """Step 4: u_v -> CBF filter (Eq. (30)) -> sampled-data step."""
        p, rec, k, tube = self.params, self.record, self._k, self.tube
        if tube is None:  # no valid tube: hold position until a query succeeds
            self._post = None
            rec.u_nominal[k] = 0.0
            rec.filter_status[k] = HELD
            return 0.0, 0.0
        tau = t - self._t_reset
        measured = ego, tau
        if self.compensation is not None:  # the state at which the command acts (latency.py)
            ego, tau = self.compensation.state(ego, tau)
        s, s_dot = tube.reference(tau)
        if (
            self._hold is not None
        ):  # the reachable hold's own command, as applied (its feed-forward)
            j = min(round(measured[1] / self.dt), len(self._hold) - 1)
            v_nom, w_nom = self.compensation.applied(*self._hold[j])
        else:
            v_nom, w_nom = self.tracker.command(ego, s, s_dot)
        h, dh_dx, dh_dt = tube.evaluate_floats(ego, tau)
        res = self.ego_filter.filter(ego, (v_nom, w_nom), h, dh_dx, dh_dt)
        v, w = float(res.u[0]), float(res.u[1])
        if p.held_step:
            (v, w), status = held_step_command(self.held_stage, tube, ego, tau, (v, w))
            rec.held_status[k] = int(status)
            self.counts[("held_step_ok", "held_step_projected", "held_step_empty")[status]] += 1
        elif p.sampled_data:
            s_next = tube.reference(tau + self.dt)[0]
            step = sampled_data_step if self.compensation is None else self.compensation.hold_step
            v, w, code = step(ego, s_next, h, tube.rho, v, w, p.alpha, self.dt, p.v_max)
            self.counts["sampled_data"] += code > 0
            self.counts["sampled_data_infeasible"] += code > 1
        if self._certificate is not None:
            (v, w), fallback = self.switch.command(self._certificate, tube, ego, tau, (v, w))
            rec.fallback[k] = fallback
            self.counts["policy_fallback"] += fallback
        self._post = (tube, self._t_reset)
        if self.compensation is not None and not p.sampled_data:
            v, w = self.compensation.unlag(v, w)
        if self.compensation is not None and measured[0] is not ego:  # record the measured state
            ego, tau = measured
            h, s = tube.value(ego, tau), tube.reference(tau)[0]
        rec.u_nominal[k] = (v_nom, w_nom)
        rec.h[k] = h
        rec.filter_status[k] = int(res.status)
        rec.rho_active[k] = tube.rho
        rec.signal_time[k] = tau
        rec.reference[k] = s
        return v, w

    # ------------------------------------------------------------------ the guarantee stage
    def _setup_guarantee(self, p: TrialParameters) -> None:
        """Build the held-step stage and the trackable switch (docs/guarantee.md §4)."""
        from stl_cbf.held_step import HeldStep, HeldStepCBF

        self._certificate: Any = None  # the tube's Certificate (trackable_switch)
        self.held_stage: Any = None
        self.switch: Any = None
        if p.held_step or p.trackable_switch:
            # rps's held step; U with the wheel cap (rps would clip a command outside it)
            self.held_stage = HeldStepCBF(
                ego_input_set(p.v_max, p.omega_max, wheels=True),
                alpha=p.alpha,
                held_step=HeldStep(dt=self.dt),
            )
        if p.trackable_switch:
            self.switch = TrackableSwitch(self.held_stage, p.expert_period, lipschitz=1.0)
        if p.obstacles_keep_clear:
            from stl_cbf.trackability import speed_range

            self.obstacles.keep_clear_reach(
                speed_range(ego_input_set(p.v_max, p.omega_max, wheels=p.wheel_limit), 0.0),
                p.expert_period,
            )

    def _trackable_candidate(
        self, query: Any, values: np.ndarray, rho: float, poses: np.ndarray, ego: list[float]
    ) -> tuple[np.ndarray, float]:
        """The first trackable candidate of §2.5 (new, re-timed, held); rho = -inf if none."""
        from stl_cbf.maze.shaping import turn_first

        p, rec, k = self.params, self.record, self._k
        self._certificate = None
        window = self._window_of(query)
        candidates = [(TubeCandidate.NEW, lambda: (values, rho))]
        if query.feasible and rho > 0.0:
            candidates.append(
                (TubeCandidate.RETIMED, lambda: turn_first(query, ego[2], p.omega_max, 0.0)[:2])
            )
        if self._oa(poses) >= 0.0:  # the held tube: rho = min(dP = 0, OA(x0)) = 0
            held = np.repeat(np.array([ego], dtype=float), len(values), axis=0)
            candidates.append((TubeCandidate.HELD, lambda: (held, 0.0)))
        for kind, make in candidates:
            cand_values, cand_rho = make()
            cert = self.switch.certify(cand_values[:window], query.dt, cand_rho, ego)
            if cert is not None:
                self._certificate = cert
                rec.candidate[k] = int(kind)
                rec.min_radius[k] = cert.min_radius
                self.counts[f"candidate_{kind.name.lower()}"] += 1
                return cand_values, float(cand_rho)
        rec.candidate[k] = int(TubeCandidate.NONE)
        self.counts["candidate_none"] += 1
        return values, -math.inf

    def _window_of(self, query: Any) -> int:
        """Samples of each expert signal the tube is built on."""
        if self._window is None:
            self._window = math.ceil(self.params.tube_window / query.dt - 1e-9) + 1
        return self._window

    def _judge_post_step(self, poses: np.ndarray, ego: list[float], t: float) -> None:
        """Row k - 1's ``h_post`` and ``oa_post``: the state its command reached, judged under
        the tube that produced it (also the last step under a tube that a query replaces)."""
        row = self._k - 1
        if row < 0 or math.isfinite(self.record.oa_post[row]):
            return
        self.record.oa_post[row] = self._oa(poses)
        if self._post is not None:
            tube, t_reset = self._post
            self.record.h_post[row] = tube.value(ego, t - t_reset)

    def _oa(self, poses: np.ndarray) -> float:
        """OA(x, t) of the ego, Eq. (25)."""
        return float(obstacle_avoidance(poses[:, 0], self.env.static_centers, poses[:2, 1:].T))

    def _path_distance(self, ego: list[float]) -> float:
        """P(x) = ||x - c|| to the current goal centre c [m] (NaN before the first query)."""
        return math.hypot(ego[0] - self._goal[0], ego[1] - self._goal[1])

    # ------------------------------------------------------------------ the end
    def finish(self, poses: np.ndarray, r: Any = None) -> TrialRecord:
        """Judge the last state and return the record (with its metadata).

        Args:
            poses: (3, N) the state after the last step (or the one at which the final goal was
                reached): ``r.get_poses()`` after the loop.
            r: the Robotarium, for its error counts (None: unknown, -1).

        Returns:
            The TrialRecord (record.py documents every field and the metadata).
        """
        k, p = self._k, self.params
        t = k * self.dt
        ego = poses[:, 0].tolist()
        self._judge_post_step(np.asarray(poses, dtype=float), ego, t)
        rec = self.record.truncate(k)
        self.counts["obstacle_steps_cut"] = self.obstacles.steps_cut
        h = None
        if self.tube is not None and t - self._t_reset <= self.tube.horizon:
            h = float(self.tube.value(ego, t - self._t_reset))
        rec.metadata = {
            "params": p.to_dict(),
            "env_seed": int(p.env_seed),
            "environment": _environment_dict(self.env),
            "goal_reached": self._goal_reached,
            "goal_time": self._goal_times[-1] if self._goal_reached else None,
            "goal_times": self._goal_times,
            "basing_time": _first_true_time(rec),
            "steps": len(rec),
            "time_step": self.dt,
            "counts": self.counts,
            "final_state": {
                "t": t,
                "pose": ego,
                "h": h,
                "oa": self._oa(np.asarray(poses, dtype=float)),
                "path_distance": self._path_distance(ego),
            },
            "robotarium": robotarium_error_counts(r),
            "iterations": robotarium_iterations(r),
            "rps": self.flavour,
            "wall_time": time.perf_counter() - self._wall_start,
        }
        return rec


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
