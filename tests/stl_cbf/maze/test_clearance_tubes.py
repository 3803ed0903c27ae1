"""``clearance_tubes`` (docs/hardware_like.md, "Tubes thicker than the noise", Eq. (C1)-(C3)).

* the switch's fields are validated (each error names the field and the fix);
* the decision rule by hand, on the controller with a stub actuation model: a trackable expert
  tube thinner than the radius is replaced by the reachable hold only when the hold is thicker,
  every installed tube thinner than the radius is counted, a thick tube is not touched;
* the hold a thin tube is replaced by has rho >= the radius where the scene allows it, and
  rho > 0 is the formula's own robustness (Theorem 3's premise);
* off by default: a trial without the switch takes none of its branches (the same arrays as
  with the reachable hold alone, and no clearance counts);
* end to end, a short trial at 3 mm of pose noise (development seed 1, trial 4, its first 17 s):
  the reachable hold alone leaves h < 0 under thin expert tubes, the switch keeps h >= 0.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.latency import lag_blend
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.reachable_hold import CREEP_SPEED, hold_reference

DT = 0.033
BETA = lag_blend(DT, 0.1)
ON = dict(latency_predictor=True, actuation_time_constant=0.1, reachable_hold=True,
          hold_radius=0.02)  # fmt: skip


def test_bad_switch_values_name_the_field():
    with pytest.raises(ScenarioError, match=r"clearance_tubes .*needs reachable_hold = true"):
        TrialParameters(clearance_tubes=True, clearance_radius=0.01)
    with pytest.raises(ScenarioError, match="needs clearance_radius > 0"):
        TrialParameters(clearance_tubes=True, **ON)
    with pytest.raises(ScenarioError, match=r"clearance_radius = 0\.01 is used only by"):
        TrialParameters(clearance_radius=0.01, **ON)
    with pytest.raises(ScenarioError, match="clearance_radius must be finite"):
        TrialParameters(clearance_tubes=True, clearance_radius=math.inf, **ON)
    with pytest.raises(ScenarioError, match="clearance_tubes must be a bool"):
        TrialParameters(clearance_tubes=1, clearance_radius=0.01, **ON)
    assert TrialParameters().clearance_tubes is False
    assert TrialParameters.paper_literal().clearance_tubes is False
    assert "clearance_tubes" in TrialParameters().additions()


class _Model:
    """A stub of the controller's compensation: the lag check says ``trackable``, the hold has
    radius ``hold_rho`` (None: no hold with rho > 0)."""

    def __init__(self, trackable: bool, hold_rho: float | None) -> None:
        self._trackable, self._hold_rho = trackable, hold_rho
        self.holds = 0

    def trackable(self, tube, pose, alpha, steps):
        return self._trackable

    def hold(self, query, pose, target, static_centers, samples):
        self.holds += 1
        return None if self._hold_rho is None else SimpleNamespace(rho=self._hold_rho)


def _decide(rho: float, trackable: bool, hold_rho: float | None, clearance: bool = True):
    """The controller's ``_reachable_hold`` on a stub model: (chosen hold or None, counts)."""
    from stl_cbf.maze.controller import CLEARANCE_COUNTS, REACHABLE_HOLD_COUNTS, MazeController

    params = TrialParameters(
        **ON, clearance_tubes=clearance, clearance_radius=0.03 if clearance else 0.0
    )
    ctrl = MazeController.__new__(MazeController)  # only the fields the rule reads
    ctrl.params, ctrl.dt, ctrl.tube = params, DT, object()
    ctrl.env = SimpleNamespace(static_centers=np.zeros((0, 2)))
    ctrl.compensation = _Model(trackable, hold_rho)
    ctrl.counts = dict.fromkeys(REACHABLE_HOLD_COUNTS + (CLEARANCE_COUNTS if clearance else ()), 0)
    hold = MazeController._reachable_hold(ctrl, None, rho, [0.0, 0.0, 0.0])
    return hold, ctrl.counts, ctrl.compensation.holds


def test_a_thin_trackable_tube_is_replaced_only_by_a_thicker_hold():
    # radius 30 mm; the expert's tube 5 mm (thin), trackable
    hold, counts, calls = _decide(0.005, True, 0.012)  # the hold is thicker: it replaces
    assert hold is not None and hold.rho == 0.012 and calls == 1
    assert (counts["thin_tube"], counts["thin_replaced"], counts["below_clearance"]) == (1, 1, 1)
    hold, counts, _ = _decide(0.005, True, 0.004)  # thinner: the expert's tube stays
    assert hold is None and (counts["thin_tube"], counts["thin_replaced"]) == (1, 0)
    assert counts["below_clearance"] == 1  # 5 mm < 30 mm: no tube of the radius was found
    hold, counts, _ = _decide(0.005, True, 0.031)  # a hold of the radius: nothing below it
    assert hold.rho == 0.031 and counts["below_clearance"] == 0
    hold, counts, _ = _decide(0.005, True, None)  # no hold with rho > 0
    assert hold is None and counts["thin_replaced"] == 0 and counts["below_clearance"] == 1


