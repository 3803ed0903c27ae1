"""Predicates: hand values of the signed distances (positive inside), validation, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import (
    BallDistance,
    BoxDistance,
    HalfspaceDistance,
    LinearPredicate,
    Predicate,
    Signal,
    SignalError,
    SpecificationError,
)


def trace(pred, rows, **kw):
    return pred.robustness_trace(Signal(np.asarray(rows, dtype=float), dt=1.0, **kw))


def test_linear_predicate_values_and_names() -> None:
    # a.x - b with a = (2, -1), b = 1: (1, 1) -> 0; (0, 3) -> -4; (2, 0) -> 3
    p = LinearPredicate([2.0, -1.0], 1.0)
    np.testing.assert_array_equal(trace(p, [[1, 1], [0, 3], [2, 0]]), [0.0, -4.0, 3.0])
    assert str(p) == "[2, -1]·x >= 1"
    assert str(LinearPredicate([1.0, 0.0], 0.1)) == "x0 >= 0.1"
    assert str(LinearPredicate([0.0, -1.0], -1.0)) == "x1 <= 1"
    assert str(LinearPredicate([1.0], 0.5, dims=(2,))) == "x2 >= 0.5"


def test_box_signed_distance() -> None:
    box = BoxDistance([0.0, 0.0], [2.0, 1.0], dims=(0, 1))
    rows = [
        [1.0, 0.5, 9.0],  # centre: nearest face 0.5 away (y faces) -> +0.5
        [1.8, 0.5, 9.0],  # inside, right face 0.2 away -> +0.2
        [3.0, 0.5, 9.0],  # outside along x by 1 -> -1
        [3.0, 2.0, 9.0],  # outside the corner (2, 1) by (1, 1) -> -sqrt(2)
        [2.0, 1.0, 9.0],  # on the corner -> 0
    ]
    np.testing.assert_allclose(trace(box, rows), [0.5, 0.2, -1.0, -math.sqrt(2.0), 0.0])


def test_ball_and_halfspace_signed_distance() -> None:
    ball = BallDistance([1.0, 1.0], 0.5)
    # (1, 1): 0.5 - 0 = 0.5; (1, 2): 0.5 - 1 = -0.5; (4, 5): 0.5 - 5 = -4.5
    np.testing.assert_allclose(trace(ball, [[1, 1], [1, 2], [4, 5]]), [0.5, -0.5, -4.5])
    # obstacle avoidance = outside the ball: ~ball -> ||x - c|| - r
    np.testing.assert_allclose(trace(~ball, [[1, 2]]), [0.5])
    half = HalfspaceDistance([3.0, 4.0], 5.0)  # {3x + 4y <= 5}, distance (5 - 3x - 4y) / 5
    # (0, 0): 1; (1, 0.5): (5 - 5)/5 = 0; (3, 4): (5 - 25)/5 = -4
    np.testing.assert_allclose(trace(half, [[0, 0], [1, 0.5], [3, 4]]), [1.0, 0.0, -4.0])


def test_generic_predicate_gets_x_k_and_exo() -> None:
    seen = {}

    def fn(x, k, exo):
        seen["shapes"] = (x.shape, k.tolist(), sorted(exo))
        return x[:, 1] * exo["gain"]

    p = Predicate(fn, lipschitz=2.0, name="2 y >= 0")
    np.testing.assert_array_equal(
        trace(p, [[0, 1], [0, -1], [0, 3]], exogenous={"gain": [2.0, 2.0, 2.0]}), [2, -2, 6]
    )
    assert seen["shapes"] == ((3, 2), [0, 1, 2], ["gain"])
    assert str(p) == "2 y >= 0"
    assert p.lipschitz == 2.0 and p.Q is None


def test_predicate_errors_name_the_fix() -> None:
    with pytest.raises(SpecificationError, match="not callable"):
        Predicate(3.0)  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="L >= 0"):
        Predicate(lambda x, k, e: x[:, 0], lipschitz=-1.0)
    bad_shape = Predicate(lambda x, k, e: x, name="bad")
    with pytest.raises(SpecificationError, match=r"returned shape \(2, 2\); expected \(2,\)"):
        trace(bad_shape, [[0, 0], [1, 1]])
    nan = Predicate(lambda x, k, e: np.where(k == 1, np.nan, 0.0), name="nan")
    with pytest.raises(SignalError, match="NaN at sample 1"):
        trace(nan, [[0.0], [0.0]])
    with pytest.raises(SignalError, match="expects 2 state components"):
        trace(BallDistance([0.0, 0.0], 1.0), [[0.0, 0.0, 0.0]])
    with pytest.raises(SignalError, match="only 2"):
        trace(BallDistance([0.0, 0.0], 1.0, dims=(1, 2)), [[0.0, 0.0]])
    with pytest.raises(SpecificationError, match="lower <= upper"):
        BoxDistance([1.0], [0.0])
    with pytest.raises(SpecificationError, match="radius"):
        BallDistance([0.0], -1.0)
    with pytest.raises(SpecificationError, match="normal is zero"):
        HalfspaceDistance([0.0, 0.0], 1.0)
    with pytest.raises(SpecificationError, match="distinct"):
        BoxDistance([0.0, 0.0], [1.0, 1.0], dims=(0, 0))


def test_predicate_output_is_not_aliased() -> None:
    # fn returns a view of the (read-only) signal; Not must not write into it.
    p = Predicate(lambda x, k, e: x[:, 0], name="x")
    sig = Signal([[1.0], [2.0]], dt=1.0)
    np.testing.assert_array_equal((~p).robustness_trace(sig), [-1.0, -2.0])
    np.testing.assert_array_equal(sig.values[:, 0], [1.0, 2.0])


@pytest.mark.parametrize("coefs", [[1.0], [-1.0], [0.0, 1.0], [-1.0, 0.0], [0.0, 0.0, -1.0]])
@pytest.mark.parametrize("b", [0.0, -0.0, 0.1, -2.5, 1e308])
def test_unit_coefficient_fast_path_equals_the_general_affine_path_to_the_bit(coefs, b):
    # a single +-1 coefficient is computed as x_col + (-b) or (-b) - x_col in one pass; the
    # general path computes (x_col * +-1) + (-b): the same IEEE results, signs of zeros included
    from stl_cbf.formulas import _Context
    from stl_cbf.predicates import _SelectPredicate

    x = np.array([-1e308, -1.0, -0.0, 0.0, 0.1, 2.5, 1e308])  # finite, like a Signal's
    values = np.stack([np.roll(x, k) for k in range(len(coefs))], axis=1)
    p = LinearPredicate(coefs, b)
    ctx = _Context(values, 0, {}, 1.0)
    with np.errstate(over="ignore"):  # 1e308 + 1e308 overflows to inf on both paths
        fast = p._eval(ctx, False)
        general = _SelectPredicate._eval(p, ctx, False)
    assert fast.tobytes() == general.tobytes()
    dims = LinearPredicate(coefs, b, dims=[d + 1 for d in range(len(coefs))])
    wide = np.hstack([np.zeros((len(x), 1)), values])
    ctx = _Context(wide, 0, {}, 1.0)
    with np.errstate(over="ignore"):
        fast, general = dims._eval(ctx, False), _SelectPredicate._eval(dims, ctx, False)
    assert fast.tobytes() == general.tobytes()
