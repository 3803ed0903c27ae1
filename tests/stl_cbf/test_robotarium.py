"""The Robotarium helpers (stl_cbf/robotarium.py) on fakes, on the shim and its records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import (
    ScenarioError,
    make_robotarium,
    robotarium_axes,
    robotarium_error_counts,
    robotarium_iterations,
    robotarium_report,
)


class _V2Errors:  # rps 2.1.0 adds a key once it counts something
    def __init__(self):
        self._errors = {"robots_too_close": 3, "exceeded_actuator_limits": 1}  # no boundary key
        self._iteration = 1210


class _V1Errors:  # classic rps: dicts robot id -> count
    def __init__(self):
        self._errors = {"collision": {1: 2, 3: 5}, "boundary": {}, "actuator": 4}


class _Garbled:
    def __init__(self):
        self._errors = {"robots_too_close": "many", "robots_outside_boundaries": None}
        self._iteration = "soon"


@pytest.mark.parametrize(
    ("robot", "expected"),
    [
        (_V2Errors(), {"collisions": 3, "boundary": 0, "actuator": 1}),
        (_V1Errors(), {"collisions": 5, "boundary": 0, "actuator": 4}),
        (_Garbled(), {"collisions": -1, "boundary": -1, "actuator": 0}),
        (object(), {"collisions": -1, "boundary": -1, "actuator": -1}),
    ],
)
def test_error_counts_read_defensively(robot, expected):
    assert robotarium_error_counts(robot) == expected


_COUNTS = [(-3.7, -1), (2.5, -1), (-1, -1), (True, -1), ("3", -1), (None, -1), (math.nan, -1)]
_COUNTS += [(math.inf, -1), (np.int64(7), 7), (4.0, 4), (0, 0)]


@pytest.mark.parametrize(("count", "expected"), _COUNTS)
def test_a_count_that_is_not_a_non_negative_integer_is_no_record(count, expected):
    """docs/scenarios.md: -1 where r has no such record; int(-3.7) would give -3."""
    r = type("R", (), {})()
    r._errors = {"robots_too_close": count, "collision": {1: 2}, "actuator": {1: count, 2: 1}}
    r._iteration = count
    actuator = -1 if expected == -1 else max(expected, 1)  # classic dict: its largest count
    got = robotarium_error_counts(r)
    assert got == {"collisions": expected, "boundary": 0, "actuator": actuator}
    assert robotarium_iterations(r) == expected


def test_iterations():
    assert robotarium_iterations(_V2Errors()) == 1210
    assert robotarium_iterations(_Garbled()) == -1
    assert robotarium_iterations(object()) == -1


def test_report_feature_detects_debug_and_call_at_scripts_end():
    calls = []

    class V2:
        def debug(self):
            calls.append("debug")

    class V1:
        def call_at_scripts_end(self):
            calls.append("call_at_scripts_end")

    robotarium_report(V2())
    robotarium_report(V1())
    assert calls == ["debug", "call_at_scripts_end"]
    with pytest.raises(ScenarioError, match=r"neither debug\(\).*pass the Robotarium object"):
        robotarium_report(object())


def test_axes_prefer_rps2_then_classic():
    class V2:
        _axes_handle = "v2 axes"
        axes = "figure axes"

    class V1:
        axes = "classic axes"

    assert robotarium_axes(V2()) == "v2 axes"
    assert robotarium_axes(V1()) == "classic axes"
    assert robotarium_axes(object()) is None


class _Classic:
    """Classic rps's constructor (named arguments, no skip_initialization)."""

    def __init__(self, number_of_robots=-1, show_figure=True, initial_conditions=None):
        self.n = number_of_robots


class _KeywordOnly:
    """rps 2.x's constructor: ``Robotarium(**kwargs)``; records what it was given."""

    def __init__(self, **kwargs):
        self.kwargs = kwargs


def test_make_robotarium_passes_every_keyword_and_a_python_int():
    poses = np.array([[0.0, 0.5], [0.1, -0.2], [0.0, math.pi]])
    r = make_robotarium(_KeywordOnly, poses, show_figure=np.bool_(True))
    assert set(r.kwargs) == {
        "number_of_robots",
        "show_figure",
        "sim_in_real_time",
        "initial_conditions",
        "skip_initialization",
    }
    assert r.kwargs["number_of_robots"] == 2 and type(r.kwargs["number_of_robots"]) is int
    assert r.kwargs["show_figure"] is True and r.kwargs["sim_in_real_time"] is False
    assert r.kwargs["skip_initialization"] is False
    np.testing.assert_array_equal(r.kwargs["initial_conditions"], poses)
    assert r.kwargs["initial_conditions"] is not poses  # a copy: the caller's array is its own


