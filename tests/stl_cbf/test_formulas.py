"""Formula nodes: intervals, construction errors, sugar, str(), immutability, equality."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stl_cbf import (
    Always,
    And,
    Eventually,
    Interval,
    LinearPredicate,
    Not,
    Or,
    Signal,
    SpecificationError,
    Until,
)

P = LinearPredicate([1.0, 0.0], 0.0, name="p")
Q = LinearPredicate([0.0, 1.0], 0.0, name="q")
OA = LinearPredicate([1.0, 0.0], 0.0, name="oa >= 0")
PROG = LinearPredicate([0.0, 1.0], 0.0, name="progress >= 0")


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((5, 2), "a must be <= b"),
        ((-1, 2), "a must be >= 0"),
        ((math.inf, math.inf), "a must be finite"),
        ((0, math.nan), "NaN"),
        ((0.5, 2, "samples"), "whole numbers"),
        ((0, 1, "minutes"), "unit 'minutes'"),
        (("x", 1), "expected a real number"),
        ((True, 1), r"a = True \(bool\)"),
        ((0, 1j), "complex"),
    ],
)
def test_interval_rejects(args: tuple, match: str) -> None:
    with pytest.raises(SpecificationError, match=match):
        Interval(*args)


def test_interval_conversion_is_the_one_place() -> None:
    # seconds -> nearest sample: 0.25 / 0.1 = 2.5 -> 3 (half up), 1 / 0.1 = 10 (no float drift)
    assert Interval(0.25, 1.0).to_samples(0.1) == (3, 10)
    assert Interval(2, math.inf).to_samples(0.5) == (4, None)
    assert Interval(3, 7, unit="samples").to_samples(None) == (3, 7)
    with pytest.raises(SpecificationError, match="needs a sampling period"):
        Interval(0, 1).to_samples(None)
    assert str(Interval(0, 10)) == "[0,10]"
    assert str(Interval(0.5, math.inf)) == "[0.5,inf]"
    assert str(Interval(0, 200, unit="samples")) == "[0,200 samples]"


def test_str_is_readable() -> None:
    spec = Always(OA, 0.0, 10.0) & Eventually(PROG, 10.0, 10.0)
    assert str(spec) == "G[0,10](oa >= 0) & F[10,10](progress >= 0)"  # the contract's example
    assert str(P | ~Q) == "p | ~q"
    assert str(~(P & Q)) == "~(p & q)"
    assert str((P | Q) & P) == "(p | q) & p"
    assert str(Until(P, Q, 2, 8)) == "p U[2,8] q"
    assert str(Until(P & Q, Always(Q, 0, 1))) == "(p & q) U[0,inf] G[0,1](q)"
    assert str(~OA) == "~(oa >= 0)"
    assert str(Always(P, 0, 200, unit="samples")) == "G[0,200 samples](p)"


def test_sugar_and_flattening() -> None:
    phi = P & Q & P
    assert isinstance(phi, And) and phi.children == (P, Q, P)  # n-ary, flattened
    assert isinstance(P | Q | P, Or) and len((P | Q | P).children) == 3
    assert isinstance(~P, Not) and (~P).child is P
    assert And([P, Q]) == And(P, Q)
    assert Or(P, Or(Q, P)).children == (P, Q, P)
    assert And(Or(P, Q), P).children[0] == Or(P, Q)  # only same-type nesting flattens


def test_structural_equality_and_hash() -> None:
    a = Always(P & Q, 0, 3)
    b = Always(P & Q, 0, 3)
    assert a == b and hash(a) == hash(b)
    assert a != Always(P & Q, 0, 4)
    assert a != Eventually(P & Q, 0, 3)
    assert Always(P, Interval(1, 2)) == Always(P, 1, 2)


def test_nodes_are_immutable() -> None:
    phi = Always(P, 0, 3)
    with pytest.raises(AttributeError, match="immutable"):
        phi._child = Q  # type: ignore[misc]
    with pytest.raises(AttributeError, match="immutable"):
        Interval(0, 1)._a = 3  # type: ignore[misc]


def test_construction_errors() -> None:
    with pytest.raises(SpecificationError, match="at least two"):
        And(P)
    with pytest.raises(SpecificationError, match="expects Formulas"):
        And(P, 3.0)  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="expects a Formula"):
        Always(3.0)  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="left operand"):
        Until(None, P)  # type: ignore[arg-type]
    with pytest.raises(SpecificationError, match="one or the other"):
        Always(P, Interval(0, 1), 2)
    with pytest.raises(SpecificationError, match="a must be <= b"):
        Eventually(P, 3, 1)
    with pytest.raises(TypeError):
        P & 3.0  # type: ignore[operator]


def test_horizon_recursion() -> None:
    # G/F: b + h(child); U: b + max(h1, h2); and/or: max; predicates 0
    assert P.horizon == 0.0
    assert Eventually(Always(P, 0, 5), 0, 10).horizon == 15.0
    assert Until(Always(P, 0, 3), Q, 2, 8).horizon == 11.0
    assert (Always(P, 0, 2) | Eventually(Q, 1, 4)).horizon == 4.0
    assert Always(P, 0, 10, unit="samples").horizon_samples(0.1) == 10
    with pytest.raises(SpecificationError, match="in samples"):
        _ = Always(P, 0, 10, unit="samples").horizon


def test_pickle_and_deepcopy_round_trip() -> None:
    # Immutable slotted nodes still pickle (multiprocessing) and deep-copy; arrays stay read-only.
    import copy
    import pickle

    import numpy as np

    from stl_cbf import BallDistance, BoxDistance, HalfspaceDistance, Signal

    phi = Always(BallDistance([0, 0], 1.0, dims=(0, 1)), 0, 3) & P | Until(
        HalfspaceDistance([1, 0], 1), BoxDistance([0, 0], [1, 1]), 1, 2
    )
    sig = Signal(np.random.default_rng(0).normal(size=(6, 2)), 1.0, {"B": np.ones(6)})
    for clone in (pickle.loads(pickle.dumps(phi)), copy.deepcopy(phi)):
        assert clone == phi
        np.testing.assert_array_equal(clone.robustness_trace(sig), phi.robustness_trace(sig))
    sig2 = pickle.loads(pickle.dumps(sig))
    np.testing.assert_array_equal(sig2.values, sig.values)
    assert not sig2.values.flags.writeable and not sig2.exogenous["B"].flags.writeable
    assert pickle.loads(pickle.dumps(Interval(0, 2, unit="samples"))) == Interval(0, 2, "samples")


@pytest.mark.parametrize(
    "args",
    [(0, 5, "samples"), (3, 3, "samples"), (0, 0.5, "seconds"), (1, 2, "seconds"), (0.0, math.inf)],
)
def test_interval_fast_construction_equals_the_checked_one(args):
    # plain ints/floats take a short path; numpy numbers the checked one: the same interval
    fast = Interval(*args)
    checked = Interval(*(np.float64(v) if isinstance(v, (int, float)) else v for v in args))
    assert fast == checked and hash(fast) == hash(checked) and repr(fast) == repr(checked)
    assert fast.to_samples(0.25) == checked.to_samples(0.25)


@pytest.mark.parametrize("a, b", [(-1, 2), (3, 2), (math.nan, 1.0), (0.0, math.nan), (math.inf, 1)])
def test_interval_fast_construction_still_refuses_bad_bounds(a, b):
    with pytest.raises(SpecificationError):
        Interval(a, b)


def test_linear_predicate_from_a_list_equals_from_an_array():
    # a list of floats is kept as a tuple and its array made on first use
    lst, arr = LinearPredicate([1.0, -2.0], 0.5), LinearPredicate(np.array([1.0, -2.0]), 0.5)
    assert lst == arr and hash(lst) == hash(arr) and str(lst) == str(arr)
    assert not lst.a.flags.writeable and lst.a.tolist() == [1.0, -2.0]
    sig = Signal(np.array([[1.0, 2.0], [0.5, -1.0]]), dt=1.0)
    assert lst.robustness_trace(sig).tobytes() == arr.robustness_trace(sig).tobytes()
    assert lst.lipschitz_bound(np.eye(2)) == arr.lipschitz_bound(np.eye(2))
    assert LinearPredicate([1.0, 0.0], 0.0).lipschitz == 1.0 and lst.Q is None
