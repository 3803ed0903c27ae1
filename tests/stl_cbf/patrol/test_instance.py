"""Patrol instances: TOML form, errors, the seeded generator, the predicates' values by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import ScenarioError, Signal
from stl_cbf.patrol.instance import PatrolInstance, default_spec, generate
from stl_cbf.patrol.parameters import ARENA, PatrolParameters


def table(**changes):
    robot = {
        "start": [-1.0, 0.0, 0.0],
        "A": [0.0, 0.5, 0.1],
        "B": [1.0, 0.0, 0.1],
        "window_A": [0.0, 10.0],
        "window_B": [10.0, 20.0],
    }
    robot.update(changes)
    return {"arena_margin": 0.1, "keep_out": [[0.0, -0.3, 0.2]], "robots": [robot]}


def test_predicates_by_hand():
    instance = PatrolInstance.from_dict(table())
    p = instance.predicates(0)
    # one sample at A's centre: in_A = its radius 0.1; in_B = -(1.118 - 0.1); the disc at
    # (0, -0.3) r 0.2 is 0.8 - 0.2 = 0.6 outside: keep_out = -0.6; the arena box is
    # [-1.5, 1.5] x [-0.9, 0.9]: 0.4 from its top face
    s = Signal(np.array([[0.0, 0.5, 0.0]]), dt=0.1)
    assert p["in_A"].robustness(s, 0) == pytest.approx(0.1)
    assert p["in_B"].robustness(s, 0) == pytest.approx(-(math.hypot(1.0, 0.5) - 0.1))
    assert p["keep_out"].robustness(s, 0) == pytest.approx(-0.6)
    assert p["arena"].robustness(s, 0) == pytest.approx(0.4)
    assert instance.arena_box() == pytest.approx((ARENA[0] + 0.1, ARENA[1] - 0.1, -0.9, 0.9))


def test_default_spec_text_and_its_parse():
    text = default_spec((0.0, 20.0), (20.0, 40.0), True)
    assert text == "F[0,20](in_A) & F[20,40](in_B) & G[0,40](!keep_out & arena)"
    assert (
        default_spec((1.5, 2.0), (3.0, 4.0), False)
        == "F[1.5,2](in_A) & F[3,4](in_B) & G[0,4](arena)"
    )
    spec = PatrolInstance.from_dict(table()).spec(0)
    assert spec.horizon == 20.0


def test_toml_round_trip():
    instance = PatrolInstance.from_dict(table(spec="F[0,10](in_A) & G[0,20](arena)"))
    assert PatrolInstance.from_dict(instance.to_dict()) == instance


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        ({"robots": []}, "1 to 10 [[robots]]"),
        ({"robots": [], "colour": 1}, "unknown key"),
        (table(spec="F[0,10](in_C)"), "robot 0: spec"),
        (table(spec="F[0,10 (in_A)"), "does not parse"),
        (table(A=[0.0, 0.5]), "give [x, y, radius]"),
        (table(A=[0.0, 0.5, -0.1]), "radius must be in (0, 1] m"),
        (table(start=[5.0, 0.0, 0.0]), "outside the arena"),
        (table(window_A=[10.0, 5.0]), "0 <= start <= end"),
        ({**table(), "arena_margin": 2.0}, "arena_margin"),
        ({**table(), "keep_out": [[0, 0]]}, "keep_out[0]"),
    ],
)
def test_bad_instances_are_one_line_errors(raw, words):
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(raw, where="file.toml")
    assert words in str(info.value) and "\n" not in str(info.value)


def test_generator_is_seeded_and_keeps_its_distances():
    params = PatrolParameters(instance_seed=5)
    a, b = generate(params), generate(params)
    assert a == b and generate(params, attempt=1) != a
    assert generate(PatrolParameters(instance_seed=6)) != a
    points = [
        (i, k, np.array(p))
        for i, t in enumerate(a.robots)
        for k, p in enumerate(
            (t.start[:2], (t.region_a.x, t.region_a.y), (t.region_b.x, t.region_b.y))
        )
    ]
    for i, k, p in points:
        for d in a.keep_out:
            assert d.distance(p) >= params.region_radius + params.clearance
        for j, m, q in points:
            if (i, k) < (j, m):
                # the generator's rules (its docstring): one robot's points 0.6 m apart; two
                # starts start_spacing; two resting places (starts, B's) separation + 0.05; an A
                # and another robot's resting place separation; two A's 0.2
                if i == j:
                    need = 0.6
                elif k == m == 0:
                    need = params.start_spacing
                elif 1 not in (k, m):
                    need = params.separation + 0.05
                elif (k, m) != (1, 1):
                    need = params.separation
                else:
                    need = 0.2
                assert np.hypot(*(p - q)) >= need
            if i == j and m == k + 1:
                assert np.hypot(*(p - q)) <= params.max_leg  # start -> A, A -> B


def test_parameters_reject_bad_values():
    with pytest.raises(ScenarioError, match="n_robots"):
        PatrolParameters(n_robots=11)
    with pytest.raises(ScenarioError, match="window_a"):
        PatrolParameters(window_a=(5.0, 1.0))
    with pytest.raises(ScenarioError, match="plan_speed"):
        PatrolParameters(plan_speed=0.3)
    with pytest.raises(ScenarioError, match="tube_shrink"):
        PatrolParameters(tube_shrink=1.5)
    with pytest.raises(ScenarioError, match="replan_grid = 'yes': must be true or false"):
        PatrolParameters(replan_grid="yes")
    assert PatrolParameters().replan_grid is False  # off by default: the four-robot results


def two_robots(second_start, **changes):
    raw = table(**changes)
    other = dict(raw["robots"][0], start=second_start, A=[0.5, 0.5, 0.1], B=[1.0, -0.6, 0.1])
    raw["robots"].append(other)
    return raw


@pytest.mark.parametrize(
    ("second", "distance"),
    [
        ([-0.9, 0.0, 0.0], "0.1"),
        ([-1.0, 0.0, 0.0], "0"),
        ([-0.70001, 0.0, 0.0], "0.29999"),  # 3 digits printed this as 0.300, the separation
        ([-0.7000000001, 0.0, 0.0], repr(-0.7000000001 + 1.0)),  # 6 digits: 0.3; all of them
    ],
)
def test_starts_closer_than_the_separation_are_refused(second, distance):
    # robot 0 starts at (-1, 0): 0.1, 0, 0.29999 and 0.2999999999 m from robot 1; the
    # separation is 0.3 m
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(two_robots(second))
    message = str(info.value)
    assert f"robots[0] and robots[1] start {distance} m apart" in message
    assert "separation 0.3 m" in message and "move their starts apart" in message


def test_a_start_inside_a_keep_out_disc_is_refused():
    # the disc (0, -0.3) r 0.2 contains (0, -0.25)
    with pytest.raises(ScenarioError, match=r"start \[0.0, -0.25\] is inside keep-out disc 0"):
        PatrolInstance.from_dict(table(start=[0.0, -0.25, 0.0]))


@pytest.mark.parametrize("name", ["A", "B"])
def test_a_region_centred_inside_a_keep_out_disc_is_refused(name):
    # the disc (0, -0.3) r 0.2 contains (0.05, -0.35): 0.0707 m from its centre
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(table(**{name: [0.05, -0.35, 0.1]}))
    message = str(info.value)
    assert f"robots[0]: {name} [0.05, -0.35, 0.1] has its centre inside keep-out disc 0" in message
    assert "move the region or the disc" in message


@pytest.mark.parametrize("heading", [1e308, -7.0, float("inf")])
def test_a_start_heading_beyond_two_pi_is_refused(heading):
    # 2 pi = 6.283...: -7 is beyond it; 1e308 made rps's initialization loop run for ever
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(table(start=[-1.0, 0.0, heading]))
    message = str(info.value)
    assert ("start" in message and "[-2 pi, 2 pi]" in message) or "give [x, y, theta]" in message


def test_a_heading_within_two_pi_is_accepted():
    assert PatrolInstance.from_dict(table(start=[-1.0, 0.0, 6.0])).robots[0].start[2] == 6.0


def test_an_instance_without_robots_says_none():
    with pytest.raises(ScenarioError, match=r"give 1 to 10 \[\[robots\]\] tables, got none$"):
        PatrolInstance.from_dict({"keep_out": []})


@pytest.mark.parametrize(
    ("spec", "horizon"), [("F[0,1e9](in_A)", "1e+09"), ("F[0,10](in_A) & G[0,601](arena)", "601")]
)
def test_a_spec_longer_than_a_trial_may_last_is_refused(spec, horizon):
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(table(spec=spec))
    assert f"spec {spec!r} has horizon {horizon} s" in str(info.value)
    assert "600 s a trial may last" in str(info.value)


def test_every_demonstration_spans_the_longest_horizon():
    # robot 0's spec lasts 60 s, robot 1's default one 20 s: the trial and both
    # demonstrations last 60 s, round(60 / 0.033) = 1818 steps (the signals: 1819 samples)
    raw = two_robots([0.0, 0.8, 0.0])
    raw["robots"][0]["spec"] = "F[0,10](in_A) & F[10,20](in_B) & G[0,60](!keep_out & arena)"
    instance = PatrolInstance.from_dict(raw)
    assert instance.horizon_samples == 1818


def test_eleven_robots_are_counted_not_listed():
    raw = table()
    raw["robots"] = raw["robots"] * 11
    with pytest.raises(ScenarioError, match=r"give 1 to 10 \[\[robots\]\] tables, got 11$"):
        PatrolInstance.from_dict(raw)


BIG = 10**400 - 1  # 400 nines: TOML reads it as an int; float(BIG) raises OverflowError


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        (table(start=[-1.3, 0.7, BIG]), "start = [-1.3, 0.7, 999"),
        (table(window_A=[0, BIG]), "window_A = [0, 999"),
        (table(A=[0.0, 0.5, BIG]), "A = [0.0, 0.5, 999"),
        ({**table(), "arena_margin": BIG}, "arena_margin = 999"),
    ],
)
def test_an_int_too_large_for_a_float_is_refused_by_name(raw, words):
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(raw, where="file.toml")
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["separation", "arena_margin"])
def test_parameters_refuse_an_int_too_large_for_a_float(name):
    with pytest.raises(ScenarioError, match=f"PatrolParameters {name} = 999"):
        PatrolParameters(**{name: BIG})


def test_parameters_refuse_window_b_ending_before_window_a():
    # the review's campaign --set: A in [25, 35] s, B in [0, 20] s; the duration would be 20 s
    with pytest.raises(ScenarioError, match=r"window_b = \(0.0, 20.0\): must be ending no earlier"):
        PatrolParameters(window_a=(25.0, 35.0), window_b=(0.0, 20.0))


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        # window_B ends (20 s) before window_A starts (25 s)
        (
            table(window_A=[25.0, 35.0], window_B=[0.0, 20.0]),
            "window_A = [25.0, 35.0] ends after window_B = [0.0, 20.0]",
        ),
        # the spec lasts 10 s, window_B asks for a visit to B in [20, 35] s
        (
            table(spec="F[0,10](in_A)", window_B=[20.0, 35.0]),
            "has horizon 10 s, shorter than its window_B = [20.0, 35.0]",
        ),
        (table(spec="F[0,2](in_A)"), "has horizon 2 s, shorter than its window_B = [10.0, 20.0]"),
    ],
)
def test_windows_that_disagree_with_the_spec_are_refused(raw, words):
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(raw, where="file.toml")
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        # arena_margin 0.1 (table()): the box is [-1.5, 1.5] x [-0.9, 0.9]
        (table(start=[-1.59, 0.99, 0.0]), "start [-1.59, 0.99] is outside the arena box"),
        (table(B=[1.58, 0.0, 0.05]), "B [1.58, 0.0, 0.05] is outside the arena box"),
        # margin 0.89: the box is [-0.71, 0.71] x [-0.11, 0.11]; the start (-1, 0) is outside
        ({**table(), "arena_margin": 0.89}, "[-0.71, 0.71] x [-0.11, 0.11]"),
        (table(A=[0.0, 0.5, 1e6]), "radius must be in (0, 1] m"),
    ],
)
def test_points_outside_the_arena_box_are_refused_at_the_file_check(raw, words):
    with pytest.raises(ScenarioError) as info:
        PatrolInstance.from_dict(raw, where="file.toml")
    assert words in str(info.value) and "\n" not in str(info.value)


def test_missing_and_unknown_robot_keys_are_named():
    raw = table(speed=1.0)
    del raw["robots"][0]["B"]
    with pytest.raises(
        ScenarioError, match=r"robots\[0\]: missing key\(s\) B; unknown key\(s\) speed;"
    ):
        PatrolInstance.from_dict(raw, where="file.toml")


def test_robots_given_as_a_number_says_so():
    with pytest.raises(ScenarioError, match=r"got robots = 3, not a list of tables$"):
        PatrolInstance.from_dict({"robots": 3})


def test_a_window_past_600_s_names_the_limit():
    with pytest.raises(ScenarioError, match=r"0 <= start <= end <= 600 \(the longest trial\)"):
        PatrolInstance.from_dict(table(window_B=[20.0, 700.0]))


def test_replan_grid_needs_replan():
    with pytest.raises(
        ScenarioError, match=r"replan_grid = True .* replan = False .*replan = true"
    ):
        PatrolParameters(replan=False, replan_grid=True)
    assert PatrolParameters(replan=False).replan_grid is False  # the default: accepted


def test_a_float_robot_count_names_its_range():
    with pytest.raises(ScenarioError, match=r"n_robots = 10.0: must be an integer in \[1, 10\]"):
        PatrolParameters(n_robots=10.0)
