"""The guarantee stage in the maze (stl_cbf/maze/guarantee.py, docs/guarantee.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from stl_cbf.held_step import HeldStep, HeldStepCBF, HeldStepStatus
from stl_cbf.maze.controller import GUARANTEE_COUNTS, MazeController
from stl_cbf.maze.guarantee import TrackableSwitch, TubeCandidate, held_step_command
from stl_cbf.maze.moving_obstacles import CASCADE_RADIUS, _Geometry, keep_clear
from stl_cbf.maze.parameters import ADDITIONS, GUARANTEE, TrialParameters
from stl_cbf.maze.record import TrialRecord
from stl_cbf.maze.robot import Q_MAZE, ego_input_set
from stl_cbf.maze.rps_adapter import RobotariumBindings
from stl_cbf.maze.trial import run_trial
from stl_cbf.tube import ExpertTube

DT = 0.033  # rps TIME_STEP
U = ego_input_set()  # the paper's box and the wheel cap
STAGE = HeldStepCBF(U, alpha=2.0, held_step=HeldStep(dt=DT))
SWITCH = TrackableSwitch(STAGE, period=0.25)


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


def test_the_stage_is_three_named_additions_off_by_default_and_in_paper_literal():
    assert set(GUARANTEE) <= set(ADDITIONS)
    default, literal = TrialParameters(), TrialParameters.paper_literal()
    assert not any(getattr(default, name) for name in GUARANTEE)
    assert not any(getattr(literal, name) for name in GUARANTEE)
    with pytest.raises(Exception, match="held_step must be a bool"):
        TrialParameters(held_step=1)


# ----------------------------------------------------------------------------- held step
def test_held_step_command_on_an_empty_set_keeps_h_nonnegative_if_it_can():
    # docs/guarantee.md §1.3's hand case: pose 0, heading 0, rho = 1 cm, a query step, the centre
    # one step ahead at (5 mm, 2.7 mm): b = 2.7 mm > R = sqrt(0.066) rho = 2.57 mm: the set at
    # level (1 - alpha dt) h is empty, but b < rho: h(x_{k+1}) >= 0 at v* = 5 mm / dt
    tube = ExpertTube(
        [[0.0, 0.0, 0.0], [0.05 / 0.033 * 0.005, 0.05 / 0.033 * 0.0027, 0.0]],
        0.05,
        rho=0.01,
        lipschitz=1.0,
        Q=Q_MAZE,
    )
    pose = [0.0, 0.0, 0.0]
    assert STAGE.admissible_set(tube, pose, 0.0).is_empty
    # the nominal reverse ends 10.3 mm from the centre (h < 0): projected onto the level-0 band
    # (a + dt v)^2 + b^2 <= rho^2, a = -5 mm: dt v >= 5 mm - sqrt(10^2 - 2.7^2) mm = -4.63 mm
    (v, w), status = held_step_command(STAGE, tube, pose, 0.0, (-0.15, 0.2))
    assert status is HeldStepStatus.EMPTY
    after = HeldStep(dt=DT).next_pose(pose, (v, w))
    assert 0.0 <= tube.value(after, DT) < 2.0 * DT * 0.01**2
    assert v == pytest.approx((0.005 - math.sqrt(0.01**2 - 0.0027**2)) / DT, rel=1e-6)
    assert w == pytest.approx(0.2, abs=1e-12)  # the band is in v: omega kept
    ok_tube = ExpertTube([[0, 0, 0], [0.05 * 0.15, 0, 0]], 0.05, rho=0.01, lipschitz=1.0, Q=Q_MAZE)
    (v, w), status = held_step_command(STAGE, ok_tube, pose, 0.0, (0.15, 0.1))
    assert status is HeldStepStatus.OK and (v, w) == (0.15, 0.1)


# ----------------------------------------------------------------------------- the switch
def test_the_held_tube_is_always_trackable_and_its_policy_stands_still():
    pose = [0.3, -0.2, 1.0]
    held = np.repeat(np.array([pose]), 11, axis=0)
    cert = SWITCH.certify(held, 0.05, 0.0, pose)
    assert cert is not None and cert.min_radius == 0.0 and cert.steps == 8
    tube = ExpertTube(held, 0.05, rho=0.0, lipschitz=1.0, Q=Q_MAZE, degenerate=True)
    # any proposal that moves is replaced by the proof's command: v = 0, no turn needed
    (v, w), fallback = SWITCH.command(cert, tube, pose, 0.0, (0.1, 0.3))
    assert fallback and v == 0.0 and w == 0.0
    # turning in place keeps h = 0 (the set is {v = 0} x all omega): accepted
    (v, w), fallback = SWITCH.command(cert, tube, pose, DT, (0.0, 0.5))
    assert not fallback and (v, w) == (0.0, 0.5)


def test_an_untrackable_tube_is_refused():
    # the ego faces +y, the expert leaves along +x at 0.2 m/s at once, rho = 3 cm: docs §2.6's
    # table asks rho >= 10.97 cm at delta = pi / 2 without a hold
    values = np.array([[0.01 * k, 0.0, 0.0] for k in range(11)])
    assert SWITCH.certify(values, 0.05, 0.03, [0.0, 0.0, math.pi / 2]) is None
    assert SWITCH.certify(values, 0.05, 0.12, [0.0, 0.0, math.pi / 2]) is not None
    # negative rho: never
    assert SWITCH.certify(values, 0.05, -0.01, [0.0, 0.0, 0.0]) is None


@given(
    st.floats(-math.pi, math.pi),  # the ego's heading
    st.integers(0, 6),  # expert samples the centre holds first
    st.lists(st.floats(-math.pi, math.pi), min_size=10, max_size=10),  # segment directions
    st.lists(st.floats(0.0, 1.0), min_size=10, max_size=10),  # segment speeds / 0.2 m/s
    st.floats(0.0, 0.15),  # rho
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=8, max_size=8),
)
# hypothesis's counterexample to a membership test with tolerance 1e-12: the held tube (rho = 0)
# accepted v = 9e-6 m/s at the last step, h = -9e-14
@example(0.0, 0, [0.0] * 10, [0.0] * 10, 0.0, [(0.0, 0.0)] * 7 + [(6.103515625e-05, 0.0)])
def test_the_certified_state_keeps_every_held_step_feasible(
    heading, hold, directions, speeds, rho, proposals
):
    """The key property of the switch: from a certified query (a random expert if it is
    trackable, else the held tube), whatever commands the tracker proposes, the sent command
    keeps h(x_{k+1}) >= (1 - alpha dt) h(x_k) and h >= 0 after rps's exact step, at all 8 held
    steps until the next query (docs/guarantee.md §2.4-2.5)."""
    pose = np.array([0.0, 0.0, heading])
    points = [pose.copy()] * (hold + 1)
    for angle, fraction in zip(directions, speeds, strict=True):
        step = 0.05 * 0.2 * fraction * np.array([math.cos(angle), math.sin(angle), 0.0])
        points.append(points[-1] + step)
    values = np.array(points)
    cert = SWITCH.certify(values, 0.05, rho, pose)
    if cert is None:
        values, rho = np.repeat(pose[None], len(values), axis=0), 0.0
        cert = SWITCH.certify(values, 0.05, rho, pose)
    assert cert is not None
    tube = ExpertTube(values, 0.05, rho=rho, lipschitz=1.0, Q=Q_MAZE, degenerate=rho == 0.0)
    model = HeldStep(dt=DT)
    for k, (a, b) in enumerate(proposals):
        tau = k * DT
        h = tube.value(pose, tau)
        proposal = (0.15 * a, 0.7 * b)  # inside U: 0.15 + 0.055 * 0.7 < 0.198
        u, _ = SWITCH.command(cert, tube, pose, tau, proposal)
        assert U.contains(u, tol=1e-12)
        pose = model.next_pose(pose, u)
        h_next = tube.value(pose, tau + DT)
        assert h_next >= (1.0 - 2.0 * DT) * h - 1e-15
        assert h_next >= -1e-15


# ----------------------------------------------------------------------------- keep clear
def _geometry(ego, obstacles):
    xs = [o[0] for o in obstacles]
    ys = [o[1] for o in obstacles]
    th = [o[2] for o in obstacles]
    return _Geometry(ego[0], ego[1], xs, ys, [math.cos(t) for t in th], [math.sin(t) for t in th])


def test_keep_clear_by_hand():
    reach = 0.198 * 8 * DT  # R_e = 5.23 cm
    # obstacle 0 at 0.2 m east of the ego facing it (west), obstacle 1 east of it facing west
    # too (towards obstacle 0, 0.2 m behind it), obstacle 2 at 0.2 m north facing north (away)
    obstacles = [(0.2, 0.0, math.pi), (0.4, 0.0, math.pi), (0.0, 0.2, math.pi / 2)]
    g = _geometry((0.0, 0.0), obstacles)
    near = [True, False, True]  # within r_b = 0.285 m (obstacle 1 is 0.4 m away)
    reference = ((0.0, 0.0), [(o[0], o[1]) for o in obstacles], near)
    dxu = np.array([[0.1, 0.1, 0.1], [0.5, 0.0, 0.0]])
    cut = keep_clear(dxu, g, reference, reach, DT)
    # 0 approaches: cut (its turn kept); 1 drives at the stopped 0 within CASCADE_RADIUS: cut;
    # 2 retreats straight away: kept
    assert CASCADE_RADIUS > 0.2 and cut == 2
    np.testing.assert_array_equal(dxu, [[0.0, 0.0, 0.1], [0.5, 0.0, 0.0]])
    # sideways (perpendicular to the ego's direction) is outside the cone: cut
    g = _geometry((0.0, 0.0), [(0.2, 0.0, math.pi / 2)])
    dxu = np.array([[0.1], [0.0]])
    assert keep_clear(dxu, g, ((0.0, 0.0), [(0.2, 0.0)], [True]), reach, DT) == 1
    # far obstacles are free
    dxu = np.array([[0.1], [0.0]])
    assert keep_clear(dxu, g, ((0.0, 0.0), [(0.2, 0.0)], [False]), reach, DT) == 0


# ----------------------------------------------------------------------------- closed loop
def test_a_trial_with_the_stage_on_judges_every_post_step_state(bindings):
    """6 s of seed 3 at 0.2 m/s with the three switches on: h >= 0 and OA > 0 at every post-step
    state under its own tube, no EMPTY held step, a candidate at every query, counts that add up."""
    params = TrialParameters(
        env_seed=3,
        duration=6.0,
        obstacle_speed=0.2,
        skip_initialization=True,
        **dict.fromkeys(GUARANTEE, True),
    )
    controller = MazeController(params, bindings)
    rec = run_trial(params, bindings, controller=controller)
    counts = rec.metadata["counts"]
    assert set(GUARANTEE_COUNTS) <= set(counts)
    tube = np.isfinite(rec.h)
    assert np.all(np.isfinite(rec.h_post[tube])) and np.all(np.isfinite(rec.oa_post))
    assert np.min(rec.h_post[tube]) >= 0.0 and np.min(rec.oa_post) > 0.0
    assert counts["held_step_empty"] == 0
    assert set(np.unique(rec.held_status[tube]).tolist()) <= {0, 1}
    assert counts["held_step_ok"] + counts["held_step_projected"] == int(tube.sum())
    kinds = rec.candidate[rec.query]
    assert np.all(kinds >= 0) and np.all(rec.candidate[~rec.query] == -1)
    assert counts["queries"] == sum(
        counts[f"candidate_{kind.name.lower()}"] for kind in TubeCandidate
    )
    assert int(rec.fallback.sum()) == counts["policy_fallback"]
    assert counts["obstacle_steps_cut"] == controller.obstacles.steps_cut
    # the campaign summary reads the same counts and judges h_post / oa_post
    from experiments.summary import STAGE_COUNTS, summarize, trial_metrics

    assert tuple(STAGE_COUNTS) == tuple(GUARANTEE_COUNTS)
    metrics = trial_metrics(rec, 0)
    assert metrics.h_ok and metrics.oa_ok and metrics.min_oa <= float(np.min(rec.oa_post))
    summary = summarize([metrics])
    assert summary.stage == {name: counts[name] for name in STAGE_COUNTS}
    assert f"{counts['candidate_new']} new" in summary.markdown()


def test_records_without_the_stage_fields_still_load(tmp_path):
    rec = TrialRecord.empty(3, 5)
    rec.poses[:] = 0.0
    path = rec.save_npz(tmp_path / "new.npz")
    with np.load(path) as data:
        old = {name: data[name] for name in data.files if name not in ("h_post", "candidate")}
    np.savez(tmp_path / "old.npz", **old)
    back = TrialRecord.load(tmp_path / "old.npz")
    assert np.all(np.isnan(back.h_post)) and np.all(back.candidate == -1)
