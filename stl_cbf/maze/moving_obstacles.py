"""The 4 moving obstacles of Section V: real Robotarium robots driven between free cells.

:class:`MovingObstacles` is the one obstacle driver: ``MazeController.step`` (controller.py) calls
``commands(poses)`` once per step. Each obstacle (robot ids 1..4; the ego is robot 0) repeatedly
picks a random target cell from its own seeded ``np.random.Generator`` and follows the BFS path of
cell centres to it through cells free of static obstacles (4-connected,
:func:`stl_cbf.maze.path_distance.bfs`) with a saturated proportional single-integrator law; the
velocities are mapped to unicycle commands and made collision-free by rps utilities that the
CALLER injects (stl_cbf never imports rps), e.g.::

    obstacles = MovingObstacles(
        env,
        rng=np.random.default_rng(seed),
        si_to_uni=rps.utilities.transformations.create_si_to_uni_dynamics(),
        barrier=rps.utilities.barrier_certificates.create_uni_barrier_certificate_with_boundary(),
    )
    dxu_obstacles = obstacles.commands(poses)  # (2, 4)

The paper's rule 4 (Section V: "the moving agents stop when they reach within 0.2 meters of the
ego agent, and can only progress in their motion if the agent moves away"), with the details the
paper leaves open (:meth:`MovingObstacles.nominal_velocities`):

* an obstacle *halts* (nominal velocity 0) when its centre is within ``stop_radius`` = 0.2 m of
  the ego's centre, or would be after one more step at full speed (``lookahead``: it stops when
  ``d < stop_radius + speed * time_step``), so it never drives itself inside 0.2 m;
* it moves on only once the ego is ``resume_radius`` = 0.25 m away (0.05 m hysteresis, so it does
  not chatter on the 0.2 m circle);
* a halted obstacle's forward speed towards the ego is zeroed after rps's si-to-uni map.

Our rules beyond rule 4, each switchable (:data:`RULES`, ``TrialParameters.obstacle_*``; the
yield rule is ``obstacles_yield``), are documented where they are implemented:

* ``replan`` (:meth:`MovingObstacles.nominal_velocities`): an obstacle that has moved less than
  2 cm in ``replan_after`` = 3 s (halted, or jammed by the barrier certificate) re-plans to a new
  random target whose path does not start into a cell occupied by another robot and, if the ego
  is within ``resume_radius``, whose first cell centre is farther from the ego and not behind it;
* ``retreat`` (:meth:`MovingObstacles.retreat_velocity`): a halted obstacle that re-planned may
  move, only while its velocity does not point towards the ego;
* the yield rule (:meth:`MovingObstacles.yield_velocities`), :func:`give_way`,
  :func:`turn_away`, :func:`no_approach`, :func:`wheel_scale`.

Default speed 0.1 m/s, half the ego's 0.2 m/s (the paper does not give the obstacles' speed; it
calls them "faster-moving", rule 4 being what keeps them from crashing into the ego); the stress
configuration uses 0.2 m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment
from stl_cbf.maze.grid import CELL_CENTERS, NUM_CELLS, cell_indices_of
from stl_cbf.maze.path_distance import bfs, frozen_obstacle_mask, path_distances, reconstruct_path
from stl_cbf.maze.robot import (
    BASE_LENGTH,
    MAX_LINEAR_VELOCITY,
    MAX_WHEEL_VELOCITY,
    TIME_STEP,
    WHEEL_MARGIN,
    WHEEL_RADIUS,
)

OBSTACLE_SPEED = 0.1  # [m/s] default moving-obstacle speed
STOP_RADIUS = 0.2  # [m] rule 4: halt within this distance of the ego (Section V)
RESUME_RADIUS = 0.25  # [m] move on once the ego is this far away (hysteresis)
REPLAN_AFTER = 3.0  # [s] stuck this long (halted or jammed): re-plan (retreat if halted)
STUCK_DISTANCE = 0.02  # [m] an obstacle that moved less than this since the last check is stuck
WAYPOINT_TOLERANCE = 0.05  # [m] a waypoint within this distance counts as reached
POSITION_GAIN = 1.0  # [1/s] proportional gain of the single-integrator law
#: An obstacle never drives forward towards the ego when their centres are closer than this [m]
#: (rule 4's 0.2 m plus one step at 0.2 m/s, rounded up).
CLOSE_RADIUS = 0.21
#: ... nor towards an obstacle stopped by that rule when their centres are closer than this [m].
CASCADE_RADIUS = 0.25
#: An obstacle whose front faces the ego (within +-60 deg) closer than FACE_RADIUS [m] turns
#: away in place at FACE_TURN_RATE [rad/s] (wheels: 2.5 * 0.055 / 0.016 = 8.6 rad/s < 12.5).
FACE_RADIUS = 0.25
FACE_COS = 0.5
FACE_TURN_RATE = 2.5
#: A yielding obstacle this close to the ego [m] never moves towards it (commands, step 1b).
YIELD_CLOSE = 0.3
#: An obstacle closer than GIVE_WAY_RADIUS [m] to the ego backs away at GIVE_WAY_SPEED [m/s].
GIVE_WAY_RADIUS = 0.19
GIVE_WAY_SPEED = 0.05
#: Our rules beyond the paper's rule 4, each switchable (``TrialParameters.obstacle_<rule>``).
RULES = ("replan", "retreat", "turn_away", "give_way", "no_approach", "wheel_scale")


class MovingObstacles:
    """The moving obstacles' driver: random-target waypoint followers, rule 4, injected rps tools.

    Args:
        env: the environment (static cells, start cells).
        rng: an ``np.random.Generator`` or an int seed for the target draws.
        speed: maximum single-integrator speed [m/s], in (0, 0.2].
        stop_radius: rule-4 halt radius [m].
        resume_radius: [m] >= ``stop_radius``.
        replan_after: [s] stuck this long before re-planning / retreating (inf disables).
        lookahead: halt one step early (see module docstring).
        time_step: [s] time between two :meth:`commands` calls.
        gain: [1/s] proportional gain towards the current waypoint.
        ids: robot indices of the obstacles in the (3, N) pose array (default 1..4).
        ego_index: robot index of the ego (default 0).
        si_to_uni: ``f(dxi (2, M), x (3, M)) -> (2, M)``, rps's
            ``create_si_to_uni_dynamics()`` closure (needed by :meth:`commands` only).
        barrier: ``f(dxu (2, M), x (3, M), obstacles=(2, 1)) -> (2, M)``, rps's
            ``create_uni_barrier_certificate_with_boundary()`` closure (needed by
            :meth:`commands` only).
        rules: which of our rules beyond rule 4 apply, a subset of :data:`RULES` mapped to
            bools (missing: on); ``replan`` off is ``replan_after = inf``.

    Attributes:
        halted: (M,) bool, rule-4 state after the last :meth:`nominal_velocities` call.
        targets: (M,) flat cell indices of the current targets (-1 before the first call).
    """

    def __init__(
        self,
        env: MazeEnvironment,
        rng: np.random.Generator | int = 0,
        *,
        speed: float = OBSTACLE_SPEED,
        stop_radius: float = STOP_RADIUS,
        resume_radius: float = RESUME_RADIUS,
        replan_after: float = REPLAN_AFTER,
        lookahead: bool = True,
        time_step: float = TIME_STEP,
        gain: float = POSITION_GAIN,
        ids: tuple[int, ...] | None = None,
        ego_index: int = 0,
        si_to_uni: Callable | None = None,
        barrier: Callable | None = None,
        rules: dict[str, bool] | None = None,
    ) -> None:
        if not isinstance(env, MazeEnvironment):
            raise ScenarioError(f"env={env!r}: expected a MazeEnvironment")
        if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
            rng = np.random.default_rng(int(rng))
        if not isinstance(rng, np.random.Generator):
            raise ScenarioError(f"rng={rng!r}: expected a numpy Generator or an int seed")
        if not (math.isfinite(speed) and 0 < speed <= MAX_LINEAR_VELOCITY + 1e-12):
            raise ScenarioError(
                f"speed={speed!r} m/s: expected 0 < speed <= 0.2 (the Robotarium's limit)"
            )
        if not (math.isfinite(stop_radius) and stop_radius >= 0):
            raise ScenarioError(f"stop_radius={stop_radius!r} m: expected >= 0")
        if not (math.isfinite(resume_radius) and resume_radius >= stop_radius):
            raise ScenarioError(
                f"resume_radius={resume_radius!r} m: expected >= stop_radius={stop_radius}"
            )
        if math.isnan(replan_after) or replan_after < 0:
            raise ScenarioError(f"replan_after={replan_after!r} s: expected >= 0 (inf disables)")
        if not (math.isfinite(time_step) and time_step > 0):
            raise ScenarioError(f"time_step={time_step!r} s: expected > 0")
        if not (math.isfinite(gain) and gain > 0):
            raise ScenarioError(f"gain={gain!r} 1/s: expected > 0")
        rules = {**dict.fromkeys(RULES, True), **(rules or {})}
        unknown = sorted(set(rules) - set(RULES))
        if unknown:
            raise ScenarioError(f"rules {unknown} unknown: expected a subset of {RULES}")
        if not rules["replan"]:
            replan_after = math.inf
        for name, fn in (("si_to_uni", si_to_uni), ("barrier", barrier)):
            if fn is not None and not callable(fn):
                raise ScenarioError(f"{name}={fn!r} is not callable: pass the rps closure")
        m = len(env.obstacle_start_cells)
        ids = tuple(range(1, m + 1)) if ids is None else tuple(int(i) for i in ids)
        if len(ids) != m or ego_index in ids or len(set(ids)) != m:
            raise ScenarioError(
                f"ids={ids}: expected {m} distinct robot indices other than ego_index={ego_index}"
            )
        self.env = env
        self.rng = rng
        self.speed = float(speed)
        self.stop_radius = float(stop_radius)
        self.resume_radius = float(resume_radius)
        self.replan_after = float(replan_after)
        self.lookahead = bool(lookahead)
        self.time_step = float(time_step)
        self.gain = float(gain)
        self.ids = ids
        self.ego_index = int(ego_index)
        self.halted = np.zeros(m, dtype=bool)
        self.targets = np.full(m, -1, dtype=int)
        self._anchor = np.full((m, 2), np.inf)  # position at the last "moved" check
        self._stuck_steps = np.zeros(m, dtype=int)
        self._paths: list[list[int]] = [[] for _ in range(m)]
        self._retreat = np.zeros(m, dtype=bool)
        self.si_to_uni = si_to_uni
        self.barrier = barrier
        self.rules = {name: bool(on) for name, on in rules.items()}
        self._ego_path: frozenset[int] = frozenset()  # cells the blocked ego needs (yield rule)
        self._yield_to: dict[int, int] = {}  # obstacle -> the off-path cell it yields to
        self._clear_reach: tuple[float, float] | None = None  # (R_e, r_b) of keep_clear
        self._clear_reference: tuple[Any, ...] | None = None  # (x_r, o_r, near) of the query
        #: obstacle steps cut to v = 0 by :func:`keep_clear` (its cascade included)
        self.steps_cut = 0

    def keep_clear_reach(self, ego_speed: float, period: float) -> None:
        """Switch :func:`keep_clear` on (``TrialParameters.obstacles_keep_clear``).

        Args:
            ego_speed: v_e, the ego's speed bound [m/s] (U's largest |v|: 0.198 in the maze).
            period: the re-query period [s] (0.25).
        """
        from stl_cbf.maze.obstacle_avoidance import MOVING_MARGIN
        from stl_cbf.obstacle_motion import freeze_radius, reach

        # r_b with rps's 0.2 m/s cap as the obstacles' speed bound: true for any driver
        self._clear_reach = (
            reach(ego_speed, period, self.time_step),
            freeze_radius(MOVING_MARGIN, ego_speed, MAX_LINEAR_VELOCITY, period, self.time_step),
        )

    def query(self, poses: np.ndarray) -> None:
        """The ego's expert was queried at ``poses``: the reference of :func:`keep_clear`.

        Stores x(t_r), every o_i(t_r) and which obstacles are within r_b of the ego (the spec froze
        them at these positions). Does nothing unless :meth:`keep_clear_reach` was called.
        """
        if self._clear_reach is None:
            return
        poses = np.asarray(poses, dtype=float)
        e = self.ego_index
        ego = (float(poses[0, e]), float(poses[1, e]))
        frozen = [(float(poses[0, i]), float(poses[1, i])) for i in self.ids]
        near = [math.hypot(ox - ego[0], oy - ego[1]) < self._clear_reach[1] for ox, oy in frozen]
        self._clear_reference = (ego, frozen, near)

    @property
    def count(self) -> int:
        """Number of moving obstacles M."""
        return len(self.ids)

    def waypoints(self, i: int) -> np.ndarray:
        """(K, 2) remaining waypoint centres of obstacle ``i`` (0-based among the obstacles)."""
        path = self._paths[i]
        return CELL_CENTERS[path].copy() if path else np.zeros((0, 2))

    def _toward(self, waypoint: np.ndarray, position: np.ndarray) -> np.ndarray:
        """(2,) saturated proportional velocity ``gain (waypoint - position)``, norm <= speed."""
        v = self.gain * (waypoint - position)
        norm = float(np.hypot(*v))
        if norm > self.speed:
            v *= self.speed / norm
        return v

    # -- planning -----------------------------------------------------------------------------
    def _new_target(
        self, i: int, position: np.ndarray, ego: np.ndarray | None = None, occupied=()
    ) -> None:
        """Draw a target for obstacle i and its BFS path of cells (rng draws: exactly one).

        Targets already taken by another obstacle are excluded. When re-planning (``occupied``:
        the cells of the other robots; ``ego``: retreat mode) targets whose path starts into an
        occupied cell, or (retreat) whose first cell centre is not farther from the ego, are
        excluded too, unless that leaves none.
        """
        start = int(cell_indices_of(position))
        blocked = self.env.static_blocked.copy()
        blocked[start] = False
        dist, parent = bfs(start, blocked)
        taken = {int(t) for j, t in enumerate(self.targets) if j != i and t >= 0}
        candidates = [c for c in range(NUM_CELLS) if dist[c] > 0 and c not in taken]
        if occupied or ego is not None:
            d_now = None if ego is None else float(np.hypot(*(position - ego)))
            keep = []
            for c in candidates:
                first = reconstruct_path(parent, c)[1]
                if first in occupied:
                    continue
                if d_now is not None:
                    step = CELL_CENTERS[first] - position
                    if np.hypot(*(CELL_CENTERS[first] - ego)) <= d_now:
                        continue
                    if float(step @ (position - ego)) < 0.0:  # heading there would close in
                        continue
                keep.append(c)
            candidates = keep or candidates
        if not candidates:  # walled in (not in valid environments): stay
            self.targets[i] = start
            self._paths[i] = [start]
            return
        target = int(candidates[int(self.rng.integers(len(candidates)))])
        path = reconstruct_path(parent, target)
        # start from the own cell centre only if far from it, and never when re-planning (the
        # centre may lie towards the ego, or be where the robot jamming this one stands)
        replan = ego is not None or bool(occupied)
        if replan or np.hypot(*(CELL_CENTERS[start] - position)) <= WAYPOINT_TOLERANCE:
            path = path[1:]
        self.targets[i] = target
        self._paths[i] = path

    def _waypoint(self, i: int, position: np.ndarray) -> np.ndarray:
        path = self._paths[i]
        while path and np.hypot(*(CELL_CENTERS[path[0]] - position)) <= WAYPOINT_TOLERANCE:
            path.pop(0)
        if not path:
            self._new_target(i, position, None)
            path = self._paths[i]
            while len(path) > 1 and np.hypot(*(CELL_CENTERS[path[0]] - position)) <= 1e-9:
                path.pop(0)
        return CELL_CENTERS[path[0]] if path else position

    # -- the per-step call --------------------------------------------------------------------
    def nominal_velocities(self, poses: np.ndarray) -> np.ndarray:
        """Single-integrator velocities (2, M) of the obstacles after the rule-4 update.

        Updates ``halted``, the targets and the paths: step 1 of :meth:`commands`.

        Args:
            poses: (3, N) poses of all robots (ego and obstacles) [m, m, rad].

        Raises:
            ScenarioError: if ``poses`` is not a finite (3, N) array covering ``ids``.
        """
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[0] < 3 or poses.shape[1] <= max(self.ids):
            raise ScenarioError(
                f"poses of shape {poses.shape}: expected (3, N) with N > {max(self.ids)}"
            )
        if not np.all(np.isfinite(poses[:3])):
            raise ScenarioError(f"poses {poses[:3].tolist()} are not finite; pass finite poses")
        ego = poses[:2, self.ego_index]
        xy = poses[:2, list(self.ids)].T  # (M, 2)
        d = np.hypot(xy[:, 0] - ego[0], xy[:, 1] - ego[1])
        stop_at = self.stop_radius + (self.speed * self.time_step if self.lookahead else 0.0)
        self.halted = np.where(self.halted, d < self.resume_radius, d < stop_at)
        moved = np.hypot(*(xy - self._anchor).T) > STUCK_DISTANCE
        self._anchor[moved] = xy[moved]
        self._stuck_steps = np.where(moved, 0, self._stuck_steps + 1)
        cells = cell_indices_of(poses[:2].T)  # (N,) cells of all robots
        out = np.zeros((2, self.count))
        for i in range(self.count):
            if not self.halted[i]:
                self._retreat[i] = False
            if self._stuck_steps[i] * self.time_step >= self.replan_after:
                # stuck (halted by rule 4, or jammed by the barrier): re-plan, away from the
                # other robots' cells; while halted, in retreat mode
                others = {int(c) for j, c in enumerate(cells) if j != self.ids[i]}
                self._retreat[i] = bool(self.halted[i]) and self.rules["retreat"]
                near = bool(d[i] < self.resume_radius)  # then the first step must lead away
                self._new_target(i, xy[i], ego if near else None, others)
                self._stuck_steps[i] = 0
            v = self._toward(self._waypoint(i, xy[i]), xy[i])
            if self.halted[i]:
                v = self.retreat_velocity(v, poses[2, self.ids[i]], xy[i] - ego, i)
            out[:, i] = v
        return out

    def retreat_velocity(self, v: np.ndarray, theta: float, away: np.ndarray, i: int):
        """A halted obstacle's nominal velocity: 0, or while retreating one that cannot approach.

        The retreat is ours (``obstacle_retreat``): a halted obstacle that re-planned (stuck 3 s)
        moves towards its new target. Why: the ego may be holding because this very obstacle
        blocks its only path; under rule 4 alone both would wait for the other for ever.

        A unicycle driven by an si-to-uni map moves along its heading ``e`` with speed
        ``v_lin ∝ e . v``; the distance to the ego does not shrink if ``(e . v) (e . away) >= 0``
        (a step perpendicular to ``away`` lengthens it). If not, only the part of ``v``
        perpendicular to ``e`` is kept: zero forward speed, a turn in place.
        """
        if not self._retreat[i] or float(v @ away) < 0.0:
            return np.zeros(2)
        e = np.array([math.cos(theta), math.sin(theta)])
        forward = float(e @ v)
        if forward * float(e @ away) >= 0.0:
            return v
        return v - forward * e

    # -- the yield rule (commands, step 1b) -----------------------------------------------------
    def ego_blocked(self, path: Any) -> None:
        """Tell the obstacles which cells the ego needs while its expert holds (step 1b).

        Args:
            path: flat cell indices of the ego's shortest path through the static maze to its
                goal set (moving obstacles ignored), or None / empty when the ego is not blocked
                (then every obstacle returns to its own targets).
        """
        self._ego_path = frozenset(int(c) for c in path) if path else frozenset()
        if not self._ego_path:
            self._yield_to.clear()

    def yield_velocities(self, poses: np.ndarray, dxi: np.ndarray) -> None:
        """The yield rule (ours, ``obstacles_yield``): obstacles on the blocked ego's path leave it.

        Why: while an obstacle stands in the ego's only corridor, every expert query is
        infeasible and the ego holds; the paper's obstacles do not block the ego for long, ours
        (random targets) could wander there for tens of seconds. ``dxi`` is changed in place.

        An obstacle whose cells (its own and those within the BFS clearance of 0.03 m, as the
        expert blocks them) meet the ego's path picks the nearest free cell off the path (BFS
        through the static maze, never through the ego's cell; not a cell of another robot) and
        drives there along its BFS route at its own speed; it stays at that cell's centre until
        the ego's expert finds a path again (a target that the ego's new path crosses is
        replaced). A halted obstacle (rule 4), or one within ``YIELD_CLOSE`` = 0.3 m of the ego,
        never approaches the ego: the approaching part of its route velocity is dropped, and if
        the route runs straight at the ego it backs straight away from it instead (the ego's own
        cell, or the one next to it, is on the path: it must make room, and step 4 would stop
        any motion towards the ego anyway).
        """
        path = self._ego_path
        e = self.ego_index
        xy = poses[:2].T  # (N, 2)
        cells = cell_indices_of(xy).tolist()
        ego = xy[e]
        static = self.env.static_blocked
        for i, rid in enumerate(self.ids):
            p = xy[rid]
            target = self._yield_to.get(i)
            if target is not None and target in path:
                target = None
            own = np.flatnonzero(frozen_obstacle_mask(p[None, :])).tolist()
            if target is None and not path.intersection(own):
                continue  # not in the ego's way
            blocked = static.copy()
            blocked[cells[e]] = True  # never through the ego's own cell
            blocked[cells[rid]] = False
            dist, parent = bfs(cells[rid], blocked)
            if target is None:
                taken = set(self._yield_to.values())
                occupied = {c for j, c in enumerate(cells) if j != rid}
                free = [
                    c
                    for c in range(len(dist))
                    if dist[c] >= 0
                    and c not in path
                    and c not in occupied
                    and c not in taken
                    and not static[c]
                ]
                if not free:
                    continue
                target = min(free, key=lambda c: (dist[c], c))
                self._yield_to[i] = target
            if dist[target] < 0:  # cut off (the ego moved into the route): wait
                dxi[:, i] = 0.0
                continue
            route = reconstruct_path(parent, target)
            v = self._toward(CELL_CENTERS[route[1] if len(route) > 1 else target], p)
            away = p - ego
            gap = float(np.hypot(*away))
            if self.halted[i] or gap < YIELD_CLOSE:  # never towards a close ego (rule 4)
                away = away / max(gap, 1e-9)
                along = float(v @ away)
                if along < 0.0:  # drop the approach, keep the sideways part of the route
                    v = v - along * away
                    if float(np.hypot(*v)) < 0.3 * self.speed:  # the route runs at the ego
                        v = self.speed * away
            dxi[:, i] = v

    # -- the per-step commands ----------------------------------------------------------------
    def commands(self, poses: np.ndarray) -> np.ndarray:
        """Unicycle commands (2, M) ``[v; omega]`` of the obstacles ``ids`` at this step.

        The paper's rule 4 and rps's own tools, then each of our rules where switched on:

        1. :meth:`nominal_velocities`: random BFS targets, the rule-4 halt (and, ours, the
           re-plan of a stuck obstacle and a halted one's retreat);
           1b. (ours, ``obstacles_yield``) while the ego's expert holds for want of a path,
           obstacles on its shortest static path leave it (:meth:`yield_velocities`);
        2. rps ``si_to_uni``; a halted obstacle's forward speed towards the ego is zeroed (rule
           4); then (ours) :func:`give_way` and :func:`turn_away`;
        3. rps's unicycle barrier certificate with the arena boundary (obstacles among
           themselves; the ego's position joins as an ``obstacles=`` point);
        4. (ours) :func:`no_approach`;
        4b. (ours, ``obstacles_keep_clear``) :func:`keep_clear`;
        5. (ours) :func:`wheel_scale`.

        Args:
            poses: (3, N) poses of all robots (ego and obstacles) [m, m, rad].

        Returns:
            (2, M) commands for the robots ``ids``, in that order.

        Raises:
            ScenarioError: if ``si_to_uni`` or ``barrier`` was not given, or ``poses`` is bad.
        """
        if self.si_to_uni is None or self.barrier is None:
            raise ScenarioError(
                "MovingObstacles.commands needs si_to_uni and barrier: pass e.g. "
                "si_to_uni=rps.utilities.transformations.create_si_to_uni_dynamics(), "
                "barrier=rps.utilities.barrier_certificates"
                ".create_uni_barrier_certificate_with_boundary()"
            )
        poses = np.asarray(poses, dtype=float)
        dxi = self.nominal_velocities(poses)
        if self._ego_path:
            self.yield_velocities(poses, dxi)
        x = poses[:, list(self.ids)]
        dxu = np.array(self.si_to_uni(dxi, x), dtype=float)
        e = self.ego_index
        ego = poses[:2, e : e + 1]
        px, py = float(poses[0, e]), float(poses[1, e])
        xs, ys, ths = x.tolist()
        geometry = _Geometry(
            px, py, xs, ys, [math.cos(th) for th in ths], [math.sin(th) for th in ths]
        )
        for i, halted in enumerate(
            self.halted.tolist()
        ):  # rule 4: a halted robot does not close in
            if halted and dxu[0, i] * geometry.along(i) > 0.0:
                dxu[0, i] = 0.0
        if self.rules["give_way"]:
            give_way(dxu, geometry)
        if self.rules["turn_away"]:
            turn_away(dxu, geometry)
        dxu = np.array(self.barrier(dxu, x, obstacles=ego), dtype=float)
        if self.rules["no_approach"]:
            no_approach(dxu, geometry)
        if self._clear_reach is not None and self._clear_reference is not None:
            self.steps_cut += keep_clear(
                dxu, geometry, self._clear_reference, self._clear_reach[0], self.time_step
            )
        if self.rules["wheel_scale"]:
            dxu = wheel_scale(dxu)
        return dxu


class _Geometry:
    """The ego's position and the obstacles' poses of one step, as floats (cheap per-robot math)."""

    __slots__ = ("cs", "px", "py", "sn", "xs", "ys")

    def __init__(self, px, py, xs, ys, cs, sn) -> None:
        self.px, self.py, self.xs, self.ys, self.cs, self.sn = px, py, xs, ys, cs, sn

    def offset(self, i: int) -> tuple[float, float]:
        """[m] the ego's position relative to obstacle i."""
        return self.px - self.xs[i], self.py - self.ys[i]

    def along(self, i: int) -> float:
        """[m] how far the ego lies ahead of obstacle i along its heading."""
        ox, oy = self.offset(i)
        return self.cs[i] * ox + self.sn[i] * oy


