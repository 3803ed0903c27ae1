"""The ego's Lyapunov tracking input u_v for the expert reference s(t) (Section V).

The paper ("Implementation") asks for u_v such that V(t) = ||x(t) - s(t)|| decays as
dV/dt = -2 V. For the unicycle (Eq. (eq:unicyle_model)) this is not achievable exactly: the centre
can only move along its heading, so d/dt (p - s) has rank one in u. We use the standard
near-identity diffeomorphism instead and make the decay exact for a point l = ``offset`` ahead:

    p(x)  = [p_x + l cos(theta), p_y + l sin(theta)]                  (the tracked point)
    p*(s) = [s_x + l cos(s_theta), s_y + l sin(s_theta)]              (the same point on s)
    dp/dt = M(theta) u,  M(theta) = [[cos(theta), -l sin(theta)],
                                     [sin(theta),  l cos(theta)]],  det M = l > 0
    u_v   = M(theta)^{-1} (ds_xy/dt - lambda (p - p*)),  lambda = 2 [1/s]

so e = p - p* obeys de/dt = -lambda e whenever s_theta is constant (it is piecewise constant for
the expert's piecewise-linear waypoint signal), i.e. V_p = ||e|| has dV_p/dt = -2 V_p exactly,
and ||x_xy - s_xy|| <= V_p + l ||h(theta) - h(s_theta)|| (h = unit heading vector). The
reference's heading rate is not fed forward (it is a sum of impulses at the waypoints); the
feedback absorbs the jump of p* at a corner. When the reference is at rest (||ds_xy/dt|| below
``rest_speed``) its heading is undefined, so p* uses the robot's own heading: a robot sitting on
a resting reference gets u_v = 0.

u_v is unbounded, as in the paper: the CBF filter (Eq. (eq:example_controller)) then projects onto
the input set U. Why this law rather than e.g. a Kanayama-type tracking law: its Lyapunov function
decays at exactly the paper's rate 2, it needs no reference acceleration or curvature, and it is a
handful of scalar operations (the loop runs ~1e5 times per campaign).
"""

from __future__ import annotations

import math

import numpy as np

from stl_cbf.errors import ScenarioError

#: Default look-ahead distance l of the tracked point [m].
DEFAULT_OFFSET = 0.1
#: Default Lyapunov decay rate lambda [1/s]: dV/dt = -2 V (Section V).
DEFAULT_GAIN = 2.0
#: Below this reference speed [m/s] the reference is treated as at rest (heading undefined).
REST_SPEED = 1e-6


class LyapunovTracker:
    """u_v(x, s, ds/dt) for the unicycle: exact dV/dt = -gain * V for the point ``offset`` ahead.

    Args:
        gain: decay rate lambda > 0 [1/s] (paper: 2).
        offset: look-ahead distance l > 0 [m] of the tracked point.
        rest_speed: reference speeds [m/s] below this count as "at rest" (see module docstring).
    """

    def __init__(
        self,
        gain: float = DEFAULT_GAIN,
        offset: float = DEFAULT_OFFSET,
        rest_speed: float = REST_SPEED,
    ) -> None:
        for name, value in (("gain", gain), ("offset", offset), ("rest_speed", rest_speed)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ScenarioError(
                    f"LyapunovTracker {name} must be a finite number > 0, got {value!r}"
                )
        self.gain = float(gain)
        self.offset = float(offset)
        self.rest_speed = float(rest_speed)

    def __repr__(self) -> str:
        return f"LyapunovTracker(gain={self.gain}, offset={self.offset})"

    def command(
        self, x: np.ndarray | tuple, s: np.ndarray | tuple, s_dot: np.ndarray | tuple
    ) -> tuple[float, float]:
        """The tracking input u_v = (v [m/s], omega [rad/s]) (scalar fast path).

        Args:
            x: (3,) ego state [p_x, p_y, theta].
            s: (3,) reference s(t) = [w_x, w_y, heading] (Eq. of "Expert Signal Construction").
            s_dot: (3,) its time derivative; only the first two entries are used.

        Returns:
            (v, omega), unbounded.
        """
        px, py, th = float(x[0]), float(x[1]), float(x[2])
        sx, sy, sth = float(s[0]), float(s[1]), float(s[2])
        vx, vy = float(s_dot[0]), float(s_dot[1])
        ell, lam = self.offset, self.gain
        c, sn = math.cos(th), math.sin(th)
        if math.hypot(vx, vy) < self.rest_speed:
            cs, ss = c, sn  # resting reference: its heading is undefined, use the robot's own
        else:
            cs, ss = math.cos(sth), math.sin(sth)
        ex = (px + ell * c) - (sx + ell * cs)
        ey = (py + ell * sn) - (sy + ell * ss)
        ax = vx - lam * ex  # desired dp/dt
        ay = vy - lam * ey
        # M(theta)^{-1} = [[cos, sin], [-sin / l, cos / l]]
        v = c * ax + sn * ay
        omega = (c * ay - sn * ax) / ell
        return v, omega

    def lyapunov(self, x: np.ndarray, s: np.ndarray, s_dot: np.ndarray) -> float:
        """V_p = ||p(x) - p*(s)|| [m], the function whose decay rate is exactly ``gain``."""
        th = float(x[2])
        resting = math.hypot(float(s_dot[0]), float(s_dot[1])) < self.rest_speed
        sth = th if resting else float(s[2])
        ex = float(x[0]) + self.offset * math.cos(th) - float(s[0]) - self.offset * math.cos(sth)
        ey = float(x[1]) + self.offset * math.sin(th) - float(s[1]) - self.offset * math.sin(sth)
        return math.hypot(ex, ey)

    def __call__(self, x: np.ndarray, s: np.ndarray, s_dot: np.ndarray) -> np.ndarray:
        """Same as ``command`` but returns a (2,) array."""
        v, omega = self.command(x, s, s_dot)
        return np.array([v, omega])
