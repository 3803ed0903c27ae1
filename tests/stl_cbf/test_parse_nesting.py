"""stl_cbf.parse refuses nesting deeper than MAX_NESTING with an STLSyntaxError, not a
RecursionError, and reads everything up to the limit."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf import LinearPredicate, Not, Signal, STLSyntaxError, parse
from stl_cbf.parse import MAX_NESTING

P = {"p": LinearPredicate([1.0], 0.0)}


@pytest.mark.parametrize(
    ("text", "column"),
    [
        ("!" * 1000 + "p", MAX_NESTING + 1),  # the 101st '!'
        ("(" * 3000 + "p" + ")" * 3000, MAX_NESTING + 1),
        ("G[0,1]" * 200 + "p", 6 * MAX_NESTING + 1),
        ("p -> " * 300 + "p", 5 * MAX_NESTING + 3),  # the 101st '->' (columns 3, 8, ...)
        ("a & " + "(!" * 60 + "p" + ")" * 60, 4 + 2 * (MAX_NESTING // 2) + 1),
    ],
)
def test_too_deep_nesting_is_a_syntax_error_naming_the_column(text, column):
    preds = dict(P, a=LinearPredicate([1.0], 1.0))
    with pytest.raises(STLSyntaxError, match=r"the nesting is too deep") as err:
        parse(text, preds)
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