def give_way(dxu: np.ndarray, g: _Geometry) -> None:
    """An obstacle closer than ``GIVE_WAY_RADIUS`` = 0.19 m to the ego backs away (ours).

    What: its forward speed becomes ``GIVE_WAY_SPEED`` = 0.05 m/s along its heading, away from
    the ego (``dxu`` changed in place, before the certificate).

    Why: inside OA's 0.18 m margin of Eq. (25) (almost reached at 0.19 m)
    OA(x0) < 0, so no expert signal has rho(s, 0) >= 0 and the ego holds; a rule-4-halted
    obstacle would then wait for the ego to move away forever.
    """
    for i in range(dxu.shape[1]):
        ox, oy = g.offset(i)
        if ox * ox + oy * oy < GIVE_WAY_RADIUS * GIVE_WAY_RADIUS:
            dxu[0, i] = -GIVE_WAY_SPEED if g.along(i) > 0.0 else GIVE_WAY_SPEED


def turn_away(dxu: np.ndarray, g: _Geometry) -> None:
    """An obstacle whose front faces the ego inside ``FACE_RADIUS`` = 0.25 m turns away (ours).

    What: if the ego is within +-60 deg of its heading (``FACE_COS``), it stops any forward
    motion towards the ego and turns away in place at ``FACE_TURN_RATE`` = 2.5 rad/s (``dxu``
    changed in place, before the certificate).

    Why: OA keeps the centres >= 0.18 m apart, but the Robotarium's collision test uses points
    0.025 m ahead of each centre (0.135 m apart at most): with both fronts facing, those are
    0.13 m apart at 0.18 m, a collision; turned sideways they are >= 0.155 m apart.
    """
    for i in range(dxu.shape[1]):
        ox, oy = g.offset(i)
        d2 = ox * ox + oy * oy
        along = g.along(i)
        if d2 < FACE_RADIUS * FACE_RADIUS and along > FACE_COS * math.sqrt(d2):
            if dxu[0, i] * along > 0.0:
                dxu[0, i] = 0.0
            left = g.cs[i] * oy - g.sn[i] * ox > 0.0  # ego to the obstacle's left
            dxu[1, i] = -FACE_TURN_RATE if left else FACE_TURN_RATE


