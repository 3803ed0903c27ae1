"""The patrol controller: the pairwise barrier keeping robots apart (tracker: test_tracking.py)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf.patrol.controller import PatrolController
from stl_cbf.patrol.instance import PatrolInstance, generate
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import closest_pair, lead_in, plan_all


def head_on(offset: float) -> PatrolInstance:
    """Two robots swapping sides on one line (offset: how far the lines are apart in y)."""
    robot = {"window_A": [0.0, 25.0], "window_B": [25.0, 30.0]}
    return PatrolInstance.from_dict(
        {
            "robots": [
                {
                    **robot,
                    "start": [-0.8, 0.0, 0.0],
                    "A": [0.8, offset, 0.1],
                    "B": [0.8, -0.5, 0.1],
                },
                {
                    **robot,
                    "start": [0.8, offset, math.pi],
                    "A": [-0.8, 0.0, 0.1],
                    "B": [-0.8, 0.5, 0.1],
                },
            ]
        }
    )


def simulate(controller: PatrolController, poses: np.ndarray):
    """rps's step: forward Euler with the heading before the step (commands are inside U)."""
    x = poses.copy()
    for k in range(controller.n_steps):
        u = controller.step(x, k * TIME_STEP)
        wheels = np.abs(u[0] + np.array([[1.0], [-1.0]]) * 0.055 * u[1]) / 0.016
        assert np.all(wheels <= 12.5) and np.all(np.abs(u[0]) <= 0.2)
        x = x + TIME_STEP * np.vstack([u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[1]])
        x[2] = np.arctan2(np.sin(x[2]), np.cos(x[2]))
    return controller.finish(x)


@settings(max_examples=6)
@given(offset=st.floats(-0.1, 0.1))
def test_pairwise_barrier_keeps_robots_apart_when_the_demonstrations_collide(offset):
    # separation 0.01: the planner does not keep the demonstrations apart, so they meet
    # head-on; the barriers must keep the centres >= robot_distance (0.2 m), up to the held
    # step's discretization (rps counts a collision below 0.135 m between points 0.025 m ahead)
    params = PatrolParameters(separation=0.01, max_delay=0.0)
    instance = head_on(offset)
    record = simulate(PatrolController(instance, params), instance.initial_poses())
    assert np.nanmin(record.min_distance) >= params.robot_distance - 0.005
    assert record.metadata["solver_failure_count"] == 0


def test_replanning_happens_when_a_tube_cannot_be_kept():
    params = PatrolParameters(separation=0.01, max_delay=0.0)
    record = simulate(PatrolController(head_on(0.0), params), head_on(0.0).initial_poses())
    assert record.metadata["replans"] >= 1
    assert record.replan.any() and np.isfinite(record.h_outgoing[record.replan]).all()
    # after a re-plan the new tube is centred on the robot: h = rho^2 at that state
    k, i = np.argwhere(record.replan)[0]
    assert record.reference[k, :2, i] == pytest.approx(record.poses[k, :2, i])


def test_crossing_robots_are_delayed_and_keep_every_guarantee():
    # two paths crossing at (0, 0) at the same time: the planner delays robot 1 until the
    # demonstrations keep 0.3 m apart; then the tubes, barriers and wheel limits all hold
    robot = {"window_A": [0.0, 20.0], "window_B": [20.0, 25.0]}
    instance = PatrolInstance.from_dict(
        {
            "robots": [
                {**robot, "start": [-0.8, -0.5, 0.55], "A": [0.8, 0.5, 0.1], "B": [0.2, 0.75, 0.1]},
                {
                    **robot,
                    "start": [-0.8, 0.5, -0.55],
                    "A": [0.8, -0.5, 0.1],
                    "B": [0.2, -0.75, 0.1],
                },
            ]
        }
    )
    controller = PatrolController(instance, PatrolParameters())
    record = simulate(controller, instance.initial_poses())
    assert controller.demos[0].delays == (0.0, 0.0) and controller.demos[1].delays[0] > 0
    v = record.verdicts()
    assert v["spec_ok"] and v["h_ok"] and v["replans"] == 0 and v["min_distance"] >= 0.29


def grid_head_on(monkeypatch, grid_finds: bool):
    """head_on(0) re-planned with replan_grid; which re-planners ran, in order."""
    import stl_cbf.patrol.controller as controller_module
    from stl_cbf.patrol.gridtime import GridReplanner

    calls: list[str] = []
    grid_replan = GridReplanner.replan
    straight = controller_module.replan_spacetime

    def spy_grid(self, *args, **kwargs):
        demo = grid_replan(self, *args, **kwargs) if grid_finds else None
        calls.append("grid" if demo is None else "grid found")
        return demo

    def spy_straight(*args, **kwargs):
        calls.append("straight")
        return straight(*args, **kwargs)

    monkeypatch.setattr(GridReplanner, "replan", spy_grid)
    monkeypatch.setattr(controller_module, "replan_spacetime", spy_straight)
    params = PatrolParameters(separation=0.01, max_delay=0.0, replan_grid=True)
    record = simulate(PatrolController(head_on(0.0), params), head_on(0.0).initial_poses())
    return record, calls


