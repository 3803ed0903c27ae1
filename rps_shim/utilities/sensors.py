"""Mirror of ``rps.utilities.sensors`` (rps 2.1.0): the 7 time-of-flight distance sensors.

Same names, keyword names, shapes and model as rps 2.1.0, vectorised over robots × sensors ×
targets. Each sensor j of robot i sits at the body-frame point ``orientation[:2, j]`` with the
body-frame heading ``orientation[2, j]`` and casts one ray of length ``distance_sensor_range``.
The true reading is the nearest hit along the ray:

* a line segment ``obstacles[k]`` = (start, end), hit where the ray parameter t and the segment
  parameter u are both in [0, 1] (rays parallel to a segment, |ray × seg| < 1e-10, never hit);
* another robot, a disc of diameter ``robot_diameter`` centred ``robot_center_offset`` ahead of
  its axle, hit at (projection − half chord) when the disc's centre projects onto the ray within
  its length, the perpendicular distance is ≤ the radius and the hit is not behind the sensor.
  In ``simulate_distance_sensors`` the casting robot's own sensors are also placed relative to its
  offset centre, as rps does.

Noise, per reading with a true hit closer than the range: dropout with probability
``distance_sensor_dropout_prob`` (→ −1), else an outlier with probability
``distance_sensor_outlier_prob`` (→ uniform in [0, range)), else the true distance plus Gaussian
noise of standard deviation ``distance_sensor_error`` × distance, clipped to [0, range]. No hit
within range → −1. Random numbers come from the shim's generator (``rps_shim.get_rng()``, or the
calling Robotarium's own); rps draws the same distributions from ``np.random``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rps_shim._rng import RpsStreams, get_rng

_PARALLEL = 1e-10  # |ray × segment| below this: parallel, no hit (rps's threshold)


def _rays(poses: np.ndarray, orientation: np.ndarray, reach: float):
    """Start points (2, S, N) and ray vectors (2, S, N) of every sensor of every robot."""
    c = np.cos(poses[2])
    s = np.sin(poses[2])
    bx, by, heading = orientation[0][:, None], orientation[1][:, None], orientation[2][:, None]
    start = np.stack((c * bx - s * by + poses[0], s * bx + c * by + poses[1]))
    angle = poses[2] + heading
    ray = reach * np.stack((np.cos(angle), np.sin(angle)))
    return start, ray


def _segment_hits(start, ray, obstacles, reach: float) -> np.ndarray:
    """Nearest segment hit distance (S, N) along each ray; ``reach`` where none."""
    best = np.full(start.shape[1:], float(reach))
    if obstacles is None or obstacles.size == 0:
        return best
    for (ax, ay), (ex, ey) in obstacles.tolist():
        sx, sy = ex - ax, ey - ay
        cross = ray[0] * sy - ray[1] * sx
        with np.errstate(divide="ignore", invalid="ignore"):
            qx, qy = ax - start[0], ay - start[1]
            t = (qx * sy - qy * sx) / cross
            u = (qx * ray[1] - qy * ray[0]) / cross
            distance = np.hypot(t * ray[0], t * ray[1])
        hit = (np.abs(cross) >= _PARALLEL) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        np.minimum(best, np.where(hit, distance, np.inf), out=best)
    return best


def _robot_hits(start, ray, centres, diameter: float, reach: float) -> np.ndarray:
    """Nearest hit (S, N) on the other robots' discs (centres (2, N)); ``reach`` where none."""
    S, N = start.shape[1:]
    best = np.full((S, N), float(reach))
    if N < 2:
        return best
    length = np.hypot(ray[0], ray[1])  # (S, N)
    ux, uy = ray[0] / length, ray[1] / length
    # to[m]: from every sensor start to robot m's centre, (2, S, N, M)
    tx = centres[0][None, None, :] - start[0][..., None]
    ty = centres[1][None, None, :] - start[1][..., None]
    proj = tx * ux[..., None] + ty * uy[..., None]
    px = start[0][..., None] + proj * ux[..., None] - centres[0][None, None, :]
    py = start[1][..., None] + proj * uy[..., None] - centres[1][None, None, :]
    perp = np.hypot(px, py)
    radius = diameter / 2
    within = (proj >= 0) & (proj <= length[..., None]) & (perp <= radius)
    half_chord = np.sqrt(np.maximum(radius * radius - perp * perp, 0.0))
    distance = proj - half_chord
    hit = within & (distance >= 0)
    hit[:, np.arange(N), np.arange(N)] = False  # a robot does not see itself
    np.minimum(best, np.where(hit, distance, np.inf).min(axis=2), out=best)
    return best


def _noisy(true: np.ndarray, reach, error, dropout, outlier, rng) -> np.ndarray:
    """rps's reading model on the true distances (S, N): −1 for no hit or a dropout, a uniform
    outlier, else Gaussian noise ∝ distance, clipped to [0, reach]."""
    readings = np.full(true.shape, -1.0)
    if isinstance(rng, RpsStreams):
        return _noisy_in_rps_order(true, readings, reach, error, dropout, outlier, rng)
    detected = np.flatnonzero(true < reach)
    if detected.size == 0:
        return readings
    d = true.reshape(-1)[detected]
    u_dropout = rng.random(d.size)
    u_outlier = rng.random(d.size)
    spread = rng.uniform(0.0, reach, d.size)
    noise = rng.standard_normal(d.size)
    value = np.clip(d + error * d * noise, 0.0, reach)
    value = np.where(u_outlier < outlier, spread, value)
    value = np.where(u_dropout < dropout, -1.0, value)
    readings.reshape(-1)[detected] = value
    return readings


