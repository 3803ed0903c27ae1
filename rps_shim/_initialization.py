"""The initialization drive of ``Robotarium.initialize`` (shim-internal), fast and faithful.

rps 2.1.0's routine, step for step: each iteration reads the poses, calls the hybrid pose
controller for all robots, runs the deadlock breaker on the robots it scans, filters with
``create_uni_barrier_certificate()`` and steps; it stops when the poses read at the start of the
last iteration are all within 5 cm / 0.2 rad. Two rps quirks are kept because they shape the
trajectories:

* the scan skips ids 0 and/or 1: rps picks the robots with ``~np.isin(ids, done_flags)``, and
  ``np.isin`` compares the ids with the booleans (False == 0 present ⇔ some robot not done,
  True == 1 present ⇔ some robot done);
* the breaker calls the same controller closure with one robot, which resets the closure's
  approach state (it is kept per call size), so the single-robot calls share one flag and the
  next all-robot call starts from all-ones again.

``HybridReplica`` reproduces the closure's state handling exactly; its one-robot calls are plain
Python floats (the breaker makes up to N of them per step), its all-robot call is the shim's
vectorised kernel.
"""

from __future__ import annotations

import math

import numpy as np

from rps_shim.utilities.controllers import _hybrid_kernel

_HALF_PI = math.pi / 2


class HybridReplica:
    """``create_pose_controller_hybrid(**gains)`` with the closure's state handling exposed."""

    def __init__(self, gains: tuple) -> None:
        self.gains = gains
        self.state = np.array([])  # the closure's internal approach state

    def all(self, states: np.ndarray, poses: np.ndarray) -> np.ndarray:
        if self.state.shape[0] != states.shape[1]:
            self.state = np.ones(states.shape[1])
        return _hybrid_kernel(states, poses, self.state, self.gains)

    def one(self, state, pose) -> tuple[float, float]:
        """The closure called on one robot: state (x, y, θ), pose (x, y, θ) → (v, ω)."""
        if self.state.shape[0] != 1:
            self.state = np.ones(1)
        lvg, avl, limit, approach_threshold, position_error, rotation_error = self.gains
        dx = pose[0] - state[0]
        dy = pose[1] - state[1]
        dist = math.sqrt(dx * dx + dy * dy)
        err = pose[2] - state[2]
        heading_err = math.atan2(math.sin(err), math.cos(err))
        if self.state[0] != 0 and dist > approach_threshold:
            if dist > limit:
                dx = limit * dx / dist
                dy = limit * dy / dist
            c = math.cos(state[2])
            s = math.sin(state[2])
            along = c * dx + s * dy
            return lvg * along, (avl / _HALF_PI) * math.atan2(c * dy - s * dx, along)
        if abs(heading_err) > rotation_error:
            self.state[0] = 1.0 if dist > position_error else 0.0
            return 0.0, 2 * heading_err
        return 0.0, 0.0


def drive(
    robotarium, initial_conditions: np.ndarray, controller, barrier, rng, max_steps=None
) -> None:
    """Run rps's initialization loop on ``robotarium`` (3, N) → ``initial_conditions``.

    ``max_steps`` (None: no cap, rps's behaviour) ends a loop that has not converged after that
    many steps with a RuntimeError naming the robots still away from their pose.
    """
    r = robotarium
    N = r.number_of_robots
    bounds = r.BOUNDARIES
    hybrid = HybridReplica(controller._gains)
    goal = np.asarray(initial_conditions, dtype=float)
    goal_list = goal.T.tolist()
    ids = np.arange(N)

    def random_waypoint(pose):
        def between(low, high):  # rps: np.random.uniform(low, high); low may exceed high
            return low + (high - low) * rng.random()

        return [
            between(min(pose[0] + 0.25, bounds[1]), max(pose[0] - 0.25, bounds[0])),
            between(min(pose[1] + 0.25, bounds[3]), max(pose[1] - 0.25, bounds[2])),
            between(-np.pi, np.pi),
        ]

    def done_flags(x):
        dx = x[0] - goal[0]
        dy = x[1] - goal[1]
        err = x[2] - goal[2]
        return (np.sqrt(dx * dx + dy * dy) <= 0.05) & (
            np.abs(np.arctan2(np.sin(err), np.cos(err))) <= 0.2
        )

    # rps: waypoints = generate_random_poses(N, spacing=0.4, width=2.75, height=1.75)
    from rps_shim.utilities.misc import generate_random_poses

    waypoints = generate_random_poses(N, spacing=0.4, width=2.75, height=1.75).T.tolist()
    x = r.get_poses()
    step = 0
    deadlock_steps = 5 * 30
    deadlock_epsilon = 0.1
    timers = [0] * N
    last = x.T.tolist()  # last_deadlock_poses, per robot
    waypointing = [False] * N

    r.step()
    flags = done_flags(x)
    while not flags.all():
        x = r.get_poses()
        dxu = hybrid.all(x, goal)
        flags = done_flags(x)
        skipped = set()
        if not flags.all():
            skipped.add(0)
        if flags.any():
            skipped.add(1)
        poses = x.T.tolist()
        for i in range(N):
            if i in skipped:
                continue
            pose = poses[i]
            gap = math.sqrt((last[i][0] - pose[0]) ** 2 + (last[i][1] - pose[1]) ** 2)
            if waypointing[i]:
                dxu[:, i] = hybrid.one(pose, waypoints[i])
                if gap > 0.1:
                    waypointing[i] = False
                elif step - timers[i] > deadlock_steps:
                    waypoints[i] = random_waypoint(pose)
                    timers[i] = step
            elif step - timers[i] > deadlock_steps and gap < deadlock_epsilon:
                waypointing[i] = True
                waypoints[i] = random_waypoint(pose)
                timers[i] = step
            elif gap > deadlock_epsilon or math.hypot(*hybrid.one(pose, goal_list[i])) <= 0.1:
                timers[i] = step
                last[i] = list(pose)
        step += 1
        if max_steps is not None and step > max_steps:
            away = [int(i) for i in np.flatnonzero(~flags)]
            raise RuntimeError(
                f"initialization did not converge in {max_steps} steps under the hardware-like "
                f"mode: robot(s) {away} never came within 5 cm / 0.2 rad of their initial "
                "condition; lower the noise, lag or dead zones (docs/hardware_like.md)"
            )
        r.set_velocities(ids, barrier(dxu, x))
        r.step()
