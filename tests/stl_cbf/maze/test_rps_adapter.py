"""The maze's rps bindings (stl_cbf/maze/rps_adapter.py): the modules a trial is given."""

from __future__ import annotations

import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.rps_adapter import RobotariumBindings, time_step


def test_bindings_need_a_robotarium_module():
    with pytest.raises(ScenarioError, match=r"rps\.robotarium"):
        RobotariumBindings(object(), None, None, None, None)


def test_flavour_and_time_step():
    import rps_shim.robotarium as robotarium

    b = RobotariumBindings(robotarium, None, None, None, None)
    assert b.flavour == "rps_shim"
    assert time_step(robotarium.Robotarium) == 0.033  # rps 2.1.0's TIME_STEP
    assert time_step(object()) == 0.033  # the maze's own TIME_STEP (robot.py)
