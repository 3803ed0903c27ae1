"""The rps modules a maze trial is given (:class:`RobotariumBindings`) and its time step.

stl_cbf never imports rps: main.py (or the campaign worker) passes the modules in a
:class:`RobotariumBindings`; the maze's obstacle driver uses their ``controllers``,
``transformations`` and ``barrier_certificates`` as an rps example would. Constructing the
Robotarium and reading its counts are the library's (``stl_cbf.robotarium``: ``make_robotarium``,
``robotarium_error_counts``, ``robotarium_iterations``, ``robotarium_report``).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.robot import TIME_STEP


@dataclass(frozen=True)
class RobotariumBindings:
    """The rps modules a trial uses, injected by the caller (stl_cbf never imports rps).

    Attributes:
        robotarium: module ``rps.robotarium`` (provides ``Robotarium``).
        barrier_certificates: module ``rps.utilities.barrier_certificates``.
        controllers: module ``rps.utilities.controllers``.
        transformations: module ``rps.utilities.transformations``.
        misc: module ``rps.utilities.misc``.
    """

    robotarium: ModuleType | Any
    barrier_certificates: ModuleType | Any
    controllers: ModuleType | Any
    transformations: ModuleType | Any
    misc: ModuleType | Any

    def __post_init__(self) -> None:
        """Check that the robotarium module provides a Robotarium class."""
        if not hasattr(self.robotarium, "Robotarium"):
            raise ScenarioError(
                f"RobotariumBindings.robotarium must be the module rps.robotarium "
                f"(with a Robotarium class), got {self.robotarium!r}"
            )

    @property
    def flavour(self) -> str:
        """``"rps_shim"`` if the modules are the shim's, else ``"rps"``."""
        name = getattr(self.robotarium, "__name__", "")
        return "rps_shim" if name.startswith("rps_shim") else "rps"


def time_step(robotarium: Any) -> float:
    """[s] the Robotarium's ``TIME_STEP`` (a public class constant of rps 2.x), else 0.033."""
    return float(getattr(robotarium, "TIME_STEP", TIME_STEP))
