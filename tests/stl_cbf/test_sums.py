"""Float sums are added left to right on every Python (stl_cbf._sums).

``sum()`` of floats is compensated from Python 3.12 on and plain left to right on 3.10/3.11 (the
Robotarium server's 3.10). Each case below feeds terms whose two sums differ through a public
function: 1 + 1e-16 + 1e-16 is 1.0 added left to right (1e-16 is below half an ulp of 1,
2^-53 ~ 1.11e-16, each time), but 1 + 2^-52 compensated (2e-16 rounds to one ulp). So every
expected value below is the left-to-right one, worked out by hand in the comments; on 3.12+
``sum()`` would give the other. CI runs this file on 3.10 and 3.13 (.ci/run's smoke subset).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import (
    CBFFilter,
    DiscBarrier,
    DoubleIntegrator,
    ExpertTube,
    HalfspaceBarrier,
    SafetyFilter,
    SingleIntegrator,
)
from stl_cbf._sums import left_dot, left_sum, pair_dot

TERMS = [1.0, 1e-16, 1e-16]  # left to right: 1.0; compensated (math.fsum): 1 + 2^-52
SMALL = 1e-8  # SMALL**2 = 1e-16 (to rounding): squares that give TERMS


def test_the_terms_sum_differently_left_to_right_and_compensated():
    assert left_sum(TERMS) == 1.0
    assert math.fsum(TERMS) == 1.0 + 2.0**-52  # what sum() returns on Python >= 3.12
    assert left_dot([1.0, SMALL, SMALL], [1.0, SMALL, SMALL]) == 1.0
    assert left_dot([1.0, 1e-16, 1e-16, 0.0], [1.0, 1.0, 1.0, 1.0]) == 1.0  # the generic loop
    assert pair_dot([1.0, 1e-16], [1.0, 1.0]) == 1.0
    # from 0.0, as sum() on 3.10/3.11: -0.0 terms give 0.0 (its sign is part of "to the bit")
    assert math.copysign(1.0, left_sum([-0.0, -0.0])) == 1.0
    assert math.copysign(1.0, left_dot([-0.0, 1.0, 1.0], [1.0, -0.0, -0.0])) == 1.0
    assert left_sum([]) == 0.0 and isinstance(left_sum([]), float)


def test_tube_value_and_gradient_sum_left_to_right():
    # expert at the origin, rho = 1, L = 1, Q = I: h = 1 - ||x||^2 with ||x||^2 the three squares
    # 1 + 1e-16 + 1e-16 = 1.0 left to right, so h = 0.0 exactly (compensated: -2^-52)
    tube = ExpertTube(np.zeros((2, 3)), dt=1.0, rho=1.0, lipschitz=1.0)
    x = [1.0, SMALL, SMALL]
    assert tube.value(x, 0.0) == 0.0
    h, grad, dh_dt = tube.evaluate(np.array(x), 0.0)
    assert h == 0.0 and grad.tolist() == [-2.0, -2.0 * SMALL, -2.0 * SMALL] and dh_dt == 0.0
    # dh/dt = 2 L^2 e . s_dot: an expert moving with s_dot = (1, 1, 1), x - s(0) = (1, 1e-16, 1e-16)
    moving = ExpertTube(
        np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), dt=1.0, rho=2.0, lipschitz=1.0
    )
    _, _, dh_dt = moving.evaluate_floats([1.0, 1e-16, 1e-16], 0.0)
    assert dh_dt == 2.0  # 2 (1 + 1e-16 + 1e-16) = 2 * 1.0


def test_barriers_sum_left_to_right():
    # a ball of radius 1 at the origin in 3-D: h = ||p||^2 - 1 = 0.0 (compensated: 2^-52)
    ball = DiscBarrier([0.0, 0.0, 0.0], 1.0, coords=(0, 1, 2))
    h, grad, _ = ball.evaluate([1.0, SMALL, SMALL], 0.0)
    assert h == 0.0 and grad == [2.0, 2.0 * SMALL, 2.0 * SMALL]
    # a moving centre: dh/dt = -2 e . c_dot with e = (1, 1e-16, 1e-16), c_dot = (1, 1, 1)
    mover = DiscBarrier([0.0, 0.0, 0.0], 0.5, coords=(0, 1, 2), velocity=[1.0, 1.0, 1.0])
    _, _, h_t = mover.evaluate([1.0, 1e-16, 1e-16], 0.0)
    assert h_t == -2.0
    # n . p - b with n = (1, 1e-16, 1e-16), p = (1, 1, 1), b = 1: 1.0 - 1 = 0.0
    wall = HalfspaceBarrier([1.0, 1e-16, 1e-16], 1.0, coords=(0, 1, 2))
    assert wall.evaluate([1.0, 1.0, 1.0], 0.0)[0] == 0.0


def test_double_integrator_drift_term_sums_left_to_right():
    # L_f h = dh/dp . v = 1 * 1 + 1e-16 * 1 + 1e-16 * 1 = 1.0
    lf, lg = DoubleIntegrator(3).lie_derivatives(
        np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]), np.array([1.0, 1e-16, 1e-16, 0.5, 0.5, 0.5])
    )
    assert lf == 1.0 and lg == (0.5, 0.5, 0.5)


@pytest.mark.parametrize("mode", ["project", "qp"])
def test_filters_report_the_constraint_summed_left_to_right(mode):
    # x_dot = u in R^3, h = 1 - ||x||^2 around the origin (ExpertTube, rho = 1), alpha = 1
    tube = ExpertTube(np.zeros((2, 3)), dt=1.0, rho=1.0, lipschitz=1.0)
    filt = CBFFilter(SingleIntegrator(3), alpha=1.0, mode=mode)
    # dh/dx = -2 x with x = (-0.5, -0.5e-16, -0.5e-16): L_g h = (1, 1e-16, 1e-16); h = 0.75
    x = np.array([-0.5, -0.5e-16, -0.5e-16])
    u_nominal = np.array([1.0, 1.0, 1.0])  # L_g h . u = 1 + 1e-16 + 1e-16 = 1.0 left to right
    result = filt.filter_tube(x, 0.0, u_nominal, tube)
    assert result.u.tolist() == [1.0, 1.0, 1.0]
    assert result.constraint == 1.0 + 0.75  # L_f h = 0, dh/dt = 0, alpha(h) = 0.75
    wall = HalfspaceBarrier([1.0, 1e-16, 1e-16], 2.0, coords=(0, 1, 2))
    safety = SafetyFilter(SingleIntegrator(3), [wall], mode=mode)
    # h = n . x - 2 = 1 + 1e-16 + 1e-16 - 2 = -1.0; row value = n . u + alpha h = 1.0 - 1.0 = 0.0
    report = safety.filter([1.0, 1.0, 1.0], 0.0, [1.0, 1.0, 1.0])["HalfspaceBarrier[0]"]
    assert report.h == -1.0 and report.value == 0.0
