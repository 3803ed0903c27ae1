"""Mirror of ``rps.utilities.transformations`` (rps 2.1.0): single-integrator ↔ unicycle maps.

Every factory returns closures over 3×N poses ``[x; y; θ]`` [m, m, rad], 2×N single-integrator
velocities ``[ẋ; ẏ]`` [m/s] and 2×N unicycle commands ``[v; ω]`` [m/s, rad/s]. Same names, keyword
names, defaults, shapes and precondition messages as rps; the maths is vectorised over robots.
"""

from __future__ import annotations

import numpy as np

from rps_shim import _libm
from rps_shim._errors import require

_HALF_PI = np.pi / 2


def _dot(c, a, s, b):
    """``c·a + s·b`` per robot, with an exact zero always +0 (as rps's ``np.dot``).

    rps projects with ``np.dot``, whose sum starts from +0, so a zero command projects to +0 and
    ``atan2(+0, +0) = 0``. The plain sum of two products can be −0 (e.g. cos θ < 0 times +0),
    and ``atan2(±0, −0) = ±π`` would turn a zero command into a full-rate spin. Adding +0 maps
    −0 to +0 and leaves every other value unchanged.
    """
    out = c * a
    out += s * b
    out += 0.0
    return out


def _check_pair(a: np.ndarray, rows_a: int, name_a: str, b: np.ndarray, rows_b: int, name_b: str):
    M, N = a.shape
    M_b, N_b = b.shape
    require(rows_a == M, f"{name_a} must be {rows_a}xN. Got {M}x{N}.")
    require(M_b == rows_b, f"{name_b} must be {rows_b}xN. Got {M_b}x{N_b}.")
    require(
        N_b == N,
        f"{name_a} and {name_b} must have the same number of columns ({N} vs {N_b}).",
    )


def _check_gains(linear_velocity_gain, angular_velocity_limit) -> None:
    require(
        isinstance(linear_velocity_gain, (int, float)) and linear_velocity_gain > 0,
        "linear_velocity_gain must be a positive number.",
    )
    require(
        isinstance(angular_velocity_limit, (int, float)) and angular_velocity_limit >= 0,
        "angular_velocity_limit must be non-negative.",
    )


def create_si_to_uni_dynamics(linear_velocity_gain=1, angular_velocity_limit=np.pi):
    """Single-integrator velocities → unicycle commands (forward driving only).

    v = gain · (e_θ · ẋ), ω = limit · atan2(e_θ⊥ · ẋ, e_θ · ẋ) / (π/2), with e_θ the heading.

    Args:
        linear_velocity_gain: Positive gain on the projected speed.
        angular_velocity_limit: ω when the velocity is 90° off the heading [rad/s].

    Returns:
        ``si_to_uni(dxi (2, N), states (3, N)) -> dxu (2, N)``.
    """
    _check_gains(linear_velocity_gain, angular_velocity_limit)
    lvg = linear_velocity_gain
    scale = angular_velocity_limit / _HALF_PI

    def si_to_uni(dxi, states):
        _check_pair(dxi, 2, "dxi", states, 3, "states")
        # the C library's cos, sin, atan2 on every CPU: numpy's AVX512 kernels round otherwise
        c = _libm.cos(states[2])
        s = _libm.sin(states[2])
        along = _dot(c, dxi[0], s, dxi[1])
        across = _dot(c, dxi[1], -s, dxi[0])
        dxu = np.empty((2, dxi.shape[1]))
        dxu[0] = lvg * along
        dxu[1] = scale * _libm.arctan2(across, along)
        return dxu

    return si_to_uni


