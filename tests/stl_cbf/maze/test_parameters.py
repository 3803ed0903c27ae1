"""TrialParameters (stl_cbf/maze/parameters.py): the paper's defaults, validation, the switches."""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.parameters import TrialParameters


# ----------------------------------------------------------------------------- parameters
def test_defaults_are_the_papers_values():
    p = TrialParameters()
    assert (p.expert_period, p.horizon, p.alpha, p.lyapunov_gain) == (0.25, 10.0, 2.0, 2.0)
    assert (p.v_max, p.omega_max) == (0.2, math.pi / 4)  # U = [-0.2, 0.2] x [-pi/4, pi/4]
    assert p.number_of_robots == 5 and p.filter_backend == "closed_form"


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"duration": 0.0}, "duration must be finite and > 0"),
        ({"alpha": -2.0}, "alpha must be finite and > 0"),
        ({"v_max": 0.3}, "exceeds the Robotarium's 0.2 m/s"),
        ({"filter_backend": "osqp"}, "filter_backend must be one of"),
        ({"basing": "sometimes"}, "basing must be one of"),
        ({"number_of_robots": 6}, "number_of_robots must be 5"),
        ({"env_seed": -1}, "env_seed must be >= 0"),
        ({"env_seed": 1.5}, "env_seed must be an int"),
        ({"show_figure": 1}, "show_figure must be a bool"),
        ({"tube_window": 0.3}, "tube_window = 0.3 s is shorter than two expert periods"),
    ],
)
def test_bad_parameters_raise(changes, message):
    with pytest.raises(ScenarioError, match=message):
        TrialParameters(**changes)


def test_parameters_round_trip_through_a_dict():
    p = TrialParameters(env_seed=7, basing="at_time", basing_time=12.0)
    assert TrialParameters.from_dict(p.to_dict()) == p
    with pytest.raises(ScenarioError, match="unknown TrialParameters keys"):
        TrialParameters.from_dict({**p.to_dict(), "speed": 1})


def test_every_parameter_is_documented():
    doc = inspect.cleandoc(TrialParameters.__doc__)  # Python 3.13 dedents __doc__ itself
    for field in dataclasses.fields(TrialParameters):
        assert f"\n    {field.name}:" in doc, field.name


@pytest.mark.parametrize("compensation", ["robust_margin", "latency_predictor"])
@pytest.mark.parametrize("stage", ["held_step", "trackable_switch"])
def test_the_guarantee_stage_and_the_hardware_compensations_are_not_combined(compensation, stage):
    # the guarantee stage certifies rps's ideal held step; the compensations assume a lagged one
    bounds = {"actuation_time_constant": 0.1, "pose_error_bound": 0.001}
    if compensation == "latency_predictor":
        bounds = {"actuation_time_constant": 0.1}
    with pytest.raises(ScenarioError, match=f"{compensation} cannot be combined with {stage}"):
        TrialParameters(**{compensation: True, stage: True}, **bounds)
    TrialParameters(**{compensation: True}, **bounds)  # each side alone is accepted
    TrialParameters(**{stage: True})
