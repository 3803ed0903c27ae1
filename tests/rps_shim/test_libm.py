"""rps_shim._libm: numpy's cos, sin, arctan2 and cube with the C library's rounding on any CPU."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rps_shim import _libm


def test_values_by_hand():
    # cos 0 = 1, sin 0 = 0, cos pi = -1 (the double nearest pi); atan2(1, 1) = pi/4 and
    # atan2(0, -1) = pi exactly in double (pi/4 is pi's double divided by 4, no rounding)
    np.testing.assert_array_equal(_libm.cos(np.array([0.0, math.pi])), [1.0, -1.0])
    np.testing.assert_array_equal(_libm.sin(np.array([0.0, -0.0])), [0.0, -0.0])
    assert math.copysign(1.0, _libm.sin(np.array([-0.0]))[0]) == -1.0
    np.testing.assert_array_equal(
        _libm.arctan2(np.array([1.0, 0.0]), np.array([1.0, -1.0])), [math.pi / 4, math.pi]
    )
    # cubes of dyadic numbers are exact; 0.3^3 is one rounding of 0.027 (C pow), where
    # 0.3 * 0.3 * 0.3 rounds twice and gives the double nearest 0.027 + 1 ulp
    np.testing.assert_array_equal(_libm.cube(np.array([2.0, -1.5, 0.0])), [8.0, -3.375, 0.0])
    assert _libm.cube(np.array([0.3]))[0] == math.pow(0.3, 3) != 0.3 * 0.3 * 0.3


@pytest.mark.parametrize("shape", [(0,), (1,), (4,), (2, 3), (5, 4)])
def test_every_element_is_the_c_librarys(shape):
    rng = np.random.default_rng(7)
    x = rng.uniform(-4.0, 4.0, size=shape)
    y = rng.uniform(-4.0, 4.0, size=shape)
    for got, scalar, args in (
        (_libm.cos(x), math.cos, (x,)),
        (_libm.sin(x), math.sin, (x,)),
        (_libm.arctan2(y, x), math.atan2, (y, x)),
        (_libm.cube(x), lambda v: math.pow(v, 3.0), (x,)),
    ):
        assert got.shape == shape and got.dtype == np.float64
        want = [scalar(*vals) for vals in zip(*(a.ravel().tolist() for a in args), strict=True)]
        assert got.ravel().tolist() == want


def test_arctan2_broadcasts_like_numpy():
    got = _libm.arctan2(np.array([[1.0], [-1.0]]), np.array([1.0, -1.0, 0.0]))
    assert got.shape == (2, 3)
    assert got[0].tolist() == [math.atan2(1.0, v) for v in (1.0, -1.0, 0.0)]


def test_values_math_refuses_go_to_numpy():
    # math.cos(inf) and 1e200 ** 3 raise; numpy's answers (NaN, inf) with its warning instead
    with pytest.warns(RuntimeWarning):
        out = _libm.cos(np.array([np.inf, 0.0]))
    assert np.isnan(out[0]) and out[1] == 1.0
    with pytest.warns(RuntimeWarning):
        assert _libm.cube(np.array([1e200, 2.0])).tolist() == [np.inf, 8.0]
    assert np.isnan(_libm.sin(np.array([np.nan]))[0])  # NaN in, NaN out (math does not raise)
