"""The one-hold robust margin (docs/hardware_like.md, Eq. (3)) and its numbers.

The property: wherever the robust step returns a command it calls feasible (code 0 or 1), the
true next tube value keeps h_{k+1} >= (1 - alpha dt) h_k for the worst displacement of norm
<= margin (along e' + dt v c, the direction that increases |.| the most) and for random ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from experiments.robust_margin import (
    compensation_overrides,
    disturbance_bound,
    min_query_radius,
    noise_bounds,
    robust_sampled_data_step,
)
from rps_shim.hardware_like import HardwareLikeParams
from stl_cbf.errors import ScenarioError

DT, ALPHA = 0.033, 2.0


def _next_h(x, s_next, rho, v, w) -> float:
    p = np.array([x[0] + DT * v * math.cos(x[2]), x[1] + DT * v * math.sin(x[2])]) + w
    return rho * rho - float(np.sum((p - np.asarray(s_next[:2])) ** 2))  # L = 1


@settings(max_examples=300, deadline=None)
@given(
    rho=st.floats(0.01, 0.1),
    frac=st.floats(-0.5, 1.0),  # h_k = frac rho^2 (< 0: the tube already left)
    angle=st.floats(-math.pi, math.pi),
    dist=st.floats(0.0, 1.3),  # |p_k - s(t + dt)| = dist * rho
    heading=st.floats(-math.pi, math.pi),
    v=st.floats(-0.2, 0.2),
    margin=st.floats(0.0, 0.01),
    seed=st.integers(0, 2**16),
)
def test_robust_step_keeps_the_condition_under_any_bounded_displacement(
    rho, frac, angle, dist, heading, v, margin, seed
) -> None:
    h = frac * rho * rho
    s_next = [0.0, 0.0]
    x = [dist * rho * math.cos(angle), dist * rho * math.sin(angle), heading]
    v_new, _, code = robust_sampled_data_step(x, s_next, h, rho, v, 0.0, ALPHA, DT, margin)
    if code == 2:
        return  # best effort: no robust claim
    target = (1 - ALPHA * DT) * h
    move = np.array([x[0] + DT * v_new * math.cos(heading), x[1] + DT * v_new * math.sin(heading)])
    norm = float(np.linalg.norm(move))
    worst = margin * (move / norm if norm > 0 else np.array([1.0, 0.0]))
    assert _next_h(x, s_next, rho, v_new, worst) >= target - 1e-12
    rng = np.random.default_rng(seed)
    for w in rng.normal(size=(8, 2)):
        w *= margin * rng.uniform() / max(np.linalg.norm(w), 1e-300)
        assert _next_h(x, s_next, rho, v_new, w) >= target - 1e-12


def test_no_margin_is_the_maze_step() -> None:
    from stl_cbf.maze.sampled_data import sampled_data_step

    args = ([0.01, -0.005, 0.3], [0.0, 0.0], 0.0004, 0.03, 0.2, 0.5, ALPHA, DT)
    assert robust_sampled_data_step(*args, margin=0.0) == sampled_data_step(*args)


def test_infeasible_margin_is_best_effort() -> None:
    # at a query step (e = 0, h = rho^2) R = rho sqrt(alpha dt) = 0.257 rho = 7.7 mm for 3 cm
    _, _, code = robust_sampled_data_step(
        [0, 0, 0], [0, 0], 0.03**2, 0.03, 0.1, 0, ALPHA, DT, 0.008
    )
    assert code == 2
    _, _, code = robust_sampled_data_step(
        [0, 0, 0], [0, 0], 0.03**2, 0.03, 0.1, 0, ALPHA, DT, 0.007
    )
    assert code in (0, 1)


def test_the_numbers_of_the_docs() -> None:
    bound = disturbance_bound(HardwareLikeParams(), rho=0.03)
    # 2-D Gaussian radius at 99.7 %: sigma sqrt(-2 ln 0.003) = 3.41 sigma; heading z = 2.97
    assert bound.position == pytest.approx(0.001 * math.sqrt(-2 * math.log(0.003)))
    assert bound.position == pytest.approx(0.0034, abs=5e-5)
    assert DT * 0.2 * bound.heading == pytest.approx(0.0002, abs=1e-5)  # 0.2 mm
    # predicted (one step of latency): w_bar = nu_bar + (d + 1) dt v_max phi_bar = 3.8 mm
    assert bound.per_hold == pytest.approx(bound.position + 2 * DT * 0.2 * bound.heading)
    assert bound.per_hold == pytest.approx(0.0038, abs=1e-4)
    assert min_query_radius(bound.per_hold) == pytest.approx(0.0148, abs=5e-4)  # rho >= 15 mm
    assert math.sqrt(ALPHA * DT) == pytest.approx(0.257, abs=5e-4)
    # one uncompensated step of latency: dt (v_max + |s_dot|) = 0.033 * 0.4 = 13.2 mm
    lagless = HardwareLikeParams(position_noise=0, heading_noise=0, time_constant=0)
    assert disturbance_bound(lagless, rho=0.03, compensated=False).per_hold == pytest.approx(0.0132)
    assert min_query_radius(0.0132) == pytest.approx(0.051, abs=1e-3)  # rho >= 5 cm
    # the lag: dt e^(-dt/tau) 0.4 m/s = 9.5 mm at tau = 0.1 s
    lag_only = HardwareLikeParams(position_noise=0, heading_noise=0, latency_steps=0)
    assert disturbance_bound(lag_only, rho=0.03, compensated=False).per_hold == pytest.approx(
        DT * math.exp(-0.33) * 0.4
    )
    with pytest.raises(ValueError, match=r"coverage = 1\.0"):
        disturbance_bound(HardwareLikeParams(), rho=0.03, coverage=1.0)
    with pytest.raises(ScenarioError, match=r"margin = -0\.001"):
        robust_sampled_data_step([0, 0, 0], [0, 0], 0.0, 0.03, 0.1, 0, ALPHA, DT, -0.001)


def test_compensation_overrides_of_each_variant() -> None:
    params = HardwareLikeParams(latency_steps=2, time_constant=0.05)
    nu, phi = noise_bounds(params)
    assert compensation_overrides(params, "plain") == {}
    assert compensation_overrides(None, "both") == {}  # the ideal shim
    model = {"actuation_latency": 2, "actuation_time_constant": 0.05}
    assert compensation_overrides(params, "predictor") == {**model, "latency_predictor": True}
    margin = {"robust_margin": True, "pose_error_bound": nu, "heading_error_bound": phi}
    assert compensation_overrides(params, "margin") == {**model, **margin}
    both = compensation_overrides(params, "both")
    assert both == {**model, **margin, "latency_predictor": True}
    from stl_cbf.maze.parameters import TrialParameters

    TrialParameters(**both)  # valid trial parameters
    with pytest.raises(ValueError, match="variant 'all'"):
        compensation_overrides(params, "all")


def test_reach_variant_and_the_hold_radius_by_hand() -> None:
    """Eq. (H6) at the defaults (1 mm, 0.01 rad, 1 step, tau = 0.1 s): nu_bar = 1 mm
    sqrt(-2 ln 0.003) = 3.4086 mm, phi_bar = 0.01 * 2.9677 = 0.029677 rad, D = dt v_max +
    dt v_max e^(-0.33) / (1 - e^(-0.33)) + 0.1 = 6.6 + 16.882 + 100 mm = 0.123482 m, so
    0.01 + 2 * 0.0034086 + 0.123482 * 0.029677 = 0.020482 m."""
    from experiments.robust_margin import hold_radius
    from stl_cbf.maze.parameters import TrialParameters

    params = HardwareLikeParams()
    assert hold_radius(params) == pytest.approx(0.020482, abs=2e-6)
    noiseless = HardwareLikeParams(position_noise=0.0, heading_noise=0.0)
    assert hold_radius(noiseless) == 0.01  # the floor alone
    reach = compensation_overrides(params, "reach")
    assert reach == {"actuation_latency": 1, "actuation_time_constant": 0.1,
                     "latency_predictor": True, "reachable_hold": True,
                     "hold_radius": hold_radius(params)}  # fmt: skip
    TrialParameters(**reach)  # valid trial parameters


def test_slow_and_turn_variants_add_their_switches_to_clear() -> None:
    """``slow`` = ``clear`` + slow_creep, ``turn`` = ``slow`` + turning_hold, the ``...plan``
    variants with clearance_planner (docs/hardware_like.md, "The slow creep and the turn")."""
    from stl_cbf.maze.parameters import TrialParameters

    params = HardwareLikeParams()
    clear = compensation_overrides(params, "clear")
    assert compensation_overrides(params, "slow") == {**clear, "slow_creep": True}
    slowplan = compensation_overrides(params, "slowplan")
    assert slowplan == {**clear, "slow_creep": True, "clearance_planner": True}
    turn = compensation_overrides(params, "turn")
    assert turn == {**clear, "slow_creep": True, "turning_hold": True}
    turnplan = compensation_overrides(params, "turnplan")
    assert turnplan == {**turn, "clearance_planner": True}
    for overrides in (turn, turnplan, slowplan):
        TrialParameters(**overrides)  # valid trial parameters
    assert "slow_creep" not in clear and "turning_hold" not in compensation_overrides(
        params, "slow"
    )
