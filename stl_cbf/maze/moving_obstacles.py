"""The 4 moving obstacles of Section V: real Robotarium robots driven between free cells.

Each obstacle (robot ids 1..4; the ego is robot 0) repeatedly picks a random target cell from its
own seeded ``np.random.Generator`` and follows the BFS path of cell centres to it through cells
free of static obstacles (4-connected, :func:`stl_cbf.maze.path_distance.bfs`), with a
saturated proportional single-integrator law, mapped to unicycle commands and made collision-free
by rps utilities that the CALLER injects (stl_cbf never imports rps), e.g.::

    si_to_uni = rps.utilities.transformations.create_si_to_uni_dynamics()
    barrier = rps.utilities.barrier_certificates.create_uni_barrier_certificate_with_boundary()
    obstacles = MovingObstacles(env, rng=np.random.default_rng(seed))
    dxu_obstacles = obstacles.commands(poses, barrier_fn=barrier, si_to_uni_fn=si_to_uni)  # (2, 4)

The barrier is called on the obstacles only, with the ego's position passed as an ``obstacles=``
point, so the obstacles also keep away from the ego (set ``ego_as_obstacle=False`` for a barrier
without that keyword).

Rule 4 (Section V) with the details the paper leaves open:

* an obstacle *halts* (nominal velocity 0) when its centre is within ``stop_radius`` = 0.2 m of
  the ego's centre, or would be after one more step at full speed (``lookahead``: it stops when
  ``d < stop_radius + speed * time_step``), so it never drives itself inside 0.2 m;
* it moves on only once the ego is ``resume_radius`` = 0.25 m away (0.05 m hysteresis, so it does
  not chatter on the 0.2 m circle);
* deadlock breaker: the ego may be holding because this very obstacle blocks its only path, and
  obstacles can jam each other in the barrier certificate. An obstacle that has moved less than
  2 cm in ``replan_after`` = 3 s re-plans to a new random target whose path does not start into a
  cell occupied by another robot, and, if the ego is within ``resume_radius``, whose first cell
  centre is farther from the ego and not behind it. A halted obstacle may then *retreat*: it
  moves only while its velocity does not point towards the ego (``v . (p - ego) >= 0``, checked
  along its actual heading), which never brings it closer;
* the barrier certificate still acts on halted obstacles (nominal 0), so a halted obstacle can be
  nudged away from a robot that approaches it, but the forward speed of a halted obstacle is
  zeroed whenever it would carry it towards the ego.

Default speed 0.1 m/s (half the ego's 0.2 m/s, like the paper's slower-moving obstacles); the
stress configurations use up to 0.2 m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment
from stl_cbf.maze.grid import CELL_CENTERS, NUM_CELLS, cell_indices_of
from stl_cbf.maze.path_distance import bfs, reconstruct_path

OBSTACLE_SPEED = 0.1  # [m/s] default moving-obstacle speed
STOP_RADIUS = 0.2  # [m] rule 4: halt within this distance of the ego (Section V)
RESUME_RADIUS = 0.25  # [m] move on once the ego is this far away (hysteresis)
REPLAN_AFTER = 3.0  # [s] stuck this long (halted or jammed): re-plan (retreat if halted)
STUCK_DISTANCE = 0.02  # [m] an obstacle that moved less than this since the last check is stuck
WAYPOINT_TOLERANCE = 0.05  # [m] a waypoint within this distance counts as reached
POSITION_GAIN = 1.0  # [1/s] proportional gain of the single-integrator law
TIME_STEP = 0.033  # [s] Robotarium step, one commands() call per step


class MovingObstacles:
    """Random-target waypoint followers with the rule-4 stop logic.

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

    Attributes:
        halted: (M,) bool, rule-4 state after the last :meth:`commands` call.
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
    ) -> None:
        if not isinstance(env, MazeEnvironment):
            raise ScenarioError(f"env={env!r}: expected a MazeEnvironment")
        if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
            rng = np.random.default_rng(int(rng))
        if not isinstance(rng, np.random.Generator):
            raise ScenarioError(f"rng={rng!r}: expected a numpy Generator or an int seed")
        if not (math.isfinite(speed) and 0 < speed <= 0.2 + 1e-12):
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

    @property
    def count(self) -> int:
        """Number of moving obstacles M."""
        return len(self.ids)

    def waypoints(self, i: int) -> np.ndarray:
        """(K, 2) remaining waypoint centres of obstacle ``i`` (0-based among the obstacles)."""
        path = self._paths[i]
        return CELL_CENTERS[path].copy() if path else np.zeros((0, 2))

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

        Updates ``halted``, the targets and the paths. Called by :meth:`commands`; call it
        directly only to drive the obstacles with your own mapping.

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
                self._retreat[i] = bool(self.halted[i])
                near = bool(d[i] < self.resume_radius)  # then the first step must lead away
                self._new_target(i, xy[i], ego if near else None, others)
                self._stuck_steps[i] = 0
            wp = self._waypoint(i, xy[i])
            v = self.gain * (wp - xy[i])
            norm = float(np.hypot(*v))
            if norm > self.speed:
                v *= self.speed / norm
            if self.halted[i]:
                v = self._retreat_velocity(v, poses[2, self.ids[i]], xy[i] - ego, i)
            out[:, i] = v
        return out

    def _retreat_velocity(self, v: np.ndarray, theta: float, away: np.ndarray, i: int):
        """A halted obstacle's nominal velocity: 0, or while retreating one that cannot approach.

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

    def commands(
        self,
        poses: np.ndarray,
        barrier_fn: Callable | None = None,
        si_to_uni_fn: Callable | None = None,
        *,
        ego_as_obstacle: bool = True,
    ) -> np.ndarray:
        """Unicycle commands (2, M) ``[v; omega]`` for the obstacles at this step.

        Args:
            poses: (3, N) poses of all robots [m, m, rad].
            barrier_fn: ``f(dxu (2, M), x (3, M)[, obstacles=(2, 1)]) -> (2, M)``, e.g. rps's
                ``create_uni_barrier_certificate_with_boundary()``; None: no barrier.
            si_to_uni_fn: ``f(dxi (2, M), x (3, M)) -> (2, M)``, e.g. rps's
                ``create_si_to_uni_dynamics()``. Required.
            ego_as_obstacle: pass the ego's position to ``barrier_fn`` as ``obstacles=``.

        Returns:
            (2, M) commands for the robots ``ids``, in that order.
        """
        if si_to_uni_fn is None or not callable(si_to_uni_fn):
            raise ScenarioError(
                "si_to_uni_fn is required: pass e.g. "
                "rps.utilities.transformations.create_si_to_uni_dynamics()"
            )
        if barrier_fn is not None and not callable(barrier_fn):
            raise ScenarioError(f"barrier_fn={barrier_fn!r} is not callable")
        dxi = self.nominal_velocities(poses)
        x = np.asarray(poses, dtype=float)[:, list(self.ids)]
        dxu = np.asarray(si_to_uni_fn(dxi, x), dtype=float)
        if barrier_fn is not None:
            if ego_as_obstacle:
                ego = np.asarray(poses, dtype=float)[:2, self.ego_index].reshape(2, 1)
                dxu = barrier_fn(dxu, x, obstacles=ego)
            else:
                dxu = barrier_fn(dxu, x)
        dxu = np.array(dxu, dtype=float)
        # a halted obstacle never drives towards the ego, not even when the barrier nudges it
        ego = np.asarray(poses, dtype=float)[:2, self.ego_index]
        for i in np.flatnonzero(self.halted):
            e = np.array([math.cos(x[2, i]), math.sin(x[2, i])])
            if dxu[0, i] * float(e @ (ego - x[:2, i])) > 0.0:
                dxu[0, i] = 0.0
        return dxu
