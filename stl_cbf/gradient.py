"""(Sub)gradient of the robustness ``rho(s, t)`` with respect to the samples of ``s``.

Max/min robustness is piecewise: at almost every signal ``rho(s, t)`` equals ``+-h_mu(s[k])``
for ONE predicate ``mu`` and ONE sample ``k`` (the active pair), and its gradient is that
predicate's gradient at that sample, placed in row ``k`` (with the sign of the negations on the
way). The active pair is found top-down, following the semantics of :mod:`stl_cbf.formulas`:

- ``~phi``: the pair of ``phi``, sign flipped;
- ``&`` / ``|``: the child with the smallest / largest value at ``t``;
- ``G[a,b]`` / ``F[a,b]``: the child at the sample of ``[t+a, t+b]`` (truncated to the signal)
  with the smallest / largest value;
- ``phi U[a,b] psi``: the ``t'`` maximizing ``min(rho_psi(t'), min_{t'' in [t, t']}
  rho_phi(t''))``, then ``psi`` at ``t'`` if its value is the smaller one, else ``phi`` at its
  minimizing ``t''``.

Ties (a measure-zero set of signals) take the first child and the earliest sample: the result is
then one element of the subdifferential (the gradient of one active piece). Where ``rho = +-inf``
(every window cut off by the end of the signal) the gradient is zero.
"""

from __future__ import annotations

import math

import numpy as np

from stl_cbf import formulas as fm
from stl_cbf._depth import too_deep
from stl_cbf.errors import FormulaDepthError, SpecificationError
from stl_cbf.predicates import Predicate
from stl_cbf.signal import Signal

__all__ = ["robustness_gradient"]


def _active(node: fm.Formula, ctx: fm._Context, i: int, sign: float):
    """The active ``(predicate, relative sample, sign)`` of ``node`` at relative sample ``i``.

    ``None`` when the value there is an infinity that no sample determines.
    """
    while True:
        if isinstance(node, Predicate):
            return node, i, sign
        if isinstance(node, fm.Not):
            node, sign = node.child, -sign
            continue
        if isinstance(node, (fm.And, fm.Or)):
            vals = [float(c._eval(ctx, False)[i]) for c in node.children]
            pick = vals.index(min(vals) if isinstance(node, fm.And) else max(vals))
            node = node.children[pick]
            continue
        T = ctx.x.shape[0]
        if isinstance(node, (fm.Always, fm.Eventually)):
            a, b = node.interval.to_samples(ctx.dt)
            lo, hi = i + a, T - 1 if b is None else min(i + b, T - 1)
            if lo > hi:
                return None
            r = node.child._eval(ctx, False)[lo : hi + 1]
            i = lo + int(np.argmin(r) if isinstance(node, fm.Always) else np.argmax(r))
            node = node.child
            continue
        if isinstance(node, fm.Until):
            a, b = node.interval.to_samples(ctx.dt)
            lo, hi = i + a, T - 1 if b is None else min(i + b, T - 1)
            if lo > hi:
                return None
            r1 = node.left._eval(ctx, False)
            r2 = node.right._eval(ctx, False)
            run = np.minimum.accumulate(r1[i : hi + 1])  # min r1[i .. t'] for t' = i .. hi
            vals = np.minimum(r2[lo : hi + 1], run[a:])
            k = int(np.argmax(vals))
            t_star = lo + k
            if r2[t_star] <= run[a + k]:
                node, i = node.right, t_star
            else:
                node, i = node.left, i + int(np.argmin(r1[i : t_star + 1]))
            continue
        raise SpecificationError(
            f"robustness_gradient does not know the formula node {type(node).__name__}"
        )


def robustness_gradient(
    formula: fm.Formula, signal: Signal, t: int = 0
) -> tuple[float, np.ndarray]:
    """``rho(s, t)`` and its (sub)gradient with respect to every sample of ``s``.

    Args:
        formula: the STL formula; its predicates must have gradients (the built-in ones do; a
            :class:`~stl_cbf.predicates.Predicate` needs ``gradient=``, unless its Lipschitz
            constant is 0).
        signal: the signal ``s``, ``(T, n)`` samples.
        t: sample index, ``0 <= t < T``.

    Returns:
        ``(rho, grad)``: ``rho = formula.robustness(signal, t)`` and ``grad`` of shape ``(T, n)``,
        like ``signal.values``, zero except in the row of the active sample.

    Raises:
        SignalError: ``t`` outside the signal, or a predicate's gradient that is not finite.
        SpecificationError: ``formula`` not a Formula (e.g. a text: ``parse`` it first), a
            predicate without a gradient or with a gradient of the wrong shape or type.
        FormulaDepthError: a formula too deep for Python's recursion limit.
    """
    if not isinstance(formula, fm.Formula):
        hint = (
            ": parse it first, stl_cbf.parse(text, predicates)" if isinstance(formula, str) else ""
        )
        raise SpecificationError(
            f"robustness_gradient expects a Formula, got {type(formula).__name__} {formula!r}{hint}"
        )
    try:
        return _gradient(formula, signal, t)
    except (RecursionError, FormulaDepthError) as err:
        raise too_deep(formula, "robustness_gradient", err) from None


def _gradient(formula: fm.Formula, signal: Signal, t: int) -> tuple[float, np.ndarray]:
    start, stop = formula._slice(signal, t)
    x = signal.values[start:stop]
    exo = {name: arr[start:stop] for name, arr in signal._exogenous.items()}
    ctx = fm._Context(x, start, exo, signal.dt)
    rho = float(formula._eval(ctx, False)[0])
    grad = np.zeros(signal.values.shape)
    if not math.isfinite(rho):
        return rho, grad
    found = _active(formula, ctx, 0, 1.0)
    if found is None:
        return rho, grad
    pred, j, sign = found
    row = fm._Context(x[j : j + 1], start + j, {k: v[j : j + 1] for k, v in exo.items()}, ctx.dt)
    grad[start + j] = sign * pred._gradient(row)[0]
    return rho, grad