def no_approach(dxu: np.ndarray, g: _Geometry) -> None:
    """After the certificate, no obstacle drives forward towards a close ego (ours).

    What: an obstacle within ``CLOSE_RADIUS`` = 0.21 m of the ego gets zero forward speed if that
    speed points towards the ego; then, cascading, so does any obstacle within
    ``CASCADE_RADIUS`` = 0.25 m of one so stopped and driving towards it (turning in place and
    backing away stay allowed). ``dxu`` is changed in place.

    Why: rps's certificate treats ``obstacles=`` points as free agents of its QP, so it assigns
    half of every avoidance manoeuvre to the (actually uncontrolled) ego; this rule gives each
    obstacle full responsibility for not closing in on the ego. The cascade covers the partner of
    an obstacle it stopped: the certificate had counted on that one to move. Among the obstacles
    the certificate is exact (every agent is controlled).
    """
    v = dxu[0].tolist()
    targets = [(g.px, g.py, CLOSE_RADIUS * CLOSE_RADIUS)]
    while targets:
        tx, ty, r2 = targets.pop()
        for i in range(len(v)):
            if v[i] == 0.0:
                continue
            ox, oy = tx - g.xs[i], ty - g.ys[i]
            if ox * ox + oy * oy < r2 and v[i] * (g.cs[i] * ox + g.sn[i] * oy) > 0.0:
                v[i] = 0.0
                targets.append((g.xs[i], g.ys[i], CASCADE_RADIUS * CASCADE_RADIUS))
    dxu[0] = v


