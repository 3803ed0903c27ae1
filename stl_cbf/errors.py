"""Exceptions raised by stl_cbf: one base class, one subclass per kind of mistake.

Every message names the value received and how to fix it. Library code raises these; it never uses
``assert`` for user input.
"""

from __future__ import annotations


class STLCBFError(Exception):
    """Base class of every error stl_cbf raises on purpose."""


class SpecificationError(STLCBFError, ValueError):
    """An STL formula or interval that cannot be built (e.g. ``a > b``, negative bounds)."""


class FormulaDepthError(SpecificationError):
    """A formula nested too deep for Python's recursion limit in one of its recursive methods
    (``robustness``, ``str``, ``hash``, ...); the message names the depth and the fix.

    Attributes:
        formula: the formula whose method was called.
        operation: the method, e.g. ``"robustness"``.
    """

    def __init__(self, formula: object, operation: str) -> None:
        super().__init__(formula, operation)
        self.formula = formula
        self.operation = operation

    def __str__(self) -> str:
        import sys

        from stl_cbf._depth import formula_depth

        depth = formula_depth(self.formula)
        return (
            f"{self.operation} of a formula {depth} levels deep (operators on its longest path "
            f"to a predicate) exceeds Python's recursion limit ({sys.getrecursionlimit()}; the "
            "formula's methods recurse once or more per level): build it shallower (an n-ary "
            "And(*parts) or Or(*parts) is one level for any number of operands; stl_cbf.parse "
            "keeps formulas within 100 levels) or raise the limit with sys.setrecursionlimit"
        )

    def __reduce__(self):  # the default would call __init__ with the message only
        return (type(self), (self.formula, self.operation))


class SignalError(STLCBFError, ValueError):
    """A signal with a wrong shape, a non-finite sample, a bad ``dt``, or too short for a window."""


class TubeError(STLCBFError, ValueError):
    """An expert tube that cannot be built, e.g. from an expert whose rho(s, 0) is negative."""


class FilterError(STLCBFError, ValueError):
    """A safety filter with inconsistent shapes, a bad class-K function, or no backend."""


class ActiveSetError(STLCBFError, RuntimeError):
    """The exact active-set solver ended without an answer: its step bound ``max_iter`` ran
    out, or its active rows became dependent (neither happens on a well-posed problem; both can
    on nearly parallel rows of tiny gradient). The message names the steps and the sizes."""


class BackendUnavailableError(STLCBFError, ImportError):
    """An optional solver backend (cvxpy/Clarabel, cvxopt) is not installed."""


class ScenarioError(STLCBFError, ValueError):
    """Invalid parameters of the maze scenario (seed, grid, speeds, schedule)."""


class STLSyntaxError(SpecificationError):
    """A formula text that :func:`stl_cbf.parse` cannot read: where, and what was expected.

    Attributes:
        text: the formula text.
        column: 1-based column of the offending token.
        expected: what the grammar expected there.
        got: the text found there (``"end of text"`` at the end).
    """

    def __init__(self, text: str, column: int, expected: str, got: str | None = None) -> None:
        self.text = text
        self.column = column
        self.expected = expected
        if got is None:
            got = text[column - 1 : column] if column <= len(text) else "end of text"
        self.got = got
        caret = " " * (column - 1) + "^"
        super().__init__(f"column {column}: expected {expected}, got {got!r}\n  {text}\n  {caret}")

    def __reduce__(self):  # the default would call __init__ with the message only
        return (type(self), (self.text, self.column, self.expected, self.got))