def test_make_robotarium_drops_keywords_classic_rps_lacks():
    class ClassicRobotarium:  # rps V1 signature (robotarium.md §3)
        def __init__(
            self,
            number_of_robots=-1,
            show_figure=True,
            sim_in_real_time=True,
            initial_conditions=None,
        ):
            self.kwargs = dict(number_of_robots=number_of_robots, show_figure=show_figure)

    r = make_robotarium(ClassicRobotarium, np.zeros((3, 5)), skip_initialization=True)
    assert r.kwargs == {"number_of_robots": 5, "show_figure": False}


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((object(), np.zeros((3, 1))), {}, r"must be the Robotarium class, got <object"),
        ((type("Module", (), {"Robotarium": _KeywordOnly})(), np.zeros((3, 1))), {}, r"a module"),
        ((_KeywordOnly, np.zeros((2, 4))), {}, r"\(3, N\) array .* got shape \(2, 4\)"),
        ((_KeywordOnly, np.zeros((3, 0))), {}, r"N >= 1, got shape \(3, 0\)"),
        ((_KeywordOnly, np.zeros(3)), {}, r"got shape \(3,\)"),
        ((_KeywordOnly, [[0, 0], [0, "a"], [0, 0]]), {}, r"real numbers, got dtype <U.*\(3, 2\)"),
        ((_KeywordOnly, np.full((3, 1), "x")), {}, r"real numbers, got dtype <U1 \(shape \(3, 1\)"),
        ((_KeywordOnly, np.zeros((3, 2), complex)), {}, r"real numbers, got dtype complex128"),
        ((_KeywordOnly, np.zeros((3, 2), bool)), {}, r"real numbers, got dtype bool"),
        ((_KeywordOnly, [[0, 0], [0], [0, 0]]), {}, r"got a ragged list"),
        ((int, np.zeros((3, 1))), {}, r"class int does not take .*number_of_robots="),
        ((dict, np.zeros((3, 1))), {}, r"class dict does not take"),
        ((_KeywordOnly(), np.zeros((3, 1))), {}, r"must be the Robotarium class, got <"),
        # rps 2.x samples N of its 22 charger poses; every rps asserts N <= 50 (robotarium.md)
        ((_KeywordOnly, np.zeros((3, 23))), {}, r"23 robots .* at most 22 .* 22 chargers"),
        ((_Classic, np.zeros((3, 51))), {}, r"51 robots .* at most 50 .* <= 50"),
        ((_KeywordOnly, np.full((3, 2), np.inf)), {}, r"must be finite, got \[\[inf"),
        ((_KeywordOnly, np.zeros((3, 2))), {"show_figure": 1}, r"show_figure must be True or"),
        ((_KeywordOnly, np.zeros((3, 2))), {"skip_initialization": "no"}, r"skip_init"),
    ],
)
def test_make_robotarium_refuses_bad_input(args, kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        make_robotarium(*args, **kwargs)


def test_make_robotarium_on_the_shim_and_its_counts():
    """The shim's Robotarium (rps 2.1.0's API): two robots driven into each other count a
    collision; the iteration counter counts the steps."""
    import rps_shim.robotarium as robotarium

    poses = np.array([[-0.1, 0.1], [0.0, 0.0], [0.0, math.pi]])
    r = make_robotarium(robotarium.Robotarium, poses, skip_initialization=True)
    assert r.number_of_robots == 2
    np.testing.assert_allclose(r.get_poses(), poses)
    assert robotarium_error_counts(r) == {"collisions": 0, "boundary": 0, "actuator": 0}
    for _ in range(10):
        r.set_velocities(np.arange(2), np.array([[0.1, 0.1], [0.0, 0.0]]))  # head on
        r.step()
        r.get_poses()
    counts = robotarium_error_counts(r)
    assert counts["collisions"] > 0 and counts["boundary"] == 0
    assert robotarium_iterations(r) == 10
    assert robotarium_axes(r) is None  # headless
