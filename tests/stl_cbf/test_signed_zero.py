"""docs/stl.md: ``robustness(s, t) == robustness_trace(s)[t]`` in value on signals of +-0
samples, where the two may pick zeros of different sign (min/max of 0.0 and -0.0)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stl_cbf import Always, And, Eventually, LinearPredicate, Not, Or, Signal, Until

from ._formulas import intervals

# Offsets 0: a sample of +-0 gives a predicate robustness of +-0.
P = LinearPredicate([1.0, 0.0], 0.0, name="p")
Q = LinearPredicate([0.0, 1.0], 0.0, name="q")
_IV = intervals()


def _extend(children):
    return st.one_of(
        children.map(Not),
        st.tuples(children, children).map(lambda c: And(*c)),
        st.tuples(children, children).map(lambda c: Or(*c)),
        st.tuples(children, _IV).map(lambda c: Always(c[0], c[1])),
        st.tuples(children, _IV).map(lambda c: Eventually(c[0], c[1])),
        st.tuples(children, children, _IV).map(lambda c: Until(c[0], c[1], c[2])),
    )


_ZERO_HEAVY = st.sampled_from([0.0, -0.0, 1.0, -1.0])


@settings(max_examples=300, derandomize=True, deadline=None)
@given(
    st.recursive(st.sampled_from([P, Q]), _extend, max_leaves=5),
    st.lists(st.tuples(_ZERO_HEAVY, _ZERO_HEAVY), min_size=1, max_size=8),
    st.sampled_from([0.3, 0.5, 1.0]),
)
def test_pointwise_equals_trace_in_value_on_signed_zeros(phi, samples, dt):
    sig = Signal(np.array(samples), dt=dt)
    trace = phi.robustness_trace(sig)
    for t in range(len(samples)):
        rho = phi.robustness(sig, t)
        assert rho == trace[t]
        assert (rho > 0, rho >= 0) == (trace[t] > 0, trace[t] >= 0)


def test_a_zero_of_either_sign_is_the_same_value():
    """The case docs/stl.md names: G[2,4 samples](p) over p-samples 0.0, -0.0, 0.0, ...
    min over {0.0, -0.0} is 0 either way (IEEE 754: 0.0 == -0.0)."""
    x = [0.0, -0.0, 0.0, 1.0, -0.0, -0.0, -1.0, 1.0]
    sig = Signal(np.array([[v, 0.0] for v in x]), dt=0.5)
    phi = Always(P, 2, 4, unit="samples")
    trace = phi.robustness_trace(sig)
    assert phi.robustness(sig, 0) == trace[0] == 0.0  # min(x[2], x[3], x[4]) = min(0, 1, -0)
