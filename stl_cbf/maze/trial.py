"""run_trial: one maze trial of Section V, the rps loop of main.py for campaigns.

``run_trial(params, bindings)`` builds the :class:`~stl_cbf.maze.controller.MazeController`, a
Robotarium with its initial poses, and runs exactly main.py's loop (get_poses -> controller ->
set_velocities -> step) until the final goal or the time limit. What happens in a step is in
controller.py; the record format in record.py.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stl_cbf.maze.controller import MazeController
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.record import TrialRecord
from stl_cbf.maze.rps_adapter import RobotariumBindings
from stl_cbf.robotarium import make_robotarium

__all__ = ["MazeController", "RobotariumBindings", "TrialParameters", "run_trial"]


def run_trial(
    params: TrialParameters,
    bindings: RobotariumBindings,
    *,
    robotarium: Any = None,
    controller: MazeController | None = None,
) -> TrialRecord:
    """Run one maze trial.

    Args:
        params: the trial parameters.
        bindings: the rps (or rps_shim) modules.
        robotarium: an already constructed Robotarium at ``controller.initial_poses()``; None:
            built here (:func:`stl_cbf.robotarium.make_robotarium`).
        controller: a ``MazeController(params, bindings)`` to use (None: built here).

    Returns:
        The TrialRecord. The Robotarium is left after its last ``get_poses()``, so the caller
        may still call ``robotarium_report(r)`` (``r.debug()``).
    """
    controller = controller if controller is not None else MazeController(params, bindings)
    r = robotarium
    if r is None:
        r = make_robotarium(
            bindings.robotarium.Robotarium,
            controller.initial_poses(),
            show_figure=params.show_figure,
            sim_in_real_time=params.sim_in_real_time,
            skip_initialization=params.skip_initialization,
        )
    if params.show_figure:
        controller.draw_on(r)
    ids = np.arange(params.number_of_robots)

    x = r.get_poses()
    for k in range(controller.n_steps):
        dxu = controller.step(x, k * controller.dt)
        if dxu is None:  # the final goal is reached
            break
        r.set_velocities(ids, dxu)
        r.step()
        x = r.get_poses()
    return controller.finish(x, r)
