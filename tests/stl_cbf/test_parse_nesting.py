"""stl_cbf.parse refuses nesting deeper than MAX_NESTING with an STLSyntaxError, not a
RecursionError, and reads everything up to the limit."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf import LinearPredicate, Not, Signal, STLSyntaxError, parse
from stl_cbf._depth import formula_depth
from stl_cbf.parse import MAX_NESTING

P = {"p": LinearPredicate([1.0], 0.0)}


@pytest.mark.parametrize(
    ("text", "column"),
    [
        ("!" * 1000 + "p", MAX_NESTING + 1),  # the 101st '!'
        ("(" * 3000 + "p" + ")" * 3000, MAX_NESTING + 1),
        ("G[0,1]" * 200 + "p", 6 * MAX_NESTING + 1),
        ("p -> " * 300 + "p", 5 * MAX_NESTING + 3),  # the 101st '->' (columns 3, 8, ...)
        # parentheses and prefix operators are counted apart: the 101st '(' (column 205)
        ("a & " + "(!" * 101 + "p" + ")" * 101, 4 + 2 * MAX_NESTING + 1),
        # a chain of U is (a U a) U a ...: one level per U, the 101st U (columns 3, 7, ...)
        (" U ".join(["a"] * 150), 4 * MAX_NESTING - 1 + 4),
        # 60 G on the left of 41 U: the G chain is 60 deep, U number 41 makes it 101
        ("G " * 60 + "a" + " U a" * 41, 2 * 60 + 1 + 4 * 40 + 2),
        # an operand 100 deep: the '&' or '|' joining it makes 101 (column 102)
        ("!" * MAX_NESTING + "p & a", MAX_NESTING + 3),
        ("a | " + "!" * MAX_NESTING + "p", 3),
        ("!" * MAX_NESTING + "p -> a", MAX_NESTING + 3),
        # U chains inside parentheses: 2 * 50 links on one path
        ("(" + " U ".join(["a"] * 51) + ") U " + " U ".join(["a"] * 51), None),
    ],
)
def test_too_deep_nesting_is_a_syntax_error_naming_the_column(text, column):
    preds = dict(P, a=LinearPredicate([1.0], 1.0))
    with pytest.raises(STLSyntaxError, match=r"the nesting is too deep") as err:
        parse(text, preds)
    if column is None:  # the last U of the text: 101 levels
        column = text.rindex("U") + 1
    assert err.value.column == column
    assert f"column {column}: expected at most {MAX_NESTING} nested" in str(err.value)


def test_nesting_up_to_the_limit_parses_and_evaluates():
    sig = Signal(np.array([[0.5], [-0.25]]), dt=1.0)
    deep_not = parse("!" * MAX_NESTING + "p", P)  # even count: the predicate itself
    assert deep_not.robustness(sig, 0) == 0.5 and deep_not.robustness(sig, 1) == -0.25
    parens = parse("(" * (MAX_NESTING - 1) + "!p" + ")" * (MAX_NESTING - 1), P)
    assert parens == Not(P["p"].renamed("p"))
    mixed = parse("(!" * (MAX_NESTING // 2) + "p" + ")" * (MAX_NESTING // 2), P)
    assert parse(str(mixed), P) == mixed
    assert mixed.robustness_trace(sig).tolist() == [0.5, -0.25]  # 50 negations: even


def test_a_mix_of_parentheses_and_prefix_operators_up_to_the_limit_each_parses():
    # 60 '(' and 60 '!' on one path: each count within 100, the formula 61 deep
    mixed = parse("a & " + "(!" * 60 + "p" + ")" * 60, dict(P, a=LinearPredicate([1.0], 1.0)))
    assert formula_depth(mixed) == 61


@pytest.mark.parametrize(
    "text",
    [
        "G " * MAX_NESTING + "p",  # str: G[0,inf](G[0,inf](...)), 100 '(' and 100 'G'
        "F[0,1] " * MAX_NESTING + "p",
        " U ".join(["p"] * (MAX_NESTING + 1)),  # str: ((p U p) U p) ..., 99 '(' and 100 U
        "G " * 50 + "(" + " U ".join(["p"] * 51) + ")",
        "!" * 50 + "(" + " & ".join(["(p | !p)"] * 3) + ")",
    ],
)
def test_every_formula_parse_returns_reads_back_from_its_str(text):
    # what parse accepts, str() prints and parse reads back (the round trip at the limit)
    phi = parse(text, P)
    assert formula_depth(phi) <= MAX_NESTING
    assert parse(str(phi), P) == phi


def test_u_chain_at_the_limit_evaluates_like_its_definition():
    # p U p U ... U p (100 links, unbounded): (phi U psi)(t) with phi = psi = p is
    # max_{t' >= t} min(p(t'), min_{t'' in [t, t']} p(t'')) = p(t) (t' = t is the best: every
    # later t' also needs p(t)); by induction every link gives p again.
    sig = Signal(np.array([[0.5], [-0.25], [2.0]]), dt=1.0)
    chain = parse(" U ".join(["p"] * (MAX_NESTING + 1)), P)
    assert chain.robustness_trace(sig).tolist() == [0.5, -0.25, 2.0]
    assert chain.lipschitz_bound().constant == 1.0
    rho, grad = chain.robustness_gradient(sig, 1)
    assert rho == -0.25 and grad.tolist() == [[0.0], [1.0], [0.0]]


def test_a_macro_counts_with_its_depth():
    deep = P["p"]
    for _ in range(MAX_NESTING):
        deep = Not(deep)
    assert parse("m", {"m": deep}) is deep  # 100 levels: accepted as it is
    with pytest.raises(STLSyntaxError, match=r"the macro 'm' is 101 levels deep") as err:
        parse("p & m", {"p": P["p"], "m": Not(deep)})
    assert err.value.column == 5
    with pytest.raises(STLSyntaxError, match=r"this '!' makes it 101 deep") as err:
        parse("!m", {"m": deep})
    assert err.value.column == 1
