"""Draw a patrol instance on a matplotlib axes (the Robotarium's figure, or a campaign figure).

Uses only methods of the axes it is given (``plot``, ``fill``, ``text``): importing this module
loads no matplotlib, so it is safe on the server and under the bundle.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stl_cbf.patrol.instance import Disc, PatrolInstance

#: One colour per robot (tab10), used for its regions, demonstration and path.
COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip


def circle(disc: Disc, n: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) points (n + 1,) around a disc's boundary."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return disc.x + disc.radius * np.cos(a), disc.y + disc.radius * np.sin(a)


def draw_instance(ax: Any, instance: PatrolInstance, labels: bool = True) -> None:
    """Keep-out discs (grey), the ``arena`` box (dashed) and each robot's A_i, B_i (its colour).

    Args:
        ax: A matplotlib axes (``r._axes_handle`` on rps 2.x).
        instance: The instance.
        labels: Write ``A0``, ``B0``, ... next to the regions.
    """
    x0, x1, y0, y1 = instance.arena_box()
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], "k--", lw=0.8, zorder=0)
    for disc in instance.keep_out:
        ax.fill(*circle(disc), color="0.55", alpha=0.8, zorder=0)
    for i, task in enumerate(instance.robots):
        colour = COLOURS[i % len(COLOURS)]
        for name, disc in (("A", task.region_a), ("B", task.region_b)):
            ax.fill(*circle(disc), color=colour, alpha=0.25 if name == "A" else 0.45, zorder=0)
            if labels:
                ax.text(disc.x, disc.y, f"{name}{i}", ha="center", va="center", fontsize=7)
