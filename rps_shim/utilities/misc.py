"""Mirror of ``rps.utilities.misc`` (rps 2.1.0): pose generators, convergence checks, helpers.

Same names, keyword names, defaults, shapes and precondition messages as rps. Randomness comes
from the shim's generator (``rps_shim.seed``), not from ``random``/``np.random``.
"""

from __future__ import annotations

import random  # noqa: F401  (part of rps's `from rps.utilities.misc import *` surface)
from datetime import datetime

import numpy as np
from numpy.typing import NDArray

from rps_shim._errors import require
from rps_shim._rng import RpsStreams, get_rng
from rps_shim.robotarium_abc import ARobotarium

_CHARGER_SLOTS = 22  # 11 x positions on each of the two long walls


def determine_font_size(robotarium_instance: ARobotarium, font_height_meters: float) -> float:
    """Font size [pt] whose height on the figure is ``font_height_meters`` [m] of arena.

    Needs a figure (``show_figure=True``), as in rps (AttributeError otherwise).
    """
    fig = robotarium_instance._fig
    fig.canvas.draw()
    fig_h_px = fig.get_size_inches()[1] * fig.dpi
    arena_h = robotarium_instance.BOUNDARIES[3] - robotarium_instance.BOUNDARIES[2]
    return fig_h_px * (font_height_meters / arena_h)


def generate_initial_poses(N: int, width: float = 3.0, height: float = 1.0) -> NDArray[np.floating]:
    """N distinct charger poses: 11 evenly spaced x on each wall y = ±height/2, facing inwards.

    Returns:
        (3, N) poses ``[x; y; θ]`` (θ = π/2 on the lower wall, −π/2 on the upper one), in random
        order; ``np.array([])`` for N = 0. ValueError for N < 0 or N > 22 (as rps).
    """
    xs = np.linspace(-width / 2, width / 2, 11, endpoint=True)
    slots = [
        [x, y, np.pi / 2 if y < 0 else -np.pi / 2] for x in xs for y in (-height / 2, height / 2)
    ]
    if not 0 <= N <= _CHARGER_SLOTS:
        raise ValueError("Sample larger than population or is negative")
    if N == 0:
        return np.array([])
    rng = get_rng()
    if isinstance(rng, RpsStreams):  # rps: random.sample(slots, N) on stdlib random
        chosen = rng.stdlib.sample(range(_CHARGER_SLOTS), N)
    else:
        chosen = rng.choice(_CHARGER_SLOTS, size=N, replace=False)
    return np.array([slots[k] for k in chosen]).T


def _random_points(N, spacing, width, height, what):
    require(isinstance(N, int) and N > 0, "N must be a positive integer.")
    require(spacing > 0, "spacing must be positive.")
    require(width > 0 and height > 0, "width and height must be positive.")
    approx_max = int(np.floor((width * height) / (spacing**2)))
    require(
        approx_max >= N,
        f"Cannot fit {N} {what} with spacing {spacing:.2f} m into a {width:.2f} x {height:.2f} m "
        f"area. Approximate maximum: {approx_max}.",
    )
    rng = get_rng()
    accepted = np.empty((N, 2))
    count = 0
    max_attempts = 10000
    for _ in range(max_attempts):
        if count == N:
            break
        cx = (rng.random() - 0.5) * width
        cy = (rng.random() - 0.5) * height
        if count:
            ddx = accepted[:count, 0] - cx
            ddy = accepted[:count, 1] - cy
            if not np.all(np.sqrt(ddx * ddx + ddy * ddy) >= spacing):
                continue
        accepted[count] = cx, cy
        count += 1
    return accepted[:count], count, max_attempts