def test_replan_grid_re_plans_on_the_grid_first(monkeypatch):
    record, calls = grid_head_on(monkeypatch, grid_finds=True)
    # the two robots meet head-on on one line: the grid walks side-step, the first at once
    assert record.metadata["replans"] >= 1 and calls[0] == "grid found"
    k, i = np.argwhere(record.replan)[0]
    assert record.reference[k, :2, i] == pytest.approx(record.poses[k, :2, i])
    assert record.metadata["params"]["replan_grid"] is True


def test_replan_grid_falls_back_to_the_straight_re_planner(monkeypatch):
    # the grid finding nothing (boxed in): the re-planners of coordination run as without it
    record, calls = grid_head_on(monkeypatch, grid_finds=False)
    assert calls[:2] == ["grid", "straight"] and record.metadata["params"]["replan_grid"]
    assert calls.count("grid") == calls.count("straight")


#: patrol_ten.toml's [trial] (docs/patrol.md "Ten robots"), with and without the step-0 switch
TEN = {
    "n_robots": 10, "n_discs": 2, "disc_radius": (0.1, 0.15), "coordination": "grid",
    "robot_alpha": 3.0, "turn_rate": 2.0, "replan_grid": True,
}  # fmt: skip
#: campaign seed 19, trial 79 (instance seed 3944947457, its first draw): the poses rps 2.1.0's
#: initialization left in the shim (its record's poses[0], rounded to 0.1 mm), (3, 10)
TRIAL_79_POSES = np.array(
    [
        [1.0818, -0.2841, 0.8568, -0.6112, 0.2286, -0.0223, 0.7124, -1.2978, 1.3356, -1.3375],
        [0.5604, -0.2519, -0.7542, -0.6626, -0.744, 0.3878, -0.2425, 0.0245, -0.6149, -0.4784],
        [1.0943, 1.9909, 0.033, -1.1804, -2.2563, -1.0603, -1.7252, -0.1766, 2.4273, 2.0904],
    ]
)


def test_plan_requested_starts_makes_the_separated_plan_the_generator_checked():
    # the generator kept this draw: its plan at the requested starts keeps every pair 0.3 m
    # apart. The plan at the poses the initialization left (1-2 cm and up to 0.1 rad off) does
    # not: a robot gets the delay planner's closest demonstration, 0.01 m from another (the
    # trial failed). With plan_requested_starts step 0 makes the checked plan, led in: a led-in
    # sample is within w |o_i| <= |o_i| of the checked one, so a pair keeps at least its
    # checked distance - |o_i| - |o_j| (triangle inequality); here 0.294 m, farther than the
    # 0.01 m of the plan at the poses, which is therefore not taken.
    params = PatrolParameters(instance_seed=3944947457, **TEN)
    instance = generate(params, 0)
    specs = instance.specs()
    requested = plan_all(instance, params, specs, instance.initial_poses())  # strict: separated
    assert closest_pair(requested) >= 0.3
    at_poses = PatrolController(instance, params)
    at_poses.step(TRIAL_79_POSES, 0.0)
    assert closest_pair(at_poses.demos) < 0.02  # the switch off: the plan at the poses
    on = dataclasses.replace(params, plan_requested_starts=True)
    controller = PatrolController(instance, on)
    controller.step(TRIAL_79_POSES, 0.0)
    offsets = np.hypot(*(TRIAL_79_POSES[:2] - instance.initial_poses()[:2]))
    for i, j in itertools.combinations(range(10), 2):
        pair = [controller.demos[i], controller.demos[j]]
        checked = [requested[i], requested[j]]
        assert closest_pair(pair) >= closest_pair(checked) - offsets[i] - offsets[j] - 1e-12
    assert closest_pair(controller.demos) > 0.29  # the robots' barriers keep 0.2 m
    for i, demo in enumerate(controller.demos):
        expected = lead_in(requested[i], TRIAL_79_POSES[:, i], specs[i])
        assert np.array_equal(demo.values, expected.values)
        assert demo.values[0, :2] == pytest.approx(TRIAL_79_POSES[:2, i], abs=1e-12)
    assert controller.step0 == {"closest_pair": closest_pair(controller.demos), "led_in": True}
    assert at_poses.step0 == {"closest_pair": closest_pair(at_poses.demos), "led_in": False}
    # each tube starts centred on its robot: h = rho^2 at step 0
    assert controller.record.h[0] == pytest.approx([d.rho**2 for d in controller.demos])