def keep_clear(
    dxu: np.ndarray, g: _Geometry, reference: tuple[Any, ...], ego_reach: float, dt: float
) -> int:
    """Obstacles near the ego at the query move only inside its retreat cone (ours, guarantee).

    What: for each obstacle within r_b of the ego at the last query (``reference``, from
    :meth:`MovingObstacles.query`), the Euler step o + dt v c of its command must keep its
    displacement since the query admissible for ``stl_cbf.obstacle_motion.keeps_clear``;
    otherwise its forward speed becomes 0 (turning in place stays allowed). Then, cascading as in
    :func:`no_approach`, any obstacle within ``CASCADE_RADIUS`` of one so stopped and driving
    towards it stops too. ``dxu`` is changed in place.

    Why: the spec freezes the obstacles at o_i(t_r) (Section V), so the tube keeps
    ||x - o_i(t_r)|| >= 0.18 m; an obstacle that then closes in can bring OA below 0 before the
    next query. Displacements inside the cone never shorten the distance to any point the ego
    can reach until then (docs/guarantee.md §3.3); the cone is convex, so checking each step's
    end is exact, and :func:`wheel_scale` (or rps's wheel clipping) only shortens the step,
    which stays inside. Beyond r_b = 0.18 + (v_e + 0.2) N dt an obstacle cannot reach the ego's
    reach before the next query at rps's 0.2 m/s cap.

    Args:
        dxu: (2, M) the obstacles' commands.
        g: the step's geometry (obstacle poses).
        reference: (x_r (2,), o_r (M, 2), near (M,)) of the query.
        ego_reach: R_e = v_e N dt [m].
        dt: the step [s].

    Returns:
        The number of obstacles whose forward speed this step set to 0.
    """
    from stl_cbf.obstacle_motion import keeps_clear

    ego, frozen, near = reference
    v = dxu[0].tolist()
    stopped = []
    for i, is_near in enumerate(near):
        if not is_near or v[i] == 0.0:
            continue
        ox, oy = frozen[i]
        nx, ny = g.xs[i] + dt * v[i] * g.cs[i], g.ys[i] + dt * v[i] * g.sn[i]
        if not keeps_clear((nx - ox, ny - oy), frozen[i], ego, ego_reach):
            v[i] = 0.0
            stopped.append(i)
    cut = len(stopped)
    targets = [(g.xs[i], g.ys[i]) for i in stopped]
    while targets:
        tx, ty = targets.pop()
        for i in range(len(v)):
            if v[i] == 0.0:
                continue
            ox, oy = tx - g.xs[i], ty - g.ys[i]
            close = ox * ox + oy * oy < CASCADE_RADIUS * CASCADE_RADIUS
            if close and v[i] * (g.cs[i] * ox + g.sn[i] * oy) > 0.0:
                v[i] = 0.0
                cut += 1
                targets.append((g.xs[i], g.ys[i]))
    dxu[0] = v
    return cut


