"""Dynamics: Eq. (22), the single integrator, the generic control-affine model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf import ControlAffine, FilterError, SingleIntegrator, Unicycle

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def test_unicycle_f_and_g_match_the_paper():
    # Eq. (22) at theta = pi/3: g = [[cos, 0], [sin, 0], [0, 1]], f = 0.
    model = Unicycle()
    x = np.array([0.3, -0.2, math.pi / 3])
    np.testing.assert_allclose(model.f(x), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(model.g(x), [[0.5, 0.0], [math.sqrt(3) / 2, 0.0], [0.0, 1.0]])


def test_unicycle_euler_step_by_hand():
    # x = (0, 0, pi/2), u = (0.1, 1), dt = 0.033: p_y += 0.0033, theta += 0.033 (pre-step heading).
    x1 = Unicycle().step(np.array([0.0, 0.0, math.pi / 2]), np.array([0.1, 1.0]), 0.033)
    np.testing.assert_allclose(x1, [0.0, 0.0033, math.pi / 2 + 0.033], atol=1e-15)


def test_unicycle_step_wraps_heading_into_minus_pi_pi():
    # theta = pi - 0.01 plus 0.033 * 1.0 = pi + 0.023 -> wrapped to -pi + 0.023.
    x1 = Unicycle().step(np.array([0.0, 0.0, math.pi - 0.01]), np.array([0.0, 1.0]), 0.033)
    assert x1[2] == pytest.approx(-math.pi + 0.023, abs=1e-12)
    x2 = Unicycle(wrap_angle=False).step(np.array([0.0, 0.0, math.pi - 0.01]), [0.0, 1.0], 0.033)
    assert x2[2] == pytest.approx(math.pi + 0.023, abs=1e-12)


@pytest.mark.parametrize(
    "model, n, m",
    [
        (Unicycle(), 3, 2),
        (SingleIntegrator(2), 2, 2),
        (SingleIntegrator(4), 4, 4),
        (
            ControlAffine(
                lambda x: np.array([x[1], -x[0]]),
                lambda x: np.array([[0.0], [1.0 + x[0] ** 2]]),
                n=2,
                m=1,
            ),
            2,
            1,
        ),
    ],
)
@given(data=st.data())
def test_fast_lie_derivatives_equal_the_matrix_definition(model, n, m, data):
    # L_f h = dh/dx . f(x), L_g h = dh/dx^T g(x): the fast float paths must equal the definition.
    x = np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))
    grad = np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))
    lf, lg = model.lie_derivatives(x, grad)
    assert lf == pytest.approx(float(grad @ model.f(x)), abs=1e-12)
    np.testing.assert_allclose(lg, grad @ model.g(x), atol=1e-12)
    assert len(lg) == m


def test_euler_step_of_generic_model_is_x_plus_dt_xdot():
    # Harmonic oscillator with an input on the second state, by hand: x = (1, 2), u = 3, dt = 0.1:
    # x_dot = (2, -1 + 3 * (1 + 1)) = (2, 5); x + 0.1 x_dot = (1.2, 2.5).
    model = ControlAffine(
        lambda x: np.array([x[1], -x[0]]), lambda x: np.array([[0.0], [1.0 + x[0] ** 2]]), 2, 1
    )
    np.testing.assert_allclose(model.step([1.0, 2.0], [3.0], 0.1), [1.2, 2.5])
    np.testing.assert_allclose(SingleIntegrator(2).step([1.0, 2.0], [3.0, -1.0], 0.5), [2.5, 1.5])


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: Unicycle().step([0, 0, 0], [0.1, 0], 0.0), "dt = 0.0"),
        (lambda: Unicycle().step([0, 0, 0], [0.1, 0], float("nan")), "dt = nan"),
        (lambda: Unicycle().step([0, 0], [0.1, 0], 0.1), r"shape \(2,\)"),
        (lambda: Unicycle().step([0, 0, 0], [np.inf, 0], 0.1), "not finite"),
        (lambda: SingleIntegrator(0), "n = 0"),
        (lambda: ControlAffine(None, None, 2, 1), "callables"),
        (lambda: ControlAffine(lambda x: x, lambda x: x, 2, 1).g(np.zeros(2)), r"g\(x\) has shape"),
    ],
)
def test_bad_arguments_raise_filter_error_naming_the_value(call, match):
    with pytest.raises(FilterError, match=match):
        call()
