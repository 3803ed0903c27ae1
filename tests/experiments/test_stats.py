"""Clopper–Pearson upper bound: closed form at zero failures, hand values, edge cases."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from experiments.stats import clopper_pearson_upper


@pytest.mark.parametrize("n", [1, 2, 10, 15, 145, 1000])
def test_zero_failures_is_the_closed_form(n):
    # (1 - p)^N = 0.05  =>  p = 1 - 0.05^(1/N)  (issue 5)
    assert clopper_pearson_upper(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-12, abs=1e-15)


def test_hand_values():
    # N = 145, k = 0: 1 - 0.05^(1/145) = 0.020448... (computed by hand: ln 0.05 = -2.995732,
    # /145 = -0.020660, 1 - e^-0.020660 = 0.020448).
    assert clopper_pearson_upper(0, 145) == pytest.approx(0.020448, abs=5e-6)
    # N = 1: the bound is the confidence level itself, 1 - 0.05 = 0.95.
    assert clopper_pearson_upper(0, 1) == pytest.approx(0.95, rel=1e-12)
    # N = 10, k = 1: solve (1-p)^10 + 10 p (1-p)^9 = 0.05 by hand-bisection -> p = 0.39416.
    assert clopper_pearson_upper(1, 10) == pytest.approx(0.39416, abs=5e-5)
    # All failed: the bound is 1.
    assert clopper_pearson_upper(7, 7) == 1.0


def _binomial_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k + 1))


@given(n=st.integers(1, 60), data=st.data())
def test_bound_solves_the_binomial_tail_equation(n, data):
    # Definition: P[Binomial(N, p_upper) <= k] = 0.05 for k < N.
    k = data.draw(st.integers(0, n - 1))
    p = clopper_pearson_upper(k, n)
    assert 0 < p < 1
    assert _binomial_cdf(k, n, p) == pytest.approx(0.05, abs=1e-9)


@given(n=st.integers(2, 200), data=st.data())
def test_bound_increases_with_failures_and_exceeds_the_point_estimate(n, data):
    k = data.draw(st.integers(0, n - 1))
    assert clopper_pearson_upper(k, n) > k / n
    assert clopper_pearson_upper(k + 1, n) > clopper_pearson_upper(k, n)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        ((0, 0), "at least one trial"),
        ((-1, 5), "failures = -1"),
        ((6, 5), "failures = 6"),
        ((1.5, 5), "must be an integer"),
        ((True, 5), "must be an integer"),
        ((0, 5, 1.0), "confidence = 1.0"),
    ],
)
def test_invalid_arguments(args, fragment):
    with pytest.raises(ValueError, match=fragment):
        clopper_pearson_upper(*args)
