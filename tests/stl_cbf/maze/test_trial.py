"""The controller and run_trial (controller.py, trial.py): closed-loop runs in the shim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf.maze.controller import MazeController
from stl_cbf.maze.record import HELD, TrialRecord
from stl_cbf.maze.robot import ego_input_set
from stl_cbf.maze.rps_adapter import RobotariumBindings
from stl_cbf.maze.trial import TrialParameters, run_trial
from stl_cbf.robotarium import make_robotarium, robotarium_axes


@pytest.fixture(scope="module")
def bindings() -> RobotariumBindings:
    import rps_shim.robotarium as robotarium
    from rps_shim.utilities import barrier_certificates, controllers, misc, transformations

    return RobotariumBindings(
        robotarium=robotarium,
        barrier_certificates=barrier_certificates,
        controllers=controllers,
        transformations=transformations,
        misc=misc,
    )


# ----------------------------------------------------------------------------- closed loop
def test_short_trial_record_contents(bindings):
    """8 s of seed 0 without the initialization phase: the record is consistent with the loop."""
    params = TrialParameters(env_seed=0, duration=8.0, skip_initialization=True)
    rec = run_trial(params, bindings)
    k = len(rec)
    assert k == math.floor(8.0 / 0.033 + 1e-9)  # 242 steps, no goal reached in 8 s
    np.testing.assert_allclose(rec.t, np.arange(k) * 0.033)
    # the first steps at or after each 0.25 s: k = 0, 8 (0.264 s), 16 (0.528), 23 (0.759), ...
    assert np.flatnonzero(rec.query)[:6].tolist() == [0, 8, 16, 23, 31, 38]
    assert np.all(np.isfinite(rec.rho[rec.query])) and np.all(np.isnan(rec.rho[~rec.query]))
    assert np.all(rec.rho[rec.query] >= 0)  # the expert's rho(s, 0) >= 0 at every query
    tube = rec.filter_status != HELD
    assert np.all(rec.h[tube] <= rec.rho_active[tube] ** 2 + 1e-12)  # h <= rho^2 by definition
    # h = rho^2 - ||x - s||_Q^2 recomputed from the record (Eq. (29))
    err = rec.poses[:, :2, 0] - rec.reference[:, :2]
    np.testing.assert_allclose(
        rec.h[tube], (rec.rho_active**2 - np.sum(err**2, axis=1))[tube], atol=1e-12
    )
    U = ego_input_set()
    assert all(U.contains(u, tol=1e-9) for u in rec.commands[:, :, 0])
    assert np.all(rec.path_distance > 0) and np.all(np.isfinite(rec.oa))
    assert rec.basing.dtype == bool and not rec.basing[0]
    assert np.all(rec.compute_time > 0)
    meta = rec.metadata
    assert meta["robotarium"] == {"collisions": 0, "boundary": 0, "actuator": 0}
    assert meta["params"] == params.to_dict() and meta["steps"] == k
    assert meta["environment"]["ego_start_cell"] == [6, 0]


def test_same_seed_same_record(bindings):
    params = TrialParameters(env_seed=3, duration=3.0, skip_initialization=True)
    a, b = run_trial(params, bindings), run_trial(params, bindings)
    for name in ("poses", "commands", "h", "rho", "oa"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_basing_at_time_switches_the_goal_set(bindings):
    params = TrialParameters(
        env_seed=2,
        duration=4.0,
        basing="at_time",
        basing_time=1.0,
        skip_initialization=True,
        stop_at_final_goal=False,
    )
    rec = run_trial(params, bindings)
    assert not rec.basing[rec.t < 1.0].any() and rec.basing[rec.t >= 1.0].all()
    first = np.flatnonzero(rec.basing)[0]
    assert rec.query[first]  # the expert is re-queried at once when B switches


@pytest.mark.slow
def test_sixty_second_closed_loop_trial_is_safe(bindings, tmp_path):
    """Issue 4: a 60 s closed-loop trial (seed 0, with the initialization phase, as main.py runs
    it) keeps OA > 0 and h >= 0 at every step, with zero Robotarium errors."""
    import rps_shim

    rps_shim.seed(0)  # the initialization phase draws from the shim's generator
    rec = run_trial(TrialParameters(env_seed=0, duration=60.0), bindings)
    assert rec.metadata["robotarium"] == {"collisions": 0, "boundary": 0, "actuator": 0}
    assert np.all(rec.oa > 0), f"min OA {rec.oa.min()}"
    assert np.all(rec.filter_status != HELD)  # a tube at every step, so h is defined everywhere
    assert np.all(rec.h >= 0), f"min h {np.min(rec.h)}"
    assert np.all(rec.rho[rec.query] >= 0)  # every expert query: rho(s, 0) >= 0
    assert rec.metadata["goal_reached"]  # G, then home: both within 60 s
    assert rec.metadata["basing_time"] is not None
    path = rec.save_npy(tmp_path / "trial.npy")
    assert TrialRecord.load(path).metadata == rec.metadata


def test_figure_mode_draws_the_maze_on_the_robotarium_axes(bindings):
    """show_figure=True (main.py's testbed configuration) draws via MazeArtist on
    r._axes_handle; headless Agg backend, 1 s of steps."""
    params = TrialParameters(
        env_seed=0, duration=1.0, show_figure=True, skip_initialization=True, draw_every=5
    )
    controller = MazeController(params, bindings)
    r = make_robotarium(
        bindings.robotarium.Robotarium,
        controller.initial_poses(),
        show_figure=True,
        skip_initialization=True,
    )
    rec = run_trial(params, bindings, robotarium=r, controller=controller)
    ax = robotarium_axes(r)
    assert len(rec) == 30
    # 8 static cells + 3 goals + 4 home cells + 4 obstacle discs + the tube disc
    assert len(ax.patches) >= 8 + 3 + 4 + 4 + 1
    labels = [line.get_label() for line in ax.lines]
    assert "expert s" in labels and "ego" in labels
    import matplotlib.pyplot as plt

    plt.close(r._fig)


# ----------------------------------------------------------------------------- every state
def test_every_post_step_state_is_recorded(bindings):
    """At each query that replaces a tube, the outgoing tube's h at the current state (the state
    after its last held step) is kept in ``h_outgoing`` (<= its rho^2 by Eq.
    (29)); the state after the last step is judged in the metadata."""
    params = TrialParameters(env_seed=0, duration=3.0, skip_initialization=True)
    rec = run_trial(params, bindings)
    replaced = rec.query.copy()
    replaced[0] = False  # no tube before the first query
    assert np.all(np.isfinite(rec.h_outgoing[replaced]))
    assert np.all(np.isnan(rec.h_outgoing[~replaced]))
    prev = np.flatnonzero(replaced) - 1  # the outgoing tube's radius is the previous row's
    assert np.all(rec.h_outgoing[replaced] <= rec.rho_active[prev] ** 2 + 1e-15)
    final = rec.metadata["final_state"]
    assert final["t"] == pytest.approx(len(rec) * 0.033)
    assert final["h"] is not None and final["h"] <= rec.rho_active[-1] ** 2
    # h_post: each step's post-step state under the tube that commanded it -- the next row's h
    # (same tube, state and time), at a query the outgoing value, at the end the final one
    keep = ~replaced[1:]
    np.testing.assert_allclose(rec.h_post[:-1][keep], rec.h[1:][keep], rtol=0, atol=1e-15)
    np.testing.assert_allclose(rec.h_post[:-1][~keep], rec.h_outgoing[1:][~keep], atol=1e-15)
    assert rec.h_post[-1] == pytest.approx(final["h"], abs=1e-15)
    np.testing.assert_array_equal(rec.oa_post[:-1], rec.oa[1:])
    assert rec.oa_post[-1] == final["oa"]
    # post_step_h: every row, every outgoing value, the final one and every h_post
    h = rec.post_step_h()
    assert h.shape == (2 * len(rec) + int(replaced.sum()) + 1,)
    assert h[len(rec) + int(replaced.sum())] == final["h"]
    assert rec.post_step_oa().shape == (2 * len(rec) + 1,)


def test_paper_literal_switches_every_addition_off(bindings):
    """TrialParameters.paper_literal(): U is the paper's box alone, no sampled-data step, no
    shaping, the obstacles under rule 4 only; the run still gives rho >= 0 at every query."""
    from stl_cbf.maze.parameters import ADDITIONS
    from stl_cbf.maze.robot import PAPER_BOX

    params = TrialParameters.paper_literal(env_seed=0, duration=4.0, skip_initialization=True)
    assert not any(params.additions().values()) and set(params.additions()) == set(ADDITIONS)
    controller = MazeController(params, bindings)
    assert controller.ego_filter.input_set is PAPER_BOX
    assert not any(controller.obstacles.rules.values())
    assert controller.obstacles.replan_after == math.inf
    rec = run_trial(params, bindings, controller=controller)
    counts = rec.metadata["counts"]
    assert counts["turn_first"] == counts["keep_course"] == counts["sampled_data"] == 0
    assert np.all(rec.rho[rec.query] >= 0)
    assert all(PAPER_BOX.contains(u, tol=1e-12) for u in rec.commands[:, :, 0])


def test_a_step_beyond_the_duration_is_an_error(bindings):
    from stl_cbf.errors import ScenarioError

    params = TrialParameters(env_seed=0, duration=0.1, skip_initialization=True)
    controller = MazeController(params, bindings)
    assert controller.n_steps == 3  # floor(0.1 / 0.033)
    poses = controller.initial_poses()
    for k in range(3):
        assert controller.step(poses, k * 0.033).shape == (2, 5)
    with pytest.raises(ScenarioError, match="n_steps = 3"):
        controller.step(poses, 3 * 0.033)