def generate_random_poses(N, spacing=0.5, width=3.0, height=1.8):
    """N random poses at least ``spacing`` [m] apart in a width × height rectangle at the origin.

    Rejection sampling (10 000 candidates at most); headings uniform in [−π, π).

    Returns:
        (3, N) poses ``[x; y; θ]``.
    """
    points, count, max_attempts = _random_points(N, spacing, width, height, "poses")
    require(
        count == N,
        f"Could not place {N} poses with spacing {spacing:.2f} m after {max_attempts} attempts. "
        "Try reducing N or Spacing.",
    )
    poses = np.zeros((3, N))
    poses[:2] = points.T
    poses[2] = get_rng().random(N) * 2 * np.pi - np.pi
    return poses


def generate_random_positions(N, spacing=0.5, width=3.0, height=1.8):
    """N random points at least ``spacing`` [m] apart in a width × height rectangle at the origin.

    Returns:
        (2, N) positions ``[x; y]``.
    """
    points, count, max_attempts = _random_points(N, spacing, width, height, "positions")
    require(
        count == N,
        f"Could not place {N} positions with spacing {spacing:.2f} m after {max_attempts} "
        "attempts. Try reducing N or spacing.",
    )
    return np.ascontiguousarray(points.T)


def create_at_pose(position_error=0.05, rotation_error=0.2):
    """Checker for "every robot within ``position_error`` [m] and ``rotation_error`` [rad]" (≤).

    Returns:
        ``check_at_pose(states (3, N), poses (3, N)) -> (done: bool, idxs: bool (N,))``.
    """

    def check_at_pose(states, poses):
        N = states.shape[1]
        require(
            states.shape[0] == 3, f"states must be 3xN. Got {states.shape[0]}x{states.shape[1]}."
        )
        require(poses.shape[0] == 3, f"poses must be 3xN. Got {poses.shape[0]}x{poses.shape[1]}.")
        require(
            poses.shape[1] == N,
            f"states and poses must have the same number of columns ({N} vs {poses.shape[1]}).",
        )
        dx = states[0] - poses[0]
        dy = states[1] - poses[1]
        heading_err = states[2] - poses[2]
        idxs = (np.sqrt(dx * dx + dy * dy) <= position_error) & (
            np.abs(np.arctan2(np.sin(heading_err), np.cos(heading_err))) <= rotation_error
        )
        return bool(np.all(idxs)), idxs

    return check_at_pose


def create_at_position(position_error=0.05):
    """Checker for "every robot within ``position_error`` [m] of its point" (≤).

    Returns:
        ``check_at_position(states (≥2, N), positions (2, N)) -> (done: bool, idxs: bool (N,))``.
    """

    def check_at_position(states, positions):
        N = states.shape[1]
        require(
            states.shape[0] >= 2,
            f"states must be at least 2xN. Got {states.shape[0]}x{states.shape[1]}.",
        )
        require(
            positions.shape[0] == 2,
            f"positions must be 2xN. Got {positions.shape[0]}x{positions.shape[1]}.",
        )
        require(
            positions.shape[1] == N,
            f"states and positions must have the same number of columns ({N} vs "
            f"{positions.shape[1]}).",
        )
        dx = states[0] - positions[0]
        dy = states[1] - positions[1]
        idxs = np.sqrt(dx * dx + dy * dy) <= position_error
        return bool(np.all(idxs)), idxs

    return check_at_position


def rotation_matrix(theta):
    """Planar rotations as homogeneous 3×3 matrices, one per angle.

    Args:
        theta: Scalar or array of angles [rad] (flattened).

    Returns:
        (3, 3, N) array, ``R[:, :, k] = [[cos, −sin, 0], [sin, cos, 0], [0, 0, 1]]``.
    """
    theta = np.atleast_1d(theta).flatten()
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((3, 3, len(theta)))
    R[0, 0] = c
    R[0, 1] = -s
    R[1, 0] = s
    R[1, 1] = c
    R[2, 2] = 1.0
    return R


def unique_filename(file_name):
    """``"{file_name}_{YYYY_MM_DD_HH_MM_SS}.npy"`` with the current local time."""
    return f"{file_name}_{datetime.now().strftime('%Y_%m_%d_%H_%M_%S')}.npy"
