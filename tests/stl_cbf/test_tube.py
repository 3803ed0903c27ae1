"""ExpertTube: h of Eq. (18), its derivatives, interpolation and horizon rules."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf import ExpertTube, TubeError
from stl_cbf.tube import DegenerateTubeWarning

Q_PAPER = np.diag([1.0, 1.0, 0.0])  # Eq. (29)

# A 3-sample expert, dt = 0.5 s: s(0) = (0, 0, 0), s(0.5) = (1, 0, 0.3), s(1) = (1, 2, -0.3).
EXPERT = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [1.0, 2.0, -0.3]])


def make_tube(**kwargs):
    params = {"dt": 0.5, "rho": 0.5, "lipschitz": 2.0, "Q": Q_PAPER} | kwargs
    return ExpertTube(EXPERT, **params)


def test_value_by_hand():
    # t = 0.25: s = (0.5, 0, 0.15). x = (0.6, 0.1, 3): e_Q = (0.1, 0.1, ignored),
    # h = 0.5^2 - 2^2 (0.01 + 0.01) = 0.25 - 0.08 = 0.17.
    assert make_tube().value([0.6, 0.1, 3.0], 0.25) == pytest.approx(0.17)


def test_gradient_by_hand():
    # Same point: dh/dx = -2 L^2 Q e = -8 (0.1, 0.1, 0) = (-0.8, -0.8, 0);
    # s_dot on [0, 0.5) = (2, 0, 0.6): dh/dt = 2 L^2 e^T Q s_dot = 8 (0.1 * 2) = 1.6.
    dh_dx, dh_dt = make_tube().gradient([0.6, 0.1, 3.0], 0.25)
    np.testing.assert_allclose(dh_dx, [-0.8, -0.8, 0.0])
    assert dh_dt == pytest.approx(1.6)


def test_reference_interpolates_and_uses_the_right_derivative_at_knots():
    tube = make_tube()
    s, s_dot = tube.reference(0.75)  # halfway along segment 1
    np.testing.assert_allclose(s, [1.0, 1.0, 0.0])
    np.testing.assert_allclose(s_dot, [0.0, 4.0, -1.2])
    s, s_dot = tube.reference(0.5)  # the knot: value s_1, slope of segment 1 (right derivative)
    np.testing.assert_allclose(s, EXPERT[1])
    np.testing.assert_allclose(s_dot, [0.0, 4.0, -1.2])
    # 3 * 0.1 / 0.1 rounds below 3 in floating point; still treated as the knot t = 0.3 s
    tube10 = ExpertTube(np.arange(8.0)[:, None] ** 2, dt=0.1, rho=1.0, lipschitz=1.0)
    _, slope = tube10.reference(3 * 0.1)
    np.testing.assert_allclose(slope, [(16.0 - 9.0) / 0.1])


def test_beyond_the_horizon_the_last_sample_is_held():
    tube = make_tube()
    assert tube.horizon == pytest.approx(1.0)
    for t in (1.0, 1.3, 100.0):
        s, s_dot = tube.reference(t)
        np.testing.assert_allclose(s, EXPERT[-1])
        np.testing.assert_allclose(s_dot, [0.0, 0.0, 0.0])
        assert tube.gradient(EXPERT[-1] + [0.1, 0.0, 0.0], t)[1] == 0.0


def test_single_sample_expert_is_a_constant_tube():
    tube = ExpertTube(np.array([[1.0, 2.0]]), dt=0.1, rho=0.3, lipschitz=1.0)
    assert tube.value([1.0, 2.0], 5.0) == pytest.approx(0.09)
    assert tube.gradient([1.1, 2.0], 0.0)[1] == 0.0


@given(
    x=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
    t=st.floats(0.0, 1.2),
    q=st.lists(st.floats(0, 2), min_size=3, max_size=3),
)
def test_derivatives_match_finite_differences(x, t, q):
    # Central differences in x (h is quadratic: exact up to rounding); the second-order forward
    # difference in t, inside one segment (h is quadratic in t there too, so it is exact).
    tube = make_tube(Q=np.diag(q) + 0.1 * np.ones((3, 3)))  # a non-diagonal PSD Q
    x = np.array(x)
    dh_dx, dh_dt = tube.gradient(x, t)
    eps = 1e-6
    for i in range(3):
        step = np.zeros(3)
        step[i] = eps
        numeric = (tube.value(x + step, t) - tube.value(x - step, t)) / (2 * eps)
        assert dh_dx[i] == pytest.approx(numeric, abs=1e-6)
    k = min(int(t / 0.5 + 1e-9), 2)
    t_end = 0.5 * (k + 1) if k < 2 else math.inf
    if t + 2 * eps < t_end:
        h0, h1, h2 = (tube.value(x, t + j * eps) for j in range(3))
        numeric_t = (-3 * h0 + 4 * h1 - h2) / (2 * eps)
        assert dh_dt == pytest.approx(numeric_t, abs=1e-4)


def test_evaluate_returns_value_and_gradient_together():
    tube = make_tube()
    h, dh_dx, dh_dt = tube.evaluate([0.6, 0.1, 3.0], 0.25)
    assert dh_dt == pytest.approx(tube.gradient([0.6, 0.1, 3.0], 0.25)[1])
    assert h == pytest.approx(tube.value([0.6, 0.1, 3.0], 0.25))
    np.testing.assert_allclose(dh_dx, tube.gradient([0.6, 0.1, 3.0], 0.25)[0])


def test_negative_expert_robustness_is_an_error_that_says_so():
    with pytest.raises(TubeError, match=r"rho\(s, 0\) = -0.01 is negative.*violates"):
        make_tube(rho=-0.01)
    # rho = 0 is allowed (Theorem 3), with a warning unless degenerate=True says it is meant
    with pytest.warns(DegenerateTubeWarning, match="rho = 0.*degenerate=True"):
        assert make_tube(rho=0.0).value(EXPERT[0], 0.0) == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert make_tube(rho=0.0, degenerate=True).value(EXPERT[0], 0.0) == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0.0}, "dt = 0.0"),
        ({"lipschitz": -1.0}, "lipschitz = -1.0"),
        ({"rho": float("nan")}, "finite"),
        ({"Q": np.ones((2, 2))}, "shape"),
        ({"Q": np.array([[1.0, 1.0, 0], [0, 1, 0], [0, 0, 1]])}, "symmetric"),
        ({"Q": np.diag([1.0, -1.0, 0.0])}, "positive semidefinite"),
    ],
)
def test_bad_tube_parameters(kwargs, match):
    with pytest.raises(TubeError, match=match):
        make_tube(**kwargs)


def test_bad_queries():
    tube = make_tube()
    with pytest.raises(TubeError, match=r"t = -0\.1"):
        tube.value(EXPERT[0], -0.1)
    with pytest.raises(TubeError, match="x has 2 entries"):
        tube.value([0.0, 0.0], 0.0)
    for query in (tube.value, tube.gradient, tube.evaluate_floats):  # NaN h would pass silently
        with pytest.raises(TubeError, match=r"x = \[nan, 0\.0, 0\.0\] is not finite"):
            query(np.array([np.nan, 0.0, 0.0]), 0.25)
    with pytest.raises(TubeError, match="non-finite"):
        ExpertTube(np.array([[0.0, np.nan]]), dt=0.1, rho=1.0, lipschitz=1.0)


# ------------------------------------------------------------------ from_spec (duck-typed spec)
@dataclass(frozen=True)
class _Bound:
    constant: float
    window: tuple[float, float]


class _StubSpec:
    """G[0, b](x0 >= 0) by hand: rho = min over the window of x0, L = 1, window [0, b]."""

    def __init__(self, b: float) -> None:
        self.b = b

    def robustness(self, signal, t=0):
        k = round(self.b / signal.dt)
        return float(np.min(signal.values[t : t + k + 1, 0]))

    def lipschitz_bound(self, Q):
        return _Bound(1.0, (0.0, self.b))

    def __str__(self):
        return f"G[0,{self.b:g}](x0 >= 0)"


@dataclass
class _Sig:
    values: np.ndarray
    dt: float


def test_from_spec_uses_robustness_and_lipschitz_bound():
    signal = _Sig(np.column_stack([np.linspace(0.2, 0.4, 11), np.zeros(11)]), 0.1)
    tube = ExpertTube.from_spec(_StubSpec(1.0), signal, Q=None)
    assert tube.rho == pytest.approx(0.2)
    assert tube.lipschitz == 1.0
    assert tube.window == (0.0, 1.0)


def test_from_spec_rejects_an_expert_shorter_than_the_norm_window():
    signal = _Sig(np.column_stack([np.linspace(0.2, 0.4, 11), np.zeros(11)]), 0.1)  # last t = 1 s
    with pytest.raises(TubeError, match=r"shorter than the norm window \[0, 1.5\].*16 samples"):
        ExpertTube.from_spec(_StubSpec(1.5), signal)


def test_from_spec_rejects_a_violating_expert():
    signal = _Sig(np.column_stack([np.linspace(-0.1, 0.4, 11), np.zeros(11)]), 0.1)
    with pytest.raises(TubeError, match="negative"):
        ExpertTube.from_spec(_StubSpec(1.0), signal)


def test_from_spec_with_the_stl_formulas_uses_the_sample_grid_window():
    from stl_cbf import Always, BallDistance, Signal

    # G[0, 0.3 s] at dt = 0.25 s reads samples 0..1 (0.3 / 0.25 rounds to 1 sample): a 2-sample
    # expert is long enough, a 1-sample expert is not.
    spec = Always(BallDistance([0.0, 0.0], 1.0), 0, 0.3)
    tube = ExpertTube.from_spec(spec, Signal([[0.0, 0.0], [0.5, 0.0]], 0.25))
    assert tube.window == (0.0, 0.25)
    assert tube.rho == pytest.approx(0.5) and tube.lipschitz == 1.0
    with pytest.raises(TubeError, match=r"\(1 samples, last at t = 0 s\) is shorter"):
        ExpertTube.from_spec(spec, Signal([[0.0, 0.0]], 0.25))


def test_from_spec_rejects_an_infinite_lipschitz_bound():
    from stl_cbf import Always, LinearPredicate, Signal

    # theta >= 0 under Q = diag(1, 1, 0): the predicate reads a component Q ignores, L = inf
    spec = Always(LinearPredicate([1.0], 0.0, dims=(2,)), 0, 1)
    with pytest.raises(TubeError, match="infinite"):
        ExpertTube.from_spec(spec, Signal(np.ones((5, 3)), 0.25), Q_PAPER)


def test_from_spec_rejects_an_unbounded_window():
    from stl_cbf import Always, BallDistance, Signal

    spec = Always(BallDistance([0.0, 0.0], 1.0), 0, math.inf)
    with pytest.raises(TubeError, match="unbounded"):
        ExpertTube.from_spec(spec, Signal(np.zeros((5, 2)), 0.25))


# ------------------------------------------------------------------ regressions (issue 10, bug 5)
def test_infinite_time_holds_the_last_sample():
    # t = +inf is beyond the horizon: s(t) = s_{T-1} = (1, 2, -0.3), s_dot = 0 (int() overflowed)
    tube = make_tube()
    x = [1.0, 2.5, 0.0]
    assert tube.value(x, math.inf) == tube.value(x, 10.0) == 0.25 - 4.0 * 0.25  # rho^2 - L^2 e^2
    s, s_dot = tube.reference(math.inf)
    np.testing.assert_array_equal(s, EXPERT[-1])
    np.testing.assert_array_equal(s_dot, np.zeros(3))
    with pytest.raises(TubeError, match="t = nan"):
        tube.value(x, math.nan)


def test_numpy_integers_are_real_numbers():
    tube = ExpertTube(EXPERT, dt=np.int64(1), rho=np.int64(1), lipschitz=np.int32(2), Q=Q_PAPER)
    assert (tube.dt, tube.rho, tube.lipschitz) == (1.0, 1.0, 2.0)
    assert tube.value(np.array([0, 0, 0]), 0.0) == 1.0


@pytest.mark.parametrize(
    "x",
    [["0", "0", "0"], [True, False, False], [1j, 0.0, 0.0], np.array(["0", "0", "0"]), "abc"],
)
def test_state_of_strings_bools_or_complex_is_an_error(x):
    with pytest.raises(TubeError, match=r"real number|state vector"):
        make_tube().value(x, 0.0)


@pytest.mark.parametrize(
    "values, match",
    [
        (np.zeros((3, 0)), r"shape \(3, 0\).*n >= 1"),
        ([["0", "1"]], "dtype"),
        ([[True, False]], "dtype"),
        ([[1j, 0.0]], "dtype"),
    ],
)
def test_expert_of_dimension_zero_or_not_real_is_an_error(values, match):
    with pytest.raises(TubeError, match=match):
        ExpertTube(values, dt=0.5, rho=1.0, lipschitz=1.0)


@pytest.mark.parametrize("kwargs", [{"rho": "0.5"}, {"lipschitz": True}, {"dt": "0.5"}])
def test_strings_and_bools_for_numbers_are_errors(kwargs):
    with pytest.raises(TubeError, match=r"real number|finite number"):
        make_tube(**kwargs)


def test_from_spec_with_a_plain_array_says_to_wrap_it_in_a_signal():
    with pytest.raises(TubeError, match=r"ndarray, not a Signal.*Signal\(values, dt\)"):
        ExpertTube.from_spec(_StubSpec(1.0), np.zeros((11, 2)))