def wheel_scale(dxu: np.ndarray) -> np.ndarray:
    """All obstacles' commands scaled by ONE factor so every wheel is under the cap (ours).

    What: lambda in (0, 1] is the largest factor with (|v| + |omega| B / 2) / r <= ``WHEEL_MARGIN``
    x 12.5 rad/s for every obstacle (the faster wheel of a differential drive).

    Why: rps's unicycle certificate returns turn rates up to ~6 rad/s, beyond the wheels' 12.5
    rad/s, which rps clips per wheel and counts as actuator events. The certificate's rows
    A u <= b have b = gamma h^3 >= 0 and are linear in the commands, so lambda u still satisfies
    them (different factors per robot would not).

    Args:
        dxu: (2, M) commands.

    Returns:
        (2, M) the scaled commands (a new array).
    """
    wheel = WHEEL_RADIUS * MAX_WHEEL_VELOCITY * WHEEL_MARGIN  # [m/s] one wheel's rim speed
    half = BASE_LENGTH / 2.0
    v, w = dxu[0].tolist(), dxu[1].tolist()
    peak = max(abs(vi) + abs(wi) * half for vi, wi in zip(v, w, strict=True))
    scale = wheel / peak if peak > wheel else 1.0
    out = np.empty(dxu.shape)
    out[0] = v
    out[1] = w
    if scale != 1.0:
        out *= scale
    return out


def ego_static_path(env: MazeEnvironment, ego: Any, basing: bool) -> tuple[int, ...]:
    """The ego's shortest path (flat cell indices) to its goal set through the static maze.

    The same BFS as P_odot (path_distance.py) with no moving obstacle blocked: the cells the
    moving obstacles must leave for the ego's expert to find a path again (the yield rule).

    Args:
        env: the MazeEnvironment.
        ego: (>= 2,) ego position [m].
        basing: B (True: the home set H, else G).
    """
    pd_g, pd_h = path_distances(
        np.array([float(ego[0]), float(ego[1])]),
        (env.goal_cells, env.home_cells),
        blocked_static=env.static_blocked,
    )
    pd = pd_h if basing else pd_g
    return tuple(pd.path) if pd.feasible else ()
