"""The unicycle's Lyapunov tracking command u_v for a reference s(t) (paper Section V).

The paper ("Implementation") asks for a nominal input u_v such that V(t) = ||x(t) - s(t)||
(planar part) decays as dV/dt = -2 V; the CBF filter (Eq. (30)) then
projects u_v onto the input set U. A single integrator x_dot = d achieves it exactly with

    d = ds_xy/dt - lambda (x_xy - s_xy),  lambda = 2 [1/s]          (dV/dt = -lambda V)

The unicycle (Eq. (22): p_x_dot = v cos(theta), p_y_dot = v sin(theta),
theta_dot = omega) can only move along its heading h(theta) = (cos, sin), so d is realized as
far as the heading allows and the robot turns towards it (the form of rps's
``create_si_to_uni_dynamics``, with our gains):

    v     = h(theta)^T d                                             (the part of d along h)
    omega = k_theta * wrap(atan2(d_y, d_x) - theta) * min(1, ||d|| / d_ref)

so dV/dt = -lambda V holds EXACTLY whenever the robot heads along d (theta = atan2 d), and in
general dV/dt = e^T (h h^T d - ds_xy/dt) / V, e = x_xy - s_xy: the projection of d onto the
heading never increases V faster than the reference moves. When d points backwards the robot
backs up towards s while turning round at full rate (atan2 gives +-pi, never the zero turn rate
of a point-offset law at exact anti-alignment). As d -> 0 its direction is undefined, so the turn
rate blends over to the reference's own heading s_theta:

    omega = k_theta * (f wrap(atan2 d - theta) + (1 - f) wrap(s_theta - theta)),
    f = min(1, ||d|| / d_ref),

so a robot on a resting reference turns in place to s_theta (v = 0) and then gets
u_v = (0, 0) exactly. wrap maps an angle to [-pi, pi).

u_v is unbounded, as in the paper. Why this law: its Lyapunov function has the paper's exact rate
whenever the heading allows it, it needs no reference acceleration or curvature (a piecewise
linear demonstration's heading jumps at every waypoint), and it is a handful of scalar operations
(a maze campaign calls it ~1e5 times). A near-identity-diffeomorphism (point-offset) law gives
exact decay for a point ahead of the robot, but reverses indefinitely with zero turn rate when
the reference starts behind it.

Used by both scenarios (``stl_cbf.maze``: the ego; ``stl_cbf.patrol``: every robot); public API
(docs/scenarios.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError

__all__ = ["DEFAULT_D_REF", "DEFAULT_GAIN", "DEFAULT_HEADING_GAIN", "LyapunovTracker"]

#: Default Lyapunov decay rate lambda [1/s]: dV/dt = -2 V (Section V).
DEFAULT_GAIN = 2.0
#: Default heading gain k_theta [1/s] (the input box then limits omega to pi/4 rad/s).
DEFAULT_HEADING_GAIN = 4.0
#: Desired speeds ||d|| [m/s] below this fade the turn rate out (direction of d ill-defined).
DEFAULT_D_REF = 0.02


def _wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _pose_vector(name: str, value: Any) -> np.ndarray:
    """``value`` as a finite float vector of shape (3,), or a ScenarioError naming it."""
    try:
        raw = np.asarray(value)
        kind = raw.dtype.kind
        array = np.asarray(raw, dtype=float) if kind in "iuf" else None
    except (TypeError, ValueError):
        array = None
    if array is None:  # complex would lose its imaginary part, bool would read as 0/1
        raise ScenarioError(
            f"LyapunovTracker: {name} must be 3 numbers (p_x, p_y, theta) of a real dtype, got "
            f"{value!r}" + (f" (dtype {raw.dtype})" if isinstance(value, np.ndarray) else "")
        )
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ScenarioError(
            f"LyapunovTracker: {name} must be 3 finite numbers (p_x, p_y, theta), got "
            f"{value!r} (shape {array.shape}); pass one robot's pose, e.g. poses[:, i]"
        )
    return array


class LyapunovTracker:
    """The unicycle's Lyapunov tracking command u_v(x, s, ds/dt) (module docstring).

    dV/dt = -gain V for V = ||x_xy - s_xy|| whenever the heading points along
    d = ds_xy/dt - gain (x_xy - s_xy) (Section V, "Implementation"), for the unicycle of
    Eq. (22).

    Args:
        gain: decay rate lambda > 0 [1/s] (paper: 2).
        heading_gain: k_theta > 0 [1/s], turn rate per radian of heading error.
        d_ref: speed ||d|| [m/s] below which the turn rate fades over to the reference's
            heading (> 0).

    Raises:
        ScenarioError: if a parameter is not a finite number > 0 (booleans are refused).

    Example:
        >>> LyapunovTracker().command((0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.0, 0.0, 0.0))
        (0.2, 0.0)
    """

    def __init__(
        self,
        gain: float = DEFAULT_GAIN,
        heading_gain: float = DEFAULT_HEADING_GAIN,
        d_ref: float = DEFAULT_D_REF,
    ) -> None:
        for name, value in (("gain", gain), ("heading_gain", heading_gain), ("d_ref", d_ref)):
            if not (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0
            ):
                raise ScenarioError(
                    f"LyapunovTracker {name} must be a finite number > 0, got {value!r}"
                )
        self.gain = float(gain)
        self.heading_gain = float(heading_gain)
        self.d_ref = float(d_ref)

    def __repr__(self) -> str:
        return (
            f"LyapunovTracker(gain={self.gain}, heading_gain={self.heading_gain}, "
            f"d_ref={self.d_ref})"
        )

    def desired_velocity(self, x: Any, s: Any, s_dot: Any) -> tuple[float, float]:
        """d = ds_xy/dt - gain (x_xy - s_xy) [m/s], the single-integrator Lyapunov input.

        Args:
            x: (3,) pose [p_x, p_y, theta] (only p_x, p_y are read).
            s: (3,) reference s(t) (only its position is read).
            s_dot: (3,) ds/dt (only its position part is read).

        Returns:
            (d_x, d_y).

        Unchecked (a fast path, like :meth:`command`): a wrong shape or type raises whatever
        ``float()`` or indexing raises, and a NaN passes through.
        """
        lam = self.gain
        return (
            float(s_dot[0]) - lam * (float(x[0]) - float(s[0])),
            float(s_dot[1]) - lam * (float(x[1]) - float(s[1])),
        )

    def command(self, x: Any, s: Any, s_dot: Any) -> tuple[float, float]:
        """The tracking input u_v = (v [m/s], omega [rad/s]), unbounded (the fast path).

        Reads three numbers of each argument and checks nothing (a control loop calls it every
        step); :meth:`__call__` is the same law with its input checked.

        Args:
            x: (3,) pose [p_x, p_y, theta] (rps's ``get_poses()[:, i]``).
            s: (3,) reference s(t) = [w_x, w_y, heading] ("Expert Signal Construction").
            s_dot: (3,) its time derivative; only the first two entries are used.

        Returns:
            (v, omega), unbounded.
        """
        lam = self.gain
        th = float(x[2])
        dx = float(s_dot[0]) - lam * (float(x[0]) - float(s[0]))
        dy = float(s_dot[1]) - lam * (float(x[1]) - float(s[1]))
        c, sn = math.cos(th), math.sin(th)
        v = c * dx + sn * dy
        speed = math.hypot(dx, dy)
        if speed >= self.d_ref:
            return v, self.heading_gain * _wrap(math.atan2(dy, dx) - th)
        fade = speed / self.d_ref
        rest = _wrap(float(s[2]) - th)
        if speed == 0.0:
            return v, self.heading_gain * rest
        return v, self.heading_gain * (fade * _wrap(math.atan2(dy, dx) - th) + (1 - fade) * rest)

    @staticmethod
    def lyapunov(x: Any, s: Any) -> float:
        """V = ||x_xy - s_xy|| [m] (Section V), for (3,) pose x and (3,) reference s.

        Unchecked (a fast path, like :meth:`command`): only ``x[0], x[1], s[0], s[1]`` are read.
        """
        return math.hypot(float(x[0]) - float(s[0]), float(x[1]) - float(s[1]))

    def __call__(self, x: Any, s: Any, s_dot: Any) -> np.ndarray:
        """:meth:`command` with its input checked; returns the (2,) array [v, omega].

        Args:
            x: (3,) pose [p_x, p_y, theta].
            s: (3,) reference s(t).
            s_dot: (3,) ds/dt.

        Raises:
            ScenarioError: if an argument is not 3 finite real numbers (bool and complex
                arrays and strings are refused, not converted).
        """
        x, s, s_dot = (_pose_vector(n, a) for n, a in (("x", x), ("s", s), ("s_dot", s_dot)))
        v, omega = self.command(x, s, s_dot)
        return np.array([v, omega])
