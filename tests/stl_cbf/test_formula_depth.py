"""Formulas built from the classes deeper than Python's recursion limit: every public method
raises FormulaDepthError naming the depth (new-user review of issue 10, finding 6), not a bare
RecursionError; formulas within stl_cbf.parse's limit work in every method."""

from __future__ import annotations

import copy
import pickle
import sys

import numpy as np
import pytest

from stl_cbf import (
    Always,
    FormulaDepthError,
    LinearPredicate,
    Not,
    Predicate,
    Signal,
    SpecificationError,
    STLCBFError,
)
from stl_cbf._depth import formula_depth
from stl_cbf.gradient import robustness_gradient
from stl_cbf.lipschitz import LipschitzBound
from stl_cbf.parse import MAX_NESTING

P = LinearPredicate([1.0, 0.0], 0.0, name="p")
SIG = Signal(np.array([[0.5, 0.0], [-0.25, 1.0], [2.0, -1.0]]), dt=0.1)


def _deep(levels: int):
    """Not and G[0, 0.1] alternating, ``levels`` operators on the one path."""
    phi = P
    for i in range(levels):
        phi = Always(phi, 0.0, 0.1) if i % 2 else Not(phi)
    return phi


DEEP = 3 * sys.getrecursionlimit()  # every method recurses at least once per level

METHODS = {
    "robustness": lambda f: f.robustness(SIG, 0),
    "robustness_trace": lambda f: f.robustness_trace(SIG),
    "satisfies": lambda f: f.satisfies(SIG, 0),
    "satisfaction_trace": lambda f: f.satisfaction_trace(SIG),
    "robustness_gradient": lambda f: f.robustness_gradient(SIG, 0),
    "lipschitz_bound": lambda f: f.lipschitz_bound(np.eye(2)),
    "lipschitz_bound(dt=...)": lambda f: f.lipschitz_bound(dt=0.1),
    "LipschitzBound.samples": lambda f: LipschitzBound(1.0, (0.0, 1.0), formula=f).samples(0.1),
    "horizon": lambda f: f.horizon,
    "horizon_samples": lambda f: f.horizon_samples(0.1),
    "horizon_fits": lambda f: f.horizon_fits(SIG),
    "str()": str,
    "repr": repr,
    "hash()": hash,
    "==": lambda f: f == _deep(DEEP),
}


def test_depth_is_measured_without_recursion():
    assert formula_depth(P) == 0
    assert formula_depth(Not(P) & Always(Not(Not(P)), 0, 1)) == 4  # And > G > Not > Not > p
    assert formula_depth(_deep(DEEP)) == DEEP


@pytest.mark.parametrize("method", sorted(METHODS))
def test_a_too_deep_formula_raises_formula_depth_error_naming_its_depth(method):
    phi = _deep(DEEP)
    with pytest.raises(FormulaDepthError) as err:
        METHODS[method](phi)
    message = str(err.value)
    called = {"repr": "str()", "horizon_fits": "horizon_samples"}.get(method, method)
    assert message.startswith(called.split("(dt")[0] + " of a formula")
    assert f"{DEEP} levels deep" in message
    assert f"recursion limit ({sys.getrecursionlimit()}" in message
    assert "sys.setrecursionlimit" in message and "And(*parts)" in message
    assert err.value.formula is phi  # the node the user called, not an inner one
    assert isinstance(err.value, SpecificationError) and isinstance(err.value, STLCBFError)


def test_a_formula_at_parse_limit_works_in_every_method():
    # 50 Not (even: the identity), then 50 G[0, 0.1] (one sample more each): rho(t) is the
    # min of p over [t, t + 50] cut to the 3-sample signal, so rho(0) = min(0.5, -0.25, 2.0)
    def build():
        phi = P
        for _ in range(MAX_NESTING // 2):
            phi = Not(phi)
        for _ in range(MAX_NESTING // 2):
            phi = Always(phi, 0.0, 0.1)
        return phi

    phi = build()
    assert formula_depth(phi) == MAX_NESTING
    assert phi == build() and hash(phi) == hash(build())
    assert str(phi).count("G[0,0.1]") == MAX_NESTING // 2
    assert phi.robustness(SIG, 0) == -0.25 and phi.robustness_trace(SIG).tolist()[0] == -0.25
    assert phi.horizon_samples(0.1) == MAX_NESTING // 2
    assert phi.lipschitz_bound(dt=0.1).window_samples == (0, MAX_NESTING // 2)
    rho, grad = robustness_gradient(phi, SIG, 0)  # the active sample is 1, where p = -0.25
    assert rho == -0.25 and grad.tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]


def test_a_recursion_error_of_a_shallow_formula_is_not_renamed():
    # a predicate whose own function recurses without end: not the formula's depth
    def runaway(x, k, exo):
        return runaway(x, k, exo)

    phi = Always(Predicate(runaway, 1.0, "runaway"), 0, 1)
    with pytest.raises(RecursionError) as err:
        phi.robustness(SIG)
    assert not isinstance(err.value, FormulaDepthError)


CLONES = {
    "pickle": lambda f: pickle.loads(pickle.dumps(f)),
    "pickle protocol 2": lambda f: pickle.loads(pickle.dumps(f, protocol=2)),
    "deepcopy": copy.deepcopy,
    "copy": copy.copy,
}


@pytest.mark.parametrize("clone", sorted(CLONES))
@pytest.mark.parametrize("levels", [MAX_NESTING, 200, DEEP])
def test_pickle_and_copy_work_at_any_depth(clone, levels):
    # pickle and copy recurse per object met; operator nodes travel as a flat list, so a
    # formula past the recursion limit (was: the pickler's RecursionError from ~300 levels)
    # round-trips: the same node list (types, intervals, predicates) at every depth
    from stl_cbf.formulas import _flatten

    phi = _deep(levels)
    twin = CLONES[clone](phi)
    assert twin is not phi and formula_depth(twin) == levels
    assert _flatten(twin) == _flatten(phi)
    if levels <= 200:  # within the recursion limit: every method answers alike
        assert twin == phi and hash(twin) == hash(phi) and str(twin) == str(phi)
        assert twin.robustness_trace(SIG).tolist() == phi.robustness_trace(SIG).tolist()
    else:
        with pytest.raises(FormulaDepthError, match=f"formula {levels} levels deep"):
            twin.robustness(SIG, 0)


def test_a_shared_subformula_is_rebuilt_shared():
    # a DAG stays a DAG: the shared child is listed once (the pickle stays linear in size)
    shared = Always(Not(P), 0.0, 0.1)
    phi = Not(shared) & Always(shared, 0, 1, "samples")
    for twin in (pickle.loads(pickle.dumps(phi)), copy.deepcopy(phi)):
        a, b = twin.children
        assert twin == phi and a.children[0] is b.children[0]


class _TaggedAlways(Always):
    """A user's subclass without ``__slots__``: its own field lives in the instance dict."""

    def __init__(self, child, a, b, tag):
        super().__init__(child, a, b)
        object.__setattr__(self, "tag", tag)


@pytest.mark.parametrize("clone", sorted(CLONES))
def test_a_subclass_field_in_the_instance_dict_survives(clone):
    phi = Not(_TaggedAlways(Always(P, 0.0, 0.1), 0.0, 0.2, tag="mine"))
    twin = CLONES[clone](phi)
    assert type(twin.children[0]) is _TaggedAlways and twin.children[0].tag == "mine"
    assert twin == phi
