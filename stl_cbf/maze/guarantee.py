"""The guarantee stage in the maze (docs/guarantee.md §4): the held step and the trackable switch.

Two of the three switches of ``parameters.GUARANTEE`` live here (the third,
``obstacles_keep_clear``, is :func:`stl_cbf.maze.moving_obstacles.keep_clear`):

* :func:`held_step_command` (``TrialParameters.held_step``): the filtered command projected onto
  the exact set of commands whose held rps step keeps h(x_{k+1}) >= (1 - alpha dt) h(x_k)
  (``stl_cbf.held_step``, docs/guarantee.md §1); on an empty set the same with level 0, then
  the command of U that maximizes h(x_{k+1}).
* :class:`TrackableSwitch` (``TrialParameters.trackable_switch``): at each query the first
  candidate tube that is trackable from the current state (§2.4: ``trackability_bound``), in the
  order new expert, re-timed expert (turn first at U's full rate), held tube at x0 (rho = 0,
  always trackable; §2.5). Then at every held step the state is kept *certified*: the proposed
  command is sent if it is in the held-step set and the bound, recomputed from the state it
  leads to for the steps left until the next query, still holds; otherwise the proof's own
  turn-then-track command is sent, which by §2.3-2.4 keeps the state certified. So the set of
  §1 is non-empty at every step and h >= 0 at every post-step state, whatever the tracker does.

The tube in force is never continued past a query (§2.5's candidate 3): in the maze its 0.5 s
window cannot cover a second period from a state 7-8 steps old (0.264 s + 0.264 s > 0.5 s), and
its frozen obstacles would be a period old, outside §3.3's keep-clear reach.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from stl_cbf.held_step import HeldStep, HeldStepCBF, HeldStepSet, HeldStepStatus
from stl_cbf.trackability import expert_motion, hold_steps, trackability_bound, turn_then_track


class TubeCandidate(enum.IntEnum):
    """Which candidate of §2.5 a query installed (record field ``candidate``)."""

    #: no tube: even the held tube is not available (OA(x0) < 0); the ego holds, v = omega = 0
    NONE = 0
    #: the new expert (after keep_course / turn_first)
    NEW = 1
    #: the new expert re-timed to hold while the ego turns at U's full rate (turn_first)
    RETIMED = 2
    #: the held tube at x0: s = x0, rho = 0 (h = 0 at x0; the set is {v = 0} x all omega)
    HELD = 4


def held_step_command(
    stage: HeldStepCBF, tube: Any, pose: Sequence[float], tau: float, u: Sequence[float]
) -> tuple[tuple[float, float], HeldStepStatus]:
    """The ``held_step`` switch: the command of the held-step set nearest ``u``.

    Args:
        stage: the ``HeldStepCBF`` (U with the wheel cap, alpha).
        tube: the ``ExpertTube`` in force.
        pose: (3,) x_k [m, m, rad].
        tau: tube time of x_k [s].
        u: (2,) the filtered command (v, omega).

    Returns:
        ((v, omega), status): the command to send and the status of the projection at the level
        (1 - alpha dt) h_k. On EMPTY the command keeps h(x_{k+1}) >= 0 if some command of U can
        (the same set at level 0), else it maximizes h(x_{k+1}) (best effort).
    """
    held = stage.admissible_set(tube, pose, tau)
    result = held.project(u)
    if result.status is HeldStepStatus.EMPTY:
        floor = HeldStepSet(
            pose,
            tube.reference(tau + stage.held_step.dt)[0],
            tube.rho,
            0.0,
            stage.input_set,
            stage.held_step,
            lipschitz=tube.lipschitz,
            Q=tube.Q,
        )
        result = replace(floor.project(u), status=HeldStepStatus.EMPTY)
    return (float(result.u[0]), float(result.u[1])), result.status


@dataclass
class Certificate:
    """What keeps one tube trackable until the next query (§2.4), updated at each step.

    Attributes:
        rho: the tube's radius [m].
        direction: psi, the expert's direction (A1) [rad].
        hold: the centre holds until this tube time [s].
        bend: (A1)'s bend [rad].
        speed: sigma, the centre's largest speed [m/s].
        steps: N, held steps until the next query.
        step: held steps taken under the tube so far.
        turn_rate: the policy's turn rate the current state is certified with [rad/s].
        min_radius: rho_min at the query [m].
    """

    rho: float
    direction: float
    hold: float
    bend: float
    speed: float
    steps: int
    step: int
    turn_rate: float
    min_radius: float


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class TrackableSwitch:
    """The ``trackable_switch``: the candidate walk at queries and the per-step certificate.

    Args:
        stage: the ``HeldStepCBF`` whose U, alpha and held step the bound uses.
        period: the re-query period [s] (0.25).
        lipschitz: L (1 in the maze).
    """

    def __init__(self, stage: HeldStepCBF, period: float, lipschitz: float = 1.0) -> None:
        self.stage = stage
        self.input_set = stage.input_set
        self.held_step: HeldStep = stage.held_step
        self.dt = self.held_step.dt
        self.period = float(period)
        self.steps = hold_steps(self.period, self.dt)
        self.lipschitz = float(lipschitz)

    def _bound(self, rho, delta, *, steps, hold, bend, speed, offset, turn_rate=None):
        return trackability_bound(
            rho,
            delta,
            input_set=self.input_set,
            expert_speed=speed,
            dt=self.dt,
            period=steps * self.dt,
            alpha=self.stage.alpha,
            lipschitz=self.lipschitz,
            hold=hold,
            bend=bend,
            offset=offset,
            turn_rate=turn_rate,
        )

    def certify(self, values: np.ndarray, dt: float, rho: float, pose: Sequence[float]):
        """The certificate of a candidate tube at the query, or None if it is not trackable.

        Args:
            values: (T, 3) the candidate's expert samples (values[0] = x0).
            dt: their period [s].
            rho: its radius rho(s, 0) [m] (< 0: None).
            pose: (3,) the ego's pose at the query.

        Returns:
            a :class:`Certificate` (step 0) or None.
        """
        if not rho >= 0.0:
            return None
        motion = expert_motion(values, dt, self.steps * self.dt)
        theta = float(pose[2])
        direction = theta if motion.direction is None else motion.direction
        offset = math.hypot(float(pose[0]) - values[0, 0], float(pose[1]) - values[0, 1])
        bound = self._bound(
            rho,
            _wrap(direction - theta),
            steps=self.steps,
            hold=motion.hold,
            bend=motion.bend,
            speed=motion.speed,
            offset=offset,
        )
        if not bound.trackable:
            return None
        return Certificate(
            rho=float(rho),
            direction=direction,
            hold=motion.hold,
            bend=motion.bend,
            speed=motion.speed,
            steps=self.steps,
            step=0,
            turn_rate=bound.turn_rate,
            min_radius=bound.min_radius,
        )

    def command(
        self, cert: Certificate, tube: Any, pose: Sequence[float], tau: float, u: Sequence[float]
    ) -> tuple[tuple[float, float], bool]:
        """The command of one held step that keeps the state certified; advances ``cert``.

        Args:
            cert: the tube's certificate (updated in place).
            tube: the ``ExpertTube`` in force.
            pose: (3,) x_k.
            tau: tube time of x_k [s].
            u: (2,) the proposed command (after the filter and the held step).

        Returns:
            ((v, omega), fallback): the command and whether it is the proof's turn-then-track
            command (the proposed one would have left the certified states).
        """
        left = cert.steps - cert.step - 1  # held steps after this one until the next query
        cert.step += 1
        s_next = tube.reference(tau + self.dt)[0]
        held = self.stage.admissible_set(tube, pose, tau)
        # h exactly (a tolerance on h admits h(x_{k+1}) < 0 near rho = 0); U to 1e-12: a command
        # the filter projected onto U's wheel edge is there only to rounding
        ok = self.input_set.contains(u, 1e-12) and held.h_next(u) >= held.level
        rate = cert.turn_rate
        if ok and left >= 1:
            x1 = self.held_step.next_pose(pose, u)
            state = {
                "steps": left,
                "hold": max(cert.hold - (tau + self.dt), 0.0),
                "bend": cert.bend,
                "speed": cert.speed,
                "offset": math.hypot(float(x1[0]) - s_next[0], float(x1[1]) - s_next[1]),
            }
            delta = _wrap(cert.direction - float(x1[2]))
            # the current turn rate first (one rate: 17 times cheaper), then every rate
            bound = self._bound(cert.rho, delta, turn_rate=rate, **state)
            if not bound.trackable:
                bound = self._bound(cert.rho, delta, **state)
            ok, rate = bound.trackable, bound.turn_rate
        if ok:
            cert.turn_rate = rate
            return (float(u[0]), float(u[1])), False
        v, w = turn_then_track(
            pose, s_next, cert.direction, cert.turn_rate, self.input_set, self.dt
        )
        return (float(v), float(w)), True