def test_thick_tubes_and_the_other_cases_are_as_without_the_switch():
    # a thick trackable tube: untouched, the hold is not even built
    hold, counts, calls = _decide(0.05, True, 0.012)
    assert hold is None and calls == 0 and not any(counts.values())
    # an untrackable tube: the reachable hold's own rule (replaced whenever a hold exists)
    for clearance in (False, True):
        hold, counts, _ = _decide(0.05, False, 0.012, clearance)
        assert hold.rho == 0.012 and counts["untrackable_replaced"] == 1
        assert counts.get("thin_tube", 0) == 0
        assert counts.get("below_clearance", 0) == int(clearance)  # 12 mm < 30 mm
    # the expert holds (rho = 0): the reachable hold, counted below the radius if it is
    hold, counts, _ = _decide(0.0, True, 0.012)
    assert hold.rho == 0.012 and counts["reachable_hold"] == 1 and counts["below_clearance"] == 1
    # without the switch a thin trackable tube is kept and the hold is not built
    hold, counts, calls = _decide(0.005, True, 0.012, clearance=False)
    assert hold is None and calls == 0 and "thin_tube" not in counts


def _start_query():
    """A real expert query of environment 3 from the ego's start cell (its spec, P, OA)."""
    from stl_cbf.maze.environment import generate_environment
    from stl_cbf.maze.expert import ExpertPlanner

    env = generate_environment(3)
    planner = ExpertPlanner(env)
    poses = np.array(env.initial_poses(), dtype=float)
    return env, planner.query(poses[:, 0], poses[:2, 1:].T, False)


def test_the_replacing_hold_reaches_the_radius_where_the_scene_allows():
    env, q = _start_query()
    c, x0 = q.path_distance.center, q.x0
    th = math.atan2(c[1] - x0[1], c[0] - x0[0])
    radius = 0.03
    # from rest facing the goal, OA(x0) > 0.1 m here: the creep reaches the radius with
    # N = ceil(0.03 / (dt v_c)) = ceil(18.18) = 19 steps, rho = 19 * 1.65 mm = 31.35 mm
    assert float(q.signal.exogenous["p0_G"][0]) > 0.1
    ref = hold_reference(q, [x0[0], x0[1], th], [0.0, 0.0], [], beta=BETA, dt=DT,
                         target=radius, static_centers=env.static_centers,
                         samples=17)  # fmt: skip
    assert ref is not None and ref.creep_steps == 19
    assert ref.rho == pytest.approx(19 * DT * CREEP_SPEED, abs=1e-9) and ref.rho >= radius
    # Theorem 3's premise: rho(s, 0) > 0, the formula's robustness of the hold's reference
    # (Delta P at 10 s = the creep's distance straight at c; OA along it is larger)
    assert ref.rho > 0.0


