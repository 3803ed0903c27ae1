"""Mirror of ``rps.utilities.sensors`` (rps 2.1.0) — NOT implemented in the shim.

Distance sensors are out of scope for now: both functions exist with rps's signatures so that
``from rps.utilities.sensors import *`` works, and raise ``NotImplementedError`` when called.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_MESSAGE = (
    "rps_shim does not simulate distance sensors (out of scope for now); "
    "run on the real rps 2.1.0 for {name}()"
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
    """rps: 7×N simulated ToF readings including other robots. Shim: NotImplementedError."""
    raise NotImplementedError(_MESSAGE.format(name="simulate_distance_sensors"))


def simulate_distance_sensors_without_robots(
    poses: NDArray[np.floating],
    obstacles: NDArray[np.floating],
    distance_sensors_orientation: NDArray[np.floating],
    distance_sensor_range: float,
    distance_sensor_error: float,
    distance_sensor_dropout_prob: float,
    distance_sensor_outlier_prob: float,
) -> NDArray[np.floating]:
    """rps: 7×N simulated ToF readings, obstacles only. Shim: NotImplementedError."""
    raise NotImplementedError(_MESSAGE.format(name="simulate_distance_sensors_without_robots"))
