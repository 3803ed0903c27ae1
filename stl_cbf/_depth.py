"""Formula depth: measured without recursion, and the error a too-deep formula raises.

A formula's methods (robustness, str, hash, ==, the Lipschitz bound, the gradient) recurse once
or more per level of the tree, so a formula built from the classes thousands of levels deep
exceeds Python's recursion limit. Nothing is measured at construction (building formulas is on
hot paths): a ``RecursionError`` is caught at the public entry points and turned into a
:class:`~stl_cbf.errors.FormulaDepthError` naming the depth, computed then, iteratively.
"""

from __future__ import annotations

from typing import Any

from stl_cbf.errors import FormulaDepthError

__all__ = ["formula_depth", "guard_recursion", "too_deep"]

# Formulas this shallow (stl_cbf.parse.MAX_NESTING) are not the cause of a RecursionError: the
# caller's own stack, or a predicate's function, is. Their error is passed on unchanged.
_SHALLOW = 100


def formula_depth(formula: Any) -> int:
    """Operators on the longest path from ``formula`` to a predicate (a predicate: 0).

    Iterative (an explicit stack), so it answers for formulas of any depth; a subformula shared
    by several parents is measured once.
    """
    memo: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(formula, False)]
    while stack:
        node, expanded = stack.pop()
        key = id(node)
        if key in memo:
            continue
        kids = node.children
        if not kids:
            memo[key] = 0
        elif expanded:  # every child was measured (pushed after this node, popped before it)
            memo[key] = 1 + max(memo[id(c)] for c in kids)
        else:
            stack.append((node, True))
            stack.extend((c, False) for c in kids if id(c) not in memo)
    return memo[id(formula)]


def too_deep(formula: Any, operation: str, err: Exception) -> Exception:
    """The exception for a ``RecursionError`` (or a :class:`FormulaDepthError` of a method it
    called) caught at ``formula``'s public method ``operation``: a FormulaDepthError naming
    ``formula`` and ``operation`` if the formula is deep, else ``err`` itself."""
    if isinstance(err, FormulaDepthError):
        err.formula = formula
        err.operation = operation
        return err
    if formula_depth(formula) <= _SHALLOW:
        return err
    return FormulaDepthError(formula, operation)


def guard_recursion(method: Any, operation: str) -> Any:
    """``method`` (a recursive ``__str__`` / ``__eq__`` / ``__hash__``) raising
    :class:`FormulaDepthError` instead of ``RecursionError``.

    The innermost caller that catches the ``RecursionError`` raises the error; every caller
    above re-points it at its own node, so the error names the formula the user called.
    """

    def guarded(self: Any, *args: Any) -> Any:
        try:
            return method(self, *args)
        except RecursionError:
            raise FormulaDepthError(self, operation) from None
        except FormulaDepthError as err:
            err.formula = self
            raise

    guarded.__name__ = method.__name__
    guarded.__qualname__ = method.__qualname__
    guarded.__doc__ = method.__doc__
    guarded._depth_guarded = True  # type: ignore[attr-defined]
    return guarded
