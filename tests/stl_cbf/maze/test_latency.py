"""The latency predictor and the robust margin as switches of the maze trial.

* the predictor is exact on a noiseless latency-and-lag model: against the shim's hardware-like
  mode (an independent implementation of the same model) to 1e-12, and against the closed form
  of a constant command from rest (theory, below);
* the hold step through the lag keeps the one-step condition for the applied speed (property);
* the margin's values by hand from the derivation of docs/hardware_like.md;
* the switches off, and on with a zero model, leave the trial bit-identical.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.latency import HoldCompensation, LatencyPredictor, lag_blend
from stl_cbf.maze.parameters import TrialParameters
from stl_cbf.maze.robust_margin import h_error, hold_margin

DT, ALPHA = 0.033, 2.0


def _inside_u(rng, n):
    """n commands inside U and the wheel cap (so neither saturation nor clipping acts)."""
    comp = HoldCompensation(TrialParameters(robust_margin=False), DT)
    return [comp._clip(rng.uniform(-0.2, 0.2), rng.uniform(-0.8, 0.8)) for _ in range(n)]


@pytest.mark.parametrize(("latency", "tau"), [(0, 0.1), (1, 0.0), (2, 0.1), (4, 0.05)])
def test_predictor_is_exact_on_the_shims_noiseless_latency_model(latency, tau):
    import rps_shim
    from rps_shim import hardware_like
    from rps_shim.robotarium import Robotarium

    params = hardware_like.HardwareLikeParams(
        position_noise=0.0, heading_noise=0.0, latency_steps=latency, time_constant=tau,
        dead_zone_v=0.0, dead_zone_omega=0.0,
    )  # fmt: skip
    commands = _inside_u(np.random.default_rng(latency), 120)
    with rps_shim.headless(True), hardware_like.active(params):
        r = Robotarium(number_of_robots=1, show_figure=False, sim_in_real_time=False,
                       initial_conditions=np.array([[0.1], [-0.2], [0.4]]),
                       skip_initialization=True)  # fmt: skip
    predictor = LatencyPredictor(latency, tau, r.TIME_STEP)
    predicted, poses = [], []
    for u in commands:
        x = r.get_poses()[:, 0].tolist()
        poses.append(x)
        predicted.append(predictor.predict(x)[0])
        predictor.sent(*u)
        r.set_velocities(np.arange(1), np.array(u).reshape(2, 1))
        r.step()
    for k in range(len(commands) - latency):
        assert np.allclose(predicted[k][:2], poses[k + latency][:2], rtol=0, atol=1e-12)
        dth = predicted[k][2] - poses[k + latency][2]
        assert abs(math.atan2(math.sin(dth), math.cos(dth))) <= 1e-12


@pytest.mark.parametrize(("latency", "tau", "k"), [(2, 0.1, 5), (1, 0.2, 9), (3, 0.0, 4)])
def test_predictor_matches_the_closed_form_of_a_constant_command(latency, tau, k):
    # A constant command u sent from rest at every step: the applied speed over step j is
    # w_j = u (1 - q^(j - d + 1)) for j >= d (0 before), q = exp(-dt / tau); so after n = k + d
    # steps on a straight line x = dt u sum_{j=d}^{n-1} (1 - q^(j-d+1)) = dt u (m - q (1 - q^m) /
    # (1 - q)), m = n - d = k (q = 0 for tau = 0: x = dt u k).
    u = 0.1
    q = math.exp(-DT / tau) if tau else 0.0
    want = DT * u * (k - (q * (1 - q**k) / (1 - q) if q else 0.0))
    predictor = LatencyPredictor(latency, tau, DT)
    x = [0.0, 0.0, 0.0]
    for _ in range(k):
        predictor.sent(u, 0.0)  # the pose at the measurement stays at 0: only the prediction
    ahead, speed = predictor.predict(x)
    # predict() runs the d pending commands from the pose measured after k sent ones; with the
    # first k - d already acted (the pose did not move here), subtract what they moved
    moved = DT * u * ((k - latency) - (q * (1 - q ** (k - latency)) / (1 - q) if q else 0.0))
    assert ahead[0] == pytest.approx(want - moved, rel=1e-12, abs=1e-15)
    assert ahead[1] == 0.0 and ahead[2] == 0.0
    assert speed[0] == pytest.approx(u * (1 - q**k), rel=1e-12)  # w_{k+d-1}, k commands acted
    assert lag_blend(DT, tau) == pytest.approx(1 - q)


def _params(**kw):
    return TrialParameters(**kw)


def test_margin_by_hand_from_the_derivation():
    # nu_bar = 3.4 mm, phi_bar = 0.03 rad, one step of latency, lag tau = 0.1 s, v_max = 0.2:
    # the heading term dt v_max phi_bar = 0.033 * 0.2 * 0.03 = 0.198 mm;
    # not predicted: + d dt (v_max + |s_dot|) = 0.033 * 0.4 = 13.2 mm
    #                + dt exp(-dt/tau) 2 v_max = 0.033 * 0.71892 * 0.4 = 9.4897 mm -> 26.288 mm
    w, eps = hold_margin(0.0034, 0.03, dt=DT, v_max=0.2, latency_steps=1, time_constant=0.1,
                         predicted=False, reference_speed=0.2)  # fmt: skip
    assert w == pytest.approx(0.0034 + 0.000198 + 0.0132 + 0.033 * math.exp(-0.33) * 0.4)
    assert w == pytest.approx(0.026288, abs=1e-6) and eps == 0.0034
    # predicted: eps = 3.4 + 1 * 0.198 mm, w_bar = 3.4 + 2 * 0.198 mm
    w, eps = hold_margin(0.0034, 0.03, dt=DT, v_max=0.2, latency_steps=1, time_constant=0.1,
                         predicted=True, reference_speed=0.2)  # fmt: skip
    assert (w, eps) == (pytest.approx(0.003796), pytest.approx(0.003598))
    # gamma = 2 L rho eps + L^2 eps^2 at rho = 3 cm: 2 * 0.03 * 0.003598 + 0.003598^2
    assert h_error(0.03, 0.003598) == pytest.approx(2.2882e-4, abs=1e-8)
    comp = HoldCompensation(
        _params(robust_margin=True, latency_predictor=True, pose_error_bound=0.0034,
                heading_error_bound=0.03, actuation_latency=1, actuation_time_constant=0.1), DT
    )  # fmt: skip
    assert (comp.margin, comp.eps) == (pytest.approx(0.003796), pytest.approx(0.003598))


@settings(max_examples=300, deadline=None)
@given(
    rho=st.floats(0.02, 0.1),
    frac=st.floats(0.0, 1.0),
    angle=st.floats(-math.pi, math.pi),
    dist=st.floats(0.0, 1.0),
    heading=st.floats(-math.pi, math.pi),
    v=st.floats(-0.2, 0.2),
    w_prev=st.floats(-0.2, 0.2),
    tau=st.sampled_from([0.0, 0.05, 0.1, 0.2]),
)
def test_hold_step_through_the_lag_keeps_the_condition_for_the_applied_speed(
    rho, frac, angle, dist, heading, v, w_prev, tau
):
    comp = HoldCompensation(_params(latency_predictor=True, actuation_time_constant=tau), DT)
    comp._speed = [w_prev, 0.0]  # w_{k+d-1}, as predict() leaves it
    h = frac * rho * rho
    x = [dist * rho * math.cos(angle), dist * rho * math.sin(angle), heading]
    if h > rho * rho - x[0] ** 2 - x[1] ** 2:  # the state must be consistent with h
        h = rho * rho - x[0] ** 2 - x[1] ** 2
    u_v, u_w, code = comp.hold_step(x, [0.0, 0.0], h, rho, v, 0.0, ALPHA, DT, 0.2)
    assert abs(u_v) <= 0.2 + 1e-12 and abs(u_w) <= math.pi / 4 + 1e-12
    if code == 2:
        return
    beta = lag_blend(DT, tau)
    applied = (1 - beta) * w_prev + beta * u_v
    p = (x[0] + DT * applied * math.cos(heading), x[1] + DT * applied * math.sin(heading))
    assert rho * rho - p[0] ** 2 - p[1] ** 2 >= (1 - ALPHA * DT) * h - 1e-12


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-0.2, 0.2), w=st.floats(-0.5, 0.5), wv=st.floats(-0.2, 0.2),
       ww=st.floats(-0.5, 0.5), tau=st.floats(0.0, 0.3))  # fmt: skip
def test_unlag_blends_to_the_wanted_speed_when_it_can(v, w, wv, ww, tau):
    comp = HoldCompensation(_params(latency_predictor=True, actuation_time_constant=tau), DT)
    comp._speed = [wv, ww]
    v, w = comp._clip(v, w)  # a filtered command: inside U
    u_v, u_w = comp.unlag(v, w)
    beta = lag_blend(DT, tau)
    want_v, want_w = (v - (1 - beta) * wv) / beta, (w - (1 - beta) * ww) / beta
    if comp._clip(want_v, want_w) == (want_v, want_w):  # reachable within U: exactly it
        assert (1 - beta) * wv + beta * u_v == pytest.approx(v, abs=1e-12)
        assert (1 - beta) * ww + beta * u_w == pytest.approx(w, abs=1e-12)
    assert comp._clip(u_v, u_w) == (u_v, u_w)  # always inside U


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"robust_margin": True, "sampled_data": False}, "needs sampled_data = true"),
        ({"pose_error_bound": 0.003}, "pose_error_bound = 0.003 is used only by robust_margin"),
        ({"actuation_latency": 1}, "actuation_latency = 1 is used only by robust_margin or"),
        ({"latency_predictor": True, "actuation_latency": 1.0}, "must be an int in [0, 30]"),
        ({"latency_predictor": True, "actuation_latency": 31}, "got 31"),
        ({"robust_margin": True, "pose_error_bound": -1e-3}, "pose_error_bound must be finite"),
        ({"latency_predictor": True, "actuation_time_constant": math.inf}, "finite and >= 0"),
        ({"robust_margin": 1}, "robust_margin must be a bool"),
    ],
)
def test_bad_switch_values_name_the_field(changes, fragment):
    with pytest.raises(ScenarioError) as err:
        TrialParameters(**changes)
    assert fragment in str(err.value)


def test_switches_are_additions_off_by_default_and_in_paper_literal():
    from stl_cbf.maze.parameters import ADDITIONS

    for name in ("robust_margin", "latency_predictor"):
        assert name in ADDITIONS
        assert getattr(TrialParameters(), name) is False
        assert getattr(TrialParameters.paper_literal(), name) is False


def _trial(**changes):
    import rps_shim
    from experiments.worker import robotarium_bindings
    from stl_cbf.maze.trial import run_trial

    params = TrialParameters(env_seed=3, duration=6.0, skip_initialization=True, **changes)
    with rps_shim.headless(True), rps_shim.rng_scope(5):
        return run_trial(params, robotarium_bindings())


def test_switches_off_or_on_with_a_zero_model_leave_the_trial_bit_identical():
    base = _trial()
    neutral = _trial(robust_margin=True, latency_predictor=True)  # d = 0, tau = 0, bounds 0
    for name in ("poses", "commands", "h", "oa"):
        assert np.array_equal(getattr(base, name), getattr(neutral, name), equal_nan=True), name
    moved = _trial(latency_predictor=True, actuation_latency=2, actuation_time_constant=0.1)
    assert not np.array_equal(base.commands, moved.commands)
