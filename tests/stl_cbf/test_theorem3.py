"""Theorem 3 (thm:valid_tvcbf): h(z(t), t) >= 0 on the norm window implies rho(z, 0) >= 0.

Over a catalogue of specs built with the STL helper's formulas: an expert s with rho(s, 0) >= 0
gives the tube h of Eq. (18) (:meth:`ExpertTube.from_spec`); every signal z that
stays in the tube at the window's samples — anywhere inside, on the boundary, arbitrary in the
components Q ignores and outside the window — satisfies the spec.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from stl_cbf import (
    Always,
    BallDistance,
    BoxDistance,
    Eventually,
    ExpertTube,
    HalfspaceDistance,
    LinearPredicate,
    Signal,
    TubeError,
    Until,
)

DT = 0.25  # [s]
T = 21  # samples: 5 s of signal; every window below ends by 4 s
Q_PLANAR = np.diag([1.0, 1.0, 0.0])  # the paper's weighting: heading ignored
I3 = np.eye(3)

in_ball = BallDistance([0.0, 0.0], 1.0, dims=(0, 1))
obstacle = BallDistance([2.0, 2.0], 0.5, dims=(0, 1))
right_half = LinearPredicate([1.0], 0.1, dims=(0,))  # x0 >= 0.1
below = HalfspaceDistance([0.0, 1.0], 0.8, dims=(0, 1))  # x1 <= 0.8
goal = BoxDistance([0.5, 0.5], [1.5, 1.5], dims=(0, 1))
heading = LinearPredicate([1.0], -1.0, dims=(2,))  # theta >= -1: needs Q to weight theta


def _line(start, end):
    k = np.linspace(0.0, 1.0, T)[:, None]
    return np.asarray(start, dtype=float) + k * (np.asarray(end) - np.asarray(start))


# (spec, Q, nominal expert (T, 3)) — each nominal expert satisfies its spec with margin.
CATALOGUE = {
    "always_ball": (Always(in_ball, 0, 3), Q_PLANAR, _line([0, 0, 0], [0.3, 0.2, 5])),
    "eventually_box": (Eventually(goal, 1, 4), Q_PLANAR, _line([0, 0, 0], [1.2, 1.1, 0])),
    "avoid_and_reach": (
        Always(~obstacle, 0, 4) & Eventually(goal, 2, 4) & Always(below, 0, 2),
        Q_PLANAR,
        _line([0, -0.5, 0], [1.0, 1.0, 0]),
    ),
    "until": (Until(in_ball, goal, 0.5, 3), Q_PLANAR, _line([0.2, 0.2, 0], [1.0, 1.0, 0])),
    "always_eventually": (
        Always(Eventually(right_half, 0, 1), 0, 2) | Always(below, 0, 1),
        Q_PLANAR,
        _line([0.5, 0, 0], [0.8, 0.2, 0]),
    ),
    "not_until": (
        ~Until(~in_ball, ~below, 0, 2),
        Q_PLANAR,
        _line([0.1, 0.1, 0], [0.2, 0.3, 0]),
    ),
    "heading_weighted": (
        Always(heading & in_ball, 0, 2) & Eventually(right_half, 0, 3),
        I3,
        _line([0.0, 0.0, 0.0], [0.5, 0.0, 0.5]),
    ),
}


def _q_norm(v: np.ndarray, Q: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ki,ij,kj->k", v, Q, v))


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_nominal_experts_satisfy_their_specs(name):
    spec, Q, values = CATALOGUE[name]
    assert spec.robustness(Signal(values, DT), 0) > 0.0
    bound = spec.lipschitz_bound(Q, dt=DT)
    assert math.isfinite(bound.constant) and bound.window[1] <= (T - 1) * DT


@pytest.mark.parametrize("name", list(CATALOGUE))
@given(data=st.data())
def test_signals_inside_the_tube_satisfy_the_spec(name, data):
    spec, Q, nominal = CATALOGUE[name]
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label="seed"))
    # expert: the nominal one, perturbed; kept only if it still satisfies the spec
    expert = nominal + data.draw(st.floats(0.0, 0.3), label="expert noise") * rng.normal(
        size=nominal.shape
    )
    expert_signal = Signal(expert, DT)
    assume(spec.robustness(expert_signal, 0) >= 0.0)
    tube = ExpertTube.from_spec(spec, expert_signal, Q)
    rho, L = tube.rho, tube.lipschitz
    a, b = tube.window
    # z: inside the tube at every window sample, at a radius fraction in [0, 1] (1 = boundary)
    fraction = data.draw(st.sampled_from([0.0, 0.5, 0.99, 1.0]) | st.floats(0.0, 1.0))
    direction = rng.normal(size=expert.shape)
    if np.linalg.matrix_rank(Q) < 3:  # components Q ignores: arbitrary values
        direction[:, 2] *= 100.0
    norms = _q_norm(direction, Q)
    assert L > 0 and np.all(norms > 0)  # every catalogue spec reads the state
    z = expert + (fraction * rho / L / norms)[:, None] * direction
    # outside the window (samples after b): anything
    times = np.arange(T) * DT
    outside = (times < a - 1e-9) | (times > b + 1e-9)
    z[outside] += 10.0 * rng.normal(size=z[outside].shape)
    # premise of Theorem 3, checked with the tube itself (rounding at the boundary allowed)
    h = np.array([tube.value(z[k], times[k]) for k in range(T) if not outside[k]])
    assert np.all(h >= -1e-12 * max(1.0, rho**2))
    # conclusion
    assert spec.robustness(Signal(z, DT), 0) >= -1e-9


def test_the_tube_is_tight_for_a_linear_predicate():
    # G[0,2](x0 >= 0.1), expert x0 = 0.3: rho = 0.2, L = 1. A signal just outside the tube
    # (x0 = 0.3 - 1.01 * 0.2 = 0.098 at one window sample) violates: the radius rho / L is sharp.
    spec = Always(right_half, 0, 2)
    expert = np.tile([0.3, 0.0, 0.0], (T, 1))
    tube = ExpertTube.from_spec(spec, Signal(expert, DT), Q_PLANAR)
    assert (tube.rho, tube.lipschitz) == pytest.approx((0.2, 1.0))
    z = expert.copy()
    z[4, 0] = 0.3 - 1.01 * 0.2
    assert tube.value(z[4], 4 * DT) < 0
    assert spec.robustness(Signal(z, DT), 0) == pytest.approx(-0.002)


def test_a_violating_expert_gives_no_tube():
    spec = Always(right_half, 0, 2)
    with pytest.raises(TubeError, match="negative"):
        ExpertTube.from_spec(spec, Signal(np.zeros((T, 3)), DT), Q_PLANAR)


@pytest.mark.parametrize("mode", ["project", "qp"])
def test_filtered_closed_loop_stays_in_the_tube(mode):
    # First part of Theorem 3 with Theorem 1 (thm:cbf_condition): for a single integrator
    # (g g^T = I, Assumption 1) the filter keeps h(x(t), t) >= 0 while u_nom pushes out of the
    # tube. Forward Euler at dt = 1 ms adds O(dt^2) per step; the input box is large enough
    # (the expert moves at 0.13 m/s) that the filter never has to clip.
    from stl_cbf import BoxInputSet, CBFFilter, SingleIntegrator

    spec = Always(in_ball, 0, 4)
    expert = _line([0, 0, 0], [0.6, -0.3, 0])[:, :2]  # 0.67 m in 5 s; rho = 1 - 0.8 * 0.67
    tube = ExpertTube.from_spec(spec, Signal(expert, DT), None)
    model = SingleIntegrator(2)
    filt = CBFFilter(model, input_set=BoxInputSet([-2, -2], [2, 2]), mode=mode)
    x, dt = expert[0] + [0.05, 0.0], 1e-3
    lowest = math.inf
    for k in range(4000):  # 4 s
        t = k * dt
        away = (x - tube.reference(t)[0]) * 50.0 + [0.0, 1.0]  # push out of the tube
        result = filt.filter_tube(x, t, away, tube)
        assert result.status.name == "OK"
        x = model.step(x, result.u, dt)
        lowest = min(lowest, tube.value(x, t + dt))
    assert lowest >= -1e-5
    assert lowest <= 0.01 * tube.rho**2  # the nominal command did drive it to the boundary