def test_inflation_stops_the_expert_the_radius_clearer_of_an_obstacle():
    """clearance_planner, by hand: a straight corridor along row 0 from (0, 0) to the goal
    (5, 0); a frozen obstacle b = 0.231 m beside the row at a = 0.8 m ahead (in cell (2, 1),
    0.031 m above (2, 0)'s square: not blocking it). The forward signal is truncated where
    min(Delta P, running OA - r) is largest: Delta P = s (the arc length, straight at the goal),
    OA = sqrt((a - s)^2 + b^2) - 0.18, so at the crossing s = (a^2 + b^2 - m^2) / (2 (a + m)),
    m = 0.18 + r: s = 0.3372 m (r = 0), 0.3267 m (r = 0.02); the samples (0.01 m apart) at
    or before it that score best: 0.34 and 0.33 (the running OA is still above the crossing)."""
    from stl_cbf.maze.environment import MazeEnvironment
    from stl_cbf.maze.expert import ExpertPlanner
    from stl_cbf.maze.grid import cell_center
    from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance

    env = MazeEnvironment(static_cells=((6, 4), (6, 3)), obstacle_start_cells=((2, 1),),
                          ego_start_cell=(0, 0), goal_cells=((5, 0),))  # fmt: skip
    above = cell_center((2, 1))
    obstacles = np.array([[above[0], above[1] - 0.2 + 0.031]])
    x0 = np.array([*cell_center((0, 0)), 0.0])
    a, b = 0.8, 0.231
    ends = {}
    for r in (0.0, 0.02):
        q = ExpertPlanner(env, inflation=r).query(x0, obstacles, False)
        assert q.kind == "forward" and q.path_distance.p0 == pytest.approx(2.0)
        m = 0.18 + r
        crossing = (a * a + b * b - m * m) / (2 * (a + m))
        ends[r] = float(q.values[-1, 0] - x0[0])
        assert abs(ends[r] - crossing) < 0.01 and np.all(q.values[:, 1] == x0[1])
        oa = obstacle_avoidance(q.values, env.static_centers, obstacles)
        # the signal keeps OA >= margin + r; rho is psi's (uninflated) robustness >= margin
        assert float(np.min(oa)) >= q.margin + r - 1e-12 and q.rho >= q.margin - 1e-12
        assert q.rho == pytest.approx(min(ends[r], float(np.min(oa))), abs=1e-12)
    assert ends[0.0] == pytest.approx(0.34, abs=1e-9) and ends[0.02] == pytest.approx(
        0.33, abs=1e-9
    )
    # OA(x0) < r: no signal from x0 keeps r clear, the paper's ranking is used (same signal)
    near = np.array([[x0[0], x0[1] + 0.19]])  # OA(x0) = 0.01 < 0.02
    q0 = ExpertPlanner(env).query(x0, near, False)
    q2 = ExpertPlanner(env, inflation=0.02).query(x0, near, False)
    np.testing.assert_array_equal(q0.values, q2.values)
    with pytest.raises(ScenarioError, match="inflation="):
        ExpertPlanner(env, inflation=-0.01)


def _trial(variant: str, duration: float = 17.0):
    """Trial 4 of the development seed (campaign seed 1), its first ``duration`` s, at the
    sweep's level 3 mm / 0 steps with the sweep's variant's switches."""
    import rps_shim
    from experiments.robust_margin import compensation_overrides
    from experiments.runner import trial_seeds
    from experiments.worker import robotarium_bindings
    from rps_shim import hardware_like
    from stl_cbf.maze.trial import run_trial

    env_seed, sim_seed = trial_seeds(1, 4)
    hw = hardware_like.HardwareLikeParams(position_noise=0.003, heading_noise=0.03,
                                          latency_steps=0)  # fmt: skip
    params = TrialParameters(env_seed=env_seed, duration=duration, skip_initialization=True,
                             **compensation_overrides(hw, variant))  # fmt: skip
    with rps_shim.headless(True), rps_shim.rng_scope(sim_seed), hardware_like.active(hw):
        return run_trial(params, robotarium_bindings())


def test_end_to_end_at_3mm_noise_thick_tubes_keep_h_where_thin_ones_break():
    reach, clear = _trial("reach"), _trial("clear")
    radius = clear.metadata["params"]["clearance_radius"]
    # Eq. (H6) at 3 mm / 0 steps: 0.01 + 2 nu + phi D, nu = 3 mm * sqrt(-2 ln 0.003) = 10.23 mm,
    # phi = 0.03 * 2.968 = 0.0890 rad, D = 16.88 mm (coast of 0.2 m/s) + 0.1 m = 0.1169 m
    assert radius == pytest.approx(0.01 + 2 * 0.010228 + 0.08905 * 0.11688, abs=2e-5)
    assert np.nanmin(reach.h_post) < 0.0  # the thin expert tubes break under the noise
    assert np.nanmin(clear.h_post) >= 0.0 and np.nanmin(clear.h) >= 0.0
    counts = clear.metadata["counts"]
    assert counts["thin_tube"] >= 1 and counts["thin_replaced"] >= 1
    # every query that installed a tube thinner than the radius is counted
    rho = clear.rho[clear.query]
    assert counts["below_clearance"] == int(np.sum((rho >= 0.0) & (rho < radius)))
    assert np.all(rho[np.isfinite(rho)] > 0.0)  # every installed tube is a real one


def test_off_by_default_takes_none_of_its_branches():
    # clear differs from reach only by the switch; on a trial with no thin trackable tube in its
    # first 3 s the two give the same arrays, and reach's counts have no clearance entries
    reach, clear = _trial("reach", 3.0), _trial("clear", 3.0)
    assert "thin_tube" not in reach.metadata["counts"]
    assert clear.metadata["counts"]["thin_tube"] == 0
    for name in ("poses", "commands", "h", "rho_active"):
        np.testing.assert_array_equal(getattr(reach, name), getattr(clear, name))
