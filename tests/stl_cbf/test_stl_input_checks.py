"""Input checks of the STL side found by the new-user review of issue 10 (findings 7, 9, 12, 15,
16): each bad value is refused with an STLCBFError naming it; huge finite bounds and +-inf
predicate values are accepted with a stated meaning."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import (
    Always,
    BallDistance,
    BoxDistance,
    Eventually,
    HalfspaceDistance,
    LinearPredicate,
    Not,
    Predicate,
    Signal,
    SignalError,
    SpecificationError,
    STLSyntaxError,
    Until,
    parse,
    signal_norm,
)
from stl_cbf.formulas import Interval
from stl_cbf.gradient import robustness_gradient

A = LinearPredicate([1.0, 0.0], 0.0)
B = LinearPredicate([0.0, 1.0], 0.0)
P = {"a": A, "b": B}
VALUES = np.array([[0.5, -1.0], [-0.25, 2.0], [2.0, 0.5], [1.0, 1.0]])
SIG = Signal(VALUES, 0.1)


# -- finding 7: huge finite bounds, tiny dt, numbers that overflow ---------------------------
@pytest.mark.parametrize("make", [Always, Eventually, lambda c, a, b: Until(c, B, a, b)])
def test_an_end_whose_sample_index_overflows_reads_like_inf(make):
    # 1e308 s / 0.1 s overflows a float: the window reaches past the end of every signal, so
    # each value is the one of the unbounded interval (same samples read)
    huge, unbounded = make(A, 0.0, 1e308), make(A, 0.0, math.inf)
    assert huge.robustness_trace(SIG).tolist() == unbounded.robustness_trace(SIG).tolist()
    assert [huge.robustness(SIG, t) for t in range(4)] == unbounded.robustness_trace(SIG).tolist()
    assert huge.horizon_samples(0.1) == math.inf
    assert huge.lipschitz_bound(dt=0.1).window_samples == (0, math.inf)
    assert huge.robustness_gradient(SIG, 1)[1].tolist() == (
        unbounded.robustness_gradient(SIG, 1)[1].tolist()
    )


def test_a_start_whose_sample_index_overflows_reads_no_sample():
    # no sample in the window: the neutral elements, +inf for G, -inf for F and U
    assert Always(A, 1e308, 1e308).robustness_trace(SIG).tolist() == [math.inf] * 4
    assert Eventually(A, 1e308, math.inf).robustness(SIG, 2) == -math.inf
    assert Until(A, B, 1e308, 1e308).robustness(SIG) == -math.inf


def test_parse_reads_a_huge_finite_bound_and_refuses_one_that_overflows():
    assert parse("G[0,1e308] a", P).robustness(SIG) == -0.25  # min of x0 over the signal
    with pytest.raises(STLSyntaxError, match=r"overflows to inf; write 'inf'") as err:
        parse("G[0,1e400] a", P)
    assert err.value.column == 5 and err.value.got == "1e400"


MAKERS = [
    lambda a, b, unit: Interval(a, b, unit),
    lambda a, b, unit: Always(A, a, b, unit),
    lambda a, b, unit: Eventually(A, a, b, unit),
    lambda a, b, unit: Until(A, B, a, b, unit),
]


@pytest.mark.parametrize("make", MAKERS)
@pytest.mark.parametrize("unit", ["seconds", "samples"])
@pytest.mark.parametrize("bounds", [(0, 10**400), (10**400, 10**401), (0, -(10**400))])
def test_an_int_bound_beyond_the_float_range_is_refused_naming_it(make, unit, bounds):
    # 10**400 > 1.8e308: no float holds it, so it is no number of seconds (as parse refuses
    # '1e400'); the message names the bound and says to write inf (was a bare OverflowError)
    with pytest.raises(SpecificationError, match=r"integer of 40[12] digits .* use math.inf"):
        make(*bounds, unit)


@pytest.mark.parametrize("make", MAKERS)
@pytest.mark.parametrize("b", [2**53, 2**53 + 1, 2**60, float(2**60), 10**300])
def test_a_sample_bound_from_2_53_on_is_refused(make, b):
    # from 2**53 on not every whole number is a float: such a bound could not read back from
    # str() through parse (whose numbers are floats); below it every bound does
    with pytest.raises(SpecificationError, match=r"below 2\*\*53 = 9007199254740992 samples"):
        make(0, b, "samples")


@settings(max_examples=200)
@given(
    a=st.integers(0, 2**53 - 1) | st.sampled_from([0, 2**53 - 2, 10**15]),
    width=st.integers(0, 2**53 - 1) | st.sampled_from([0, 1]),
    op=st.sampled_from(["G", "F", "U"]),
)
def test_every_sample_bound_below_2_53_reads_back_through_parse(a, width, op):
    b = min(a + width, 2**53 - 1)
    na, nb = A.renamed("a"), B.renamed("b")  # the names parse gives them
    f = {"G": Always(na, a, b, "samples"), "F": Eventually(na, a, b, "samples")}.get(
        op, Until(na, nb, a, b, "samples")
    )
    text = str(f)
    assert f"[{a},{b} samples]" in text  # whole numbers, not floats (9007199254740991.0)
    back = parse(text, P)
    assert back == f and hash(back) == hash(f) and str(back) == text
    assert back.interval.a == a and back.interval.b == b


@pytest.mark.parametrize("dt", [1e-320, 5e-324, 2.2e-308])
def test_a_subnormal_dt_is_refused_naming_it(dt):
    # below the smallest normal float 2.2250738585072014e-308, 1 / dt overflows
    with pytest.raises(SignalError, match=rf"dt = {dt!r}: below the smallest normal float"):
        Signal(VALUES, dt)
    with pytest.raises(SignalError, match=rf"dt = {dt!r}: below the smallest normal float"):
        signal_norm(VALUES, dt, (0.0, 1.0))


def test_the_smallest_normal_dt_is_accepted():
    s = Signal(VALUES, 2.2250738585072014e-308)
    # [0, 1] s is 4.5e307 samples: the whole 4-sample signal
    assert Always(A, 0.0, 1.0).robustness(s) == -0.25


# -- finding 9: gradients ----------------------------------------------------------------
def _pred(gradient):
    return Predicate(lambda x, k, e: x[:, 0], 1.0, "p", gradient=gradient)


def test_a_nan_gradient_is_refused_naming_the_predicate_and_sample():
    grad = lambda x, k, e: np.where(k[:, None] == 1, np.nan, 1.0) * np.ones(x.shape)  # noqa: E731
    # rho(G[0, 0.3] p, 0) = min x0 = -0.25 at sample 1, where the gradient is NaN
    with pytest.raises(SignalError, match=r"gradient of predicate 'p' is not finite at sample 1"):
        robustness_gradient(Always(_pred(grad), 0, 0.3), SIG, 0)


@pytest.mark.parametrize(
    ("value", "dtype"),
    [(lambda x: np.full(x.shape, "a"), "<U1"), (lambda x: np.ones(x.shape, bool), "bool")],
)
def test_a_gradient_of_strings_or_bools_is_refused_naming_its_dtype(value, dtype):
    phi = Always(_pred(lambda x, k, e: value(x)), 0, 0.3)
    with pytest.raises(SpecificationError, match=rf"gradient of predicate 'p' of dtype {dtype}"):
        phi.robustness_gradient(SIG)


def test_an_infinite_gradient_is_refused():
    phi = Always(_pred(lambda x, k, e: np.full(x.shape, np.inf)), 0, 0.3)
    with pytest.raises(SignalError, match=r"not finite at sample 1 \(\[inf, inf\]\)"):
        phi.robustness_gradient(SIG)


def test_robustness_gradient_of_a_text_says_to_parse_it():
    with pytest.raises(SpecificationError, match=r"got str 'G a': parse it first"):
        robustness_gradient("G a", SIG, 0)
    with pytest.raises(SpecificationError, match=r"expects a Formula, got int 3"):
        robustness_gradient(3, SIG, 0)


# -- finding 12: ASCII digits only ---------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "column"),
    [("G[0,\u0661\u0660] a", 5), ("G[\u0660,1] a", 3), ("G[0,1\u0660] a", 6), ("F[0,\uff11] a", 5)],
)
def test_parse_refuses_non_ascii_digits(text, column):
    with pytest.raises(STLSyntaxError, match=r"expected an operator, a name, a number") as err:
        parse(text, P)
    assert err.value.column == column


# -- finding 15: a Q of another size than the predicate reads -------------------------------
def test_a_weighting_of_another_size_than_a_linear_predicate_reads_is_refused():
    with pytest.raises(SpecificationError, match=r"reads all 2 state components, but Q is 3x3"):
        A.lipschitz_bound(np.diag([4.0, 1.0, 1.0]))
    # with dims the 3x3 Q is meaningful: sup |v0| / sqrt(4 v0^2 + v1^2 + v2^2) = 1 / 2
    a3 = LinearPredicate([1.0, 0.0], 0.0, dims=(0, 1))
    assert a3.lipschitz_bound(np.diag([4.0, 1.0, 1.0])).constant == 0.5
    assert A.lipschitz_bound(np.diag([4.0, 1.0])).constant == 0.5


# -- finding 16: the signal items ----------------------------------------------------------
@pytest.mark.parametrize("values", [np.zeros((0, 2)), np.zeros((3, 0)), np.zeros(0), []])
def test_signal_norm_of_no_samples_is_refused(values):
    with pytest.raises(
        SignalError, match=r"signal_norm values of shape \(\d, \d\): expected a non"
    ):
        signal_norm(values, 0.1, (0.0, 1.0))


def test_a_ragged_signal_is_refused_naming_it():
    with pytest.raises(SignalError, match=r"signal values = \[\[1, 2\], \[3\]\]: expected a rect"):
        Signal([[1, 2], [3]], 0.1)
    with pytest.raises(SignalError, match=r"signal_norm values = \[\[1, 2\], \[3\]\]"):
        signal_norm([[1, 2], [3]], 0.1, (0.0, 1.0))


@pytest.mark.parametrize(
    "make",
    [
        lambda name: Predicate(lambda x, k, e: x[:, 0], 1.0, name),
        lambda name: LinearPredicate([1.0, 0.0], 0.0, name=name),  # the planar fast path
        lambda name: LinearPredicate([1.0, 0.0, 2.0], 0.0, name=name),
        lambda name: BallDistance([0.0, 0.0], 1.0, name=name),
        lambda name: BoxDistance([0.0, 0.0], [1.0, 1.0], name=name),
        lambda name: HalfspaceDistance([1.0, 0.0], 1.0, name=name),
        lambda name: A.renamed(name),
    ],
)
def test_a_predicate_name_that_is_not_a_str_is_refused(make):
    for bad in (3, 2.5, b"p", ["p"]):
        with pytest.raises(
            SpecificationError, match=re.escape(f"name = {bad!r} ({type(bad).__name__})")
        ):
            make(bad)
    assert str(make(np.str_("near"))) == "near"  # numpy's str is a str


def test_predicate_values_of_plus_minus_inf_are_min_max_semantics():
    # +inf where x1 > 1 ("no obstacle": samples 1), else x0: values 0.5, inf, 2.0, 1.0
    fn = lambda x, k, e: np.where(x[:, 1] > 1.5, np.inf, x[:, 0])  # noqa: E731
    p = Predicate(fn, 1.0, "p", gradient=lambda x, k, e: np.tile([1.0, 0.0], (len(x), 1)))
    assert p.robustness_trace(SIG).tolist() == [0.5, math.inf, 2.0, 1.0]
    assert Always(p, 0, 0.3).robustness(SIG) == 0.5  # min
    assert Eventually(p, 0, 0.3).robustness(SIG) == math.inf  # max
    assert Not(p).robustness(SIG, 1) == -math.inf
    assert Always(p, 0.1, 0.1).satisfies(SIG) is True
    rho, grad = Eventually(p, 0, 0.3).robustness_gradient(SIG)  # infinite rho: zero gradient
    assert rho == math.inf and not grad.any()
    rho, grad = Always(p, 0, 0.3).robustness_gradient(SIG)  # active sample 0, gradient e0
    assert rho == 0.5 and grad.tolist() == [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    assert Predicate(lambda x, k, e: -np.inf * np.ones(len(x)), 0.0, "never").robustness(SIG) == (
        -math.inf
    )


# -- finding 10: docs/stl.md's round trip with a macro -----------------------------------------
def test_a_macro_prints_expanded_and_reads_back_with_its_own_names():
    macro = parse("a & F[0,1] a", {"a": A})
    phi = parse("G[0,1] m", {"m": macro})
    assert str(phi) == "G[0,1](a & F[0,1](a))"
    with pytest.raises(STLSyntaxError, match=r"known predicate name \(known: m\)"):
        parse(str(phi), {"m": macro})  # the macro's name is not in the text
    assert parse(str(phi), {"a": A}) == phi  # the names it prints are


@pytest.mark.parametrize(
    "make, match",
    [
        # dims as one int (was a bare TypeError: 'int' object is not iterable) or a string
        (lambda: LinearPredicate([1.0], 0.0, dims=0), r"dims = 0: expected a sequence"),
        (lambda: LinearPredicate([1.0], 0.0, dims="0"), r"dims = '0': expected a sequence"),
        # a nested vector (was flattened silently)
        (lambda: LinearPredicate([[1.0]], 0.0), r"shape \(1, 1\): expected a vector"),
        (lambda: BallDistance([[0.0, 0.0]], 1.0), r"shape \(1, 2\): expected a vector"),
    ],
)
def test_dims_and_vectors_of_the_wrong_kind_are_refused(make, match):
    with pytest.raises(SpecificationError, match=match):
        make()
