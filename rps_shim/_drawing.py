"""Robot and arena drawing for ``show_figure=True`` (shim-internal; own geometry).

Each robot is one matplotlib ``PathPatch`` (a GTernal-like "tombstone": flat rear, round front,
two wheels and an LED square) moved with an ``Affine2D`` per step, so a redraw costs one
transform update per robot.
"""

from __future__ import annotations

import numpy as np
from matplotlib.patches import PathPatch
from matplotlib.path import Path
from matplotlib.transforms import Affine2D

_BODY_WIDTH = 0.102  # [m] between the wheels
_REAR = -0.016  # [m] rear edge behind the axle
_ARCH_RADIUS = _BODY_WIDTH / 2
_ARCH_CENTRE = _REAR + 0.095 - _ARCH_RADIUS  # total length 0.095 m


def _body_vertices() -> np.ndarray:
    angles = np.linspace(-np.pi / 2, np.pi / 2, 13)
    arch = np.column_stack(
        (_ARCH_CENTRE + _ARCH_RADIUS * np.cos(angles), _ARCH_RADIUS * np.sin(angles))
    )
    rear = np.array([[_REAR, _BODY_WIDTH / 2], [_REAR, -_BODY_WIDTH / 2]])
    return np.vstack((rear[1:], arch, rear[:1]))


def _rectangle(cx: float, cy: float, w: float, h: float) -> np.ndarray:
    return np.array(
        [
            [cx - w / 2, cy - h / 2],
            [cx + w / 2, cy - h / 2],
            [cx + w / 2, cy + h / 2],
            [cx - w / 2, cy + h / 2],
        ]
    )


def _closed(vertices: np.ndarray) -> tuple[np.ndarray, list[int]]:
    codes = [Path.MOVETO] + [Path.LINETO] * (len(vertices) - 1) + [Path.CLOSEPOLY]
    return np.vstack((vertices, vertices[:1])), codes


class RobotPatch:
    """Body, wheels and LED of one robot on ``axes``; ``set_pose`` moves all three."""

    def __init__(self, axes, pose: np.ndarray, color) -> None:
        self._axes = axes
        body_v, body_c = _closed(_body_vertices())
        wheels = [_closed(_rectangle(0.0, s * 0.051, 0.032, 0.008)) for s in (1, -1)]
        wheel_v = np.vstack([w[0] for w in wheels])
        wheel_c = wheels[0][1] + wheels[1][1]
        led_v, led_c = _closed(_rectangle(0.045, -0.025, 0.016, 0.016))
        self.body = PathPatch(Path(body_v, body_c), facecolor=color, edgecolor="k", lw=0.8)
        self.wheels = PathPatch(Path(wheel_v, wheel_c), facecolor="k", edgecolor="k")
        self.led = PathPatch(Path(led_v, led_c), facecolor="0.3", edgecolor="k", lw=0.5)
        self.parts = (self.body, self.wheels, self.led)
        for part in self.parts:
            axes.add_patch(part)
        self.set_pose(pose)

    def set_pose(self, pose: np.ndarray) -> None:
        """Place the robot at ``pose`` = (x, y, θ) [m, m, rad]."""
        transform = Affine2D().rotate(float(pose[2])).translate(float(pose[0]), float(pose[1]))
        transform = transform + self._axes.transData
        for part in self.parts:
            part.set_transform(transform)

    def set_led(self, rgb: np.ndarray) -> None:
        """LED colour, RGB in [0, 1] (or 0–255; all zeros = off)."""
        rgb = np.asarray(rgb, dtype=float)
        if rgb.max(initial=0.0) > 1.0:
            rgb = rgb / 255.0
        self.led.set_facecolor(tuple(rgb) if rgb.any() else "0.3")

    def set_zorder(self, zorder: int) -> None:
        for part in self.parts:
            part.set_zorder(zorder)