def _noisy_in_rps_order(true, readings, reach, error, dropout, outlier, rng) -> np.ndarray:
    """``_noisy`` drawing as rps does: reading by reading, robot-major, and only the numbers a
    reading needs (dropout test; outlier test if not dropped; then the outlier or the noise)."""
    S, N = true.shape
    for i in range(N):
        for j in range(S):
            d = true[j, i]
            if not d < reach:
                continue
            if rng.rand() < dropout:
                continue  # -1
            if rng.rand() < outlier:
                readings[j, i] = rng.uniform(0, reach)
            else:
                readings[j, i] = np.clip(d + error * d * rng.randn(), 0, reach)
    return readings


def simulate_distance_sensors_without_robots(
    poses: NDArray[np.floating],
    obstacles: NDArray[np.floating],
    distance_sensors_orientation: NDArray[np.floating],
    distance_sensor_range: float,
    distance_sensor_error: float,
    distance_sensor_dropout_prob: float,
    distance_sensor_outlier_prob: float,
) -> NDArray[np.floating]:
    """Readings of the sensors against the line-segment obstacles only (no robots, no offset).

    Args:
        poses: (3, N) poses ``[x; y; θ]`` [m, m, rad].
        obstacles: (M, 2, 2) segments (start, end) [m], or None.
        distance_sensors_orientation: (3, S) body-frame x, y [m] and heading [rad] per sensor.
        distance_sensor_range: Ray length [m].
        distance_sensor_error: Fractional standard deviation of the noise.
        distance_sensor_dropout_prob: Probability that a hit reads −1.
        distance_sensor_outlier_prob: Probability that a (not dropped) hit reads uniform noise.

    Returns:
        (S, N) readings [m]; −1 where nothing is detected.
    """
    poses = np.asarray(poses, dtype=float)
    start, ray = _rays(poses, np.asarray(distance_sensors_orientation), distance_sensor_range)
    true = _segment_hits(start, ray, obstacles, distance_sensor_range)
    return _noisy(
        true,
        distance_sensor_range,
        distance_sensor_error,
        distance_sensor_dropout_prob,
        distance_sensor_outlier_prob,
        get_rng(),
    )


def simulate_distance_sensors(
    poses: NDArray[np.floating],
    obstacles: NDArray[np.floating],
    distance_sensors_orientation: NDArray[np.floating],
    robot_diameter: float,
    robot_center_offset: float,
    distance_sensor_range: float,
    distance_sensor_error: float,
    distance_sensor_dropout_prob: float,
    distance_sensor_outlier_prob: float,
) -> NDArray[np.floating]:
    """Readings of the sensors against the segments and the other robots (the Robotarium's).

    Args:
        poses: (3, N) poses ``[x; y; θ]`` [m, m, rad].
        obstacles: (M, 2, 2) segments (start, end) [m], or None.
        distance_sensors_orientation: (3, S) body-frame x, y [m] and heading [rad] per sensor.
        robot_diameter: Diameter of a robot's disc as seen by the sensors [m].
        robot_center_offset: How far ahead of the axle a robot's disc (and sensor frame) is [m].
        distance_sensor_range: Ray length [m].
        distance_sensor_error: Fractional standard deviation of the noise.
        distance_sensor_dropout_prob: Probability that a hit reads −1.
        distance_sensor_outlier_prob: Probability that a (not dropped) hit reads uniform noise.

    Returns:
        (S, N) readings [m]; −1 where nothing is detected.
    """
    poses = np.array(poses, dtype=float)
    poses[0] += robot_center_offset * np.cos(poses[2])
    poses[1] += robot_center_offset * np.sin(poses[2])
    start, ray = _rays(poses, np.asarray(distance_sensors_orientation), distance_sensor_range)
    true = _segment_hits(start, ray, obstacles, distance_sensor_range)
    np.minimum(
        true,
        _robot_hits(start, ray, poses[:2], robot_diameter, distance_sensor_range),
        out=true,
    )
    return _noisy(
        true,
        distance_sensor_range,
        distance_sensor_error,
        distance_sensor_dropout_prob,
        distance_sensor_outlier_prob,
        get_rng(),
    )


def _endpoints(
    poses: NDArray[np.floating],
    distances: NDArray[np.floating],
    distance_sensors_orientation: NDArray[np.floating],
) -> NDArray[np.floating]:
    """World points (2, S, N) where each reading ends (shim-internal; rps computes these in
    ``ARobotarium._calculate_endpoints`` from the *axle* pose): NaN where the reading is < 0."""
    start, ray = _rays(np.asarray(poses, dtype=float), distance_sensors_orientation, 1.0)
    ends = start + distances * ray
    ends[:, distances < 0] = np.nan
    return ends