def create_si_to_uni_dynamics_with_backwards_motion(
    linear_velocity_gain=1, angular_velocity_limit=np.pi
):
    """Single-integrator velocities → unicycle commands, reversing when that turns less.

    A velocity within ±90° of the heading (open interval) is driven forwards; otherwise the
    effective heading is θ + π and the robot backs up: v = −gain · (e_h · ẋ),
    ω = limit · atan2(e_h⊥ · ẋ, gain · e_h · ẋ) / (π/2).

    Returns:
        ``si_to_uni(dxi (2, N), states (3, N)) -> dxu (2, N)``.
    """
    _check_gains(linear_velocity_gain, angular_velocity_limit)
    lvg = linear_velocity_gain
    scale = angular_velocity_limit / _HALF_PI

    def si_to_uni(dxi, states):
        _check_pair(dxi, 2, "dxi", states, 3, "states")
        angle = np.arctan2(dxi[1], dxi[0]) - states[2]
        angle = np.arctan2(np.sin(angle), np.cos(angle))
        forward = (angle > -_HALF_PI) & (angle < _HALF_PI)
        flipped = states[2] + np.pi
        h = np.where(forward, states[2], np.arctan2(np.sin(flipped), np.cos(flipped)))
        c = np.cos(h)
        s = np.sin(h)
        v = lvg * _dot(c, dxi[0], s, dxi[1])
        dxu = np.empty((2, dxi.shape[1]))
        dxu[1] = scale * np.arctan2(_dot(c, dxi[1], -s, dxi[0]), v)
        dxu[0] = np.where(forward, v, -v)
        return dxu

    return si_to_uni


def create_si_to_uni_mapping(projection_distance=0.05):
    """Near-identity map through a point ``projection_distance`` ahead of each robot.

    Args:
        projection_distance: Distance d of the projection point ahead of the axle centre [m].

    Returns:
        ``(si_to_uni(dxi (2, N), states (3, N)) -> dxu (2, N),
        uni_to_si(states (3, N)) -> xi (2, N))``
        with v = e_θ · ẋ, ω = (e_θ⊥ · ẋ) / d and xi = [x; y] + d [cos θ; sin θ].
    """
    require(
        isinstance(projection_distance, (int, float)) and projection_distance > 0,
        "projection_distance must be a positive number.",
    )
    d = projection_distance
    inv_d = 1 / d

    def si_to_uni(dxi, states):
        _check_pair(dxi, 2, "dxi", states, 3, "states")
        c = np.cos(states[2])
        s = np.sin(states[2])
        dxu = np.empty((2, dxi.shape[1]))
        dxu[0] = c * dxi[0] + s * dxi[1]
        dxu[1] = inv_d * (c * dxi[1] - s * dxi[0])
        return dxu

    def uni_to_si(states):
        require(
            states.shape[0] == 3, f"states must be 3xN. Got {states.shape[0]}x{states.shape[1]}."
        )
        xi = np.empty((2, states.shape[1]))
        xi[0] = states[0] + d * np.cos(states[2])
        xi[1] = states[1] + d * np.sin(states[2])
        return xi

    return si_to_uni, uni_to_si


def create_uni_to_si_mapping(projection_distance=0.05):
    """Inverse of ``create_si_to_uni_mapping``: unicycle commands → projection-point velocities.

    Returns:
        ``(uni_to_si(dxu (2, N), states (3, N)) -> dxi (2, N),
        si_to_uni(uni_states (3, N), si_states (2, N)) -> (2, N))`` with
        ẋ = R(θ) [v; d ω] and the axle centre = si_states − d [cos θ; sin θ].
    """
    require(
        isinstance(projection_distance, (int, float)) and projection_distance > 0,
        "projection_distance must be a positive number.",
    )
    d = projection_distance

    def uni_to_si(dxu, states):
        _check_pair(dxu, 2, "dxu", states, 3, "states")
        c = np.cos(states[2])
        s = np.sin(states[2])
        lateral = d * dxu[1]
        dxi = np.empty((2, dxu.shape[1]))
        dxi[0] = c * dxu[0] - s * lateral
        dxi[1] = s * dxu[0] + c * lateral
        return dxi

    def si_to_uni(uni_states, si_states):
        _check_pair(uni_states, 3, "uni_states", si_states, 2, "si_states")
        xy = np.empty((2, si_states.shape[1]))
        xy[0] = si_states[0] - d * np.cos(uni_states[2])
        xy[1] = si_states[1] - d * np.sin(uni_states[2])
        return xy

    return uni_to_si, si_to_uni
