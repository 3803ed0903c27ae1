"""STL formulas from text: ``parse("G[0,10](oa) & F[10,10](progress)", predicates)``.

Grammar (EBNF; operators from loosest to tightest binding, intervals in seconds)::

    formula     = implication
    implication = disjunction [ "->" implication ]             (right-associative)
    disjunction = conjunction { ("|" | "||" | "or") conjunction }
    conjunction = until { ("&" | "&&" | "and") until }
    until       = unary { ("U" | "until") [ interval ] unary }  (left-associative)
    unary       = ("!" | "~" | "not") unary
                | ("G" | "always") [ interval ] unary
                | ("F" | "eventually") [ interval ] unary
                | "(" formula ")"
                | NAME
    interval    = "[" number "," number [ "samples" ] "]"
    number      = digits [ "." digits ] [ ("e" | "E") [ "+" | "-" ] digits ] | "inf"
    NAME        = letter { letter | digit | "_" }   (not a keyword)

This is the syntax of rtamt and sentil for the future-time operators (``G``/``always``,
``F``/``eventually``, binary infix ``U``/``until``, ``!``, ``&``, ``|``, ``->``): an omitted
interval is ``[0, inf]``; ``[a, b samples]`` gives the bounds in samples; ``a -> b`` is read as
``!a | b``. Unary operators bind tighter than ``U``, so ``G[0,1] a U b`` is ``(G[0,1] a) U b``.
The keywords (``G F U always eventually until not and or inf samples``) cannot name predicates.

Names are looked up in ``predicates``: a :class:`~stl_cbf.predicates.Predicate` is used under
the mapping's name (:meth:`~stl_cbf.predicates.Predicate.renamed`), so ``str()`` of the result
prints the names of the text and ``parse(str(f), predicates) == f`` when every name used maps to
a Predicate; any other :class:`~stl_cbf.formulas.Formula` is substituted as it is (a macro,
printed expanded by ``str()``, so ``str(f)`` holds the macro's own predicate names, not the
macro's name).

Errors are :class:`~stl_cbf.errors.STLSyntaxError` (a ``SpecificationError``) with the 1-based
column and what was expected; an unknown name lists the known ones. Three nestings are limited
to :data:`MAX_NESTING` (100) levels each and refused the same way, at the column of the token
beyond the limit: parentheses; the prefix operators ``!``, ``G``, ``F`` and ``->`` (the
parser's own recursion); and the depth of the formula built, the operators on its longest path
from the root to a predicate (a chain ``a U b U c`` is ``(a U b) U c``, one level per ``U``; a
macro counts with its own depth), which bounds the recursion of the formula's methods. The text
``str()`` prints for a formula has at most as many parentheses and prefix operators on a path
as the formula has levels, so every formula ``parse`` returns is read back.

Numbers are ASCII digits; a number too large for a float (``1e400``) is an error (write ``inf``
for an unbounded end).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import Any

from stl_cbf._depth import formula_depth
from stl_cbf.errors import SpecificationError, STLSyntaxError
from stl_cbf.formulas import Always, And, Eventually, Formula, Interval, Not, Or, Until
from stl_cbf.predicates import Predicate

__all__ = ["KEYWORDS", "MAX_NESTING", "parse"]

#: Deepest nesting the parser reads, of parentheses, of the prefix operators '!', 'G', 'F', '->',
#: and of the formula built (operators on its longest path); deeper text is an STLSyntaxError
#: (recursive descent, and the formula tree's own recursive methods, would otherwise exceed
#: Python's recursion limit: 200 parentheses already do). Read it as
#: ``from stl_cbf.parse import MAX_NESTING`` (``stl_cbf.parse`` is the function).
MAX_NESTING = 100

KEYWORDS = frozenset(
    {"G", "F", "U", "always", "eventually", "until", "not", "and", "or", "inf", "samples"}
)

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# One alternation, groups by kind: 1 number, 2 name, 3 operator; spaces skipped by the \s*.
_TOKEN = re.compile(
    r"\s*(?:((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)|([A-Za-z_][A-Za-z0-9_]*)"
    r"|(->|&&|\|\||[-!~&|()\[\],]))"
)
_WORD_OPS = {"not": "!", "and": "&", "or": "|", "always": "G", "eventually": "F", "until": "U"}
_WORD_OPS.update({"G": "G", "F": "F", "U": "U"})
_SYMBOL_OPS = {"~": "!", "&&": "&", "||": "|"}
_NUMBER, _NAME_KIND, _OP, _END = "number", "name", "op", "end"
_INF = math.inf
_NESTING_OPS = frozenset({"(", "!", "G", "F"})  # the unary rule recurses on these

# A token is a tuple (kind, value, text, column): kind "number", "name", "op" or "end"; value
# normalized (word and symbol spellings of an operator coincide); text as written, for
# messages; column 1-based.
_Token = tuple


def _tokens(text: str) -> list[_Token]:
    out: list[_Token] = []
    append = out.append
    match = _TOKEN.match
    pos = 0
    end = len(text)
    while pos < end:
        m = match(text, pos)
        if m is None:
            if text[pos:].isspace():  # trailing spaces
                pos = end
            break
        number, name, op = m.groups()
        column = m.start(m.lastindex) + 1
        pos = m.end()
        if name is not None:
            word_op = _WORD_OPS.get(name)
            if word_op is not None:
                append((_OP, word_op, name, column))
            else:
                append((_NAME_KIND, name, name, column))
        elif op is not None:
            append((_OP, _SYMBOL_OPS.get(op, op), op, column))
        else:
            append((_NUMBER, number, number, column))
    if pos != end:
        stripped = len(text) - len(text[pos:].lstrip())
        raise STLSyntaxError(text, stripped + 1, "an operator, a name, a number or '('")
    out.append((_END, "", "end of text", len(text) + 1))
    return out


_SCAN = re.compile(
    r"\s*(?:((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)|([A-Za-z_][A-Za-z0-9_]*)"
    r"|(->|&&|\|\||[-!~&|()\[\],])|(\S))"
)


def _scan(text: str) -> list[_Token] | None:
    """The tokens of :func:`_tokens` in one ``findall``, but with the token's index in place
    of its column (columns are only needed for messages: :meth:`_Parser.column`); ``None``
    if some character starts no token (then :func:`_tokens` raises with its column)."""
    out: list[_Token] = []
    append = out.append
    for i, (number, name, op, _bad) in enumerate(_SCAN.findall(text)):
        if name:
            word_op = _WORD_OPS.get(name)
            append((_NAME_KIND, name, name, i) if word_op is None else (_OP, word_op, name, i))
        elif op:
            append((_OP, _SYMBOL_OPS.get(op, op), op, i))
        elif number:
            append((_NUMBER, number, number, i))
        else:
            return None
    append((_END, "", "end of text", len(out)))
    return out


class _Parser:
    """Recursive descent over the grammar of the module docstring, one method per rule.

    Each rule returns ``(formula, depth)``, the depth of the formula built (operators on its
    longest path to a predicate, as And and Or flatten); a node deeper than MAX_NESTING is
    refused at its operator. ``parens`` and ``prefix`` count the open parentheses and prefix
    operators on the way down (the parser's own recursion).
    """

    def __init__(self, text: str, names: _Names) -> None:
        self.text = text
        self.names = names
        toks = _scan(text)
        self.toks = toks if toks is not None else _tokens(text)  # _tokens raises
        self.i = 0
        self.parens = 0
        self.prefix = 0

    # -- helpers -------------------------------------------------------------------------
    @property
    def tok(self) -> _Token:
        return self.toks[self.i]

    def column(self, tok: _Token) -> int:
        """1-based column of a token of :func:`_scan` (from :func:`_tokens`, for messages)."""
        return _tokens(self.text)[tok[3]][3]

    def fail(self, expected: str, tok: _Token | None = None) -> STLSyntaxError:
        tok = tok or self.tok
        return STLSyntaxError(self.text, self.column(tok), expected, tok[2])

    def too_deep(self, what: str, tok: _Token) -> STLSyntaxError:
        return self.fail(
            f"at most {MAX_NESTING} nested {what} (the nesting is too deep; a formula deeper "
            "than this is built from the Formula classes, whose methods raise "
            "FormulaDepthError past Python's recursion limit)",
            tok,
        )

    def nest(self, tok: _Token) -> None:
        """Enter a '(' or a prefix operator at ``tok``; too deep is an STLSyntaxError there."""
        if tok[1] == "(":
            self.parens += 1
            if self.parens > MAX_NESTING:
                raise self.too_deep("'('", tok)
        else:
            self.prefix += 1
            if self.prefix > MAX_NESTING:
                raise self.too_deep("prefix operators '!', 'G', 'F', '->'", tok)

    def node(self, depth: int, tok: _Token) -> int:
        """``depth`` of a node built at operator ``tok``, if within MAX_NESTING."""
        if depth > MAX_NESTING:
            raise self.too_deep(
                f"operators on a path of the formula (this {tok[2]!r} makes it {depth} deep)",
                tok,
            )
        return depth

    def accept(self, op: str) -> _Token | None:
        tok = self.toks[self.i]
        if tok[1] == op and tok[0] == _OP:
            self.i += 1
            return tok
        return None

    def expect(self, op: str, expected: str) -> _Token:
        tok = self.accept(op)
        if tok is None:
            raise self.fail(expected)
        return tok

    # -- rules ---------------------------------------------------------------------------
    def formula(self) -> tuple[Formula, int]:
        out = self.disjunction()
        tok = self.toks[self.i]
        if tok[1] == "->" and tok[0] == _OP:
            left, d_left = out
            self.i += 1
            self.nest(tok)
            right, d_right = self.formula()
            self.prefix -= 1
            # Or(Not(left), right): an Or on the right is flattened into it
            depth = max(d_left + 2, d_right if type(right) is Or else d_right + 1)
            return Or(Not(left), right), self.node(depth, tok)
        return out  # the tuple as it is (parse's hot path: no repacking)

    def disjunction(self) -> tuple[Formula, int]:
        return self.chain("|", Or, self.conjunction)

    def conjunction(self) -> tuple[Formula, int]:
        return self.chain("&", And, self.until)

    def chain(
        self, op: str, cls: type, operand: Callable[[], tuple[Formula, int]]
    ) -> tuple[Formula, int]:
        """``operand (op operand)*`` as one ``cls`` node, and the depth of what it builds."""
        out = operand()
        tok = self.toks[self.i]
        if tok[1] != op or tok[0] != _OP:
            return out
        first, depth = out
        parts = [first]
        if type(first) is not cls:  # an operand of the same kind (in parentheses) flattens in
            depth += 1
            if depth > MAX_NESTING:
                self.node(depth, tok)  # raises
        while tok[1] == op and tok[0] == _OP:
            self.i += 1
            part, d_part = operand()
            parts.append(part)
            if type(part) is not cls:
                d_part += 1
            if d_part > depth:
                depth = self.node(d_part, tok)
            tok = self.toks[self.i]
        return cls(*parts), depth

    def until(self) -> tuple[Formula, int]:
        left, depth = self.unary()
        tok = self.toks[self.i]
        while tok[1] == "U" and tok[0] == _OP:
            self.i += 1
            interval = self.interval()
            right, d_right = self.unary()
            left = Until(left, right, interval)
            depth = (depth if depth > d_right else d_right) + 1
            if depth > MAX_NESTING:
                self.node(depth, tok)  # raises
            tok = self.toks[self.i]
        return left, depth

    def unary(self) -> tuple[Formula, int]:
        tok = self.toks[self.i]
        kind, value = tok[0], tok[1]
        if kind == _NAME_KIND:
            self.i += 1
            return self.lookup(tok)
        if kind == _OP and value in _NESTING_OPS:
            self.i += 1
            self.nest(tok)
            if value == "(":
                out, depth = self.formula()
                if not self.accept(")"):
                    raise self.fail(f"')' to close the '(' of column {self.column(tok)}")
                self.parens -= 1
                return out, depth
            if value == "!":
                child, depth = self.unary()
                out = Not(child)
            else:
                interval = self.interval()
                child, depth = self.unary()
                out = (Always if value == "G" else Eventually)(child, interval)
            self.prefix -= 1
            depth += 1
            if depth > MAX_NESTING:
                self.node(depth, tok)  # raises
            return out, depth
        raise self.fail("a formula: a predicate name, '(', '!', 'G', 'F'")

    def interval(self) -> Interval:
        open_tok = self.accept("[")
        if open_tok is None:
            return Interval(0.0, math.inf)
        a = self.number("the interval's start (a number of seconds)")
        self.expect(",", "',' between the interval's bounds")
        b = self.number("the interval's end (a number of seconds or 'inf')")
        unit = "seconds"
        tok = self.toks[self.i]
        if tok[0] == _NAME_KIND and tok[1] == "samples":
            self.i += 1
            unit = "samples"
        self.expect(
            "]", "']' to close the interval" + ("" if unit == "samples" else " (or 'samples')")
        )
        if unit == "samples" and 0.0 <= a <= b < 2.0**53 and a == int(a) and b == int(b):
            return Interval(int(a), int(b), "samples")  # whole samples: Interval's fast path
        try:
            return Interval(a, b, unit)
        except SpecificationError as err:
            start = self.column(open_tok)
            written = self.text[start - 1 : self.column(self.toks[self.i - 1])]
            raise STLSyntaxError(self.text, start, f"a valid interval ({err})", written) from None

    def number(self, expected: str) -> float:
        tok = self.toks[self.i]
        if tok[0] == _NUMBER:
            self.i += 1
            value = float(tok[1])
            if value == _INF:
                raise self.fail(
                    "a number a float can hold (this one overflows to inf; write 'inf' for an "
                    "unbounded end)",
                    tok,
                )
            return value
        if tok[0] == _NAME_KIND and tok[1] == "inf":
            self.i += 1
            return math.inf
        raise self.fail(expected)

    def lookup(self, tok: _Token) -> tuple[Formula, int]:
        value = tok[1]
        if value in KEYWORDS:
            raise self.fail(f"a predicate name ({value!r} is a keyword)", tok)
        found = self.names.get(value)
        if found is None:
            known = ", ".join(sorted(self.names)) or "none: the mapping is empty"
            raise STLSyntaxError(
                self.text, self.column(tok), f"a known predicate name (known: {known})", tok[2]
            )
        if found[1] > MAX_NESTING:
            raise self.fail(
                f"a formula at most {MAX_NESTING} levels deep (the macro {value!r} is "
                f"{found[1]} levels deep; use it from the Formula classes instead of the text)",
                tok,
            )
        return found


def _check_names(predicates: Mapping[str, Any]) -> None:
    if not isinstance(predicates, Mapping):
        raise SpecificationError(
            f"predicates = {type(predicates).__name__}: expected a mapping name -> Predicate or "
            "Formula"
        )
    for name, value in predicates.items():
        if not isinstance(name, str) or not _NAME.match(name) or name in KEYWORDS:
            raise SpecificationError(
                f"predicate name {name!r}: expected an identifier (letters, digits, '_', not "
                f"starting with a digit) that is not a keyword ({', '.join(sorted(KEYWORDS))})"
            )
        if not isinstance(value, Formula):
            raise SpecificationError(
                f"predicates[{name!r}] = {value!r}: expected a Predicate or a Formula"
            )


class _Names:
    """The mapping's entries with their depths, ``(formula, depth)``: a Predicate renamed to its
    key, a macro's depth computed, on first use (once per parse)."""

    def __init__(self, predicates: Mapping[str, Formula]) -> None:
        self._raw = predicates
        self._done: dict[str, tuple[Formula, int]] = {}

    def __iter__(self):
        return iter(self._raw)

    def get(self, name: str) -> tuple[Formula, int] | None:
        hit = self._done.get(name)
        if hit is None:
            value = self._raw.get(name)
            if value is None:
                return None
            if isinstance(value, Predicate):
                if value.name != name:
                    value = value.renamed(name)
                hit = (value, 0)
            else:
                hit = (value, formula_depth(value))
            self._done[name] = hit
        return hit


def parse(text: str, predicates: Mapping[str, Any]) -> Formula:
    """Build a formula from text (grammar in the module docstring).

    Args:
        text: the specification, e.g. ``"G[0,10](safe) & F[0,10](goal)"``; intervals in seconds.
        predicates: ``name -> Predicate`` (used under that name) or ``name -> Formula``
            (substituted).

    Returns:
        The formula, at most :data:`MAX_NESTING` levels deep; ``parse(str(f), predicates) == f``
        when every name in ``text`` maps to a Predicate (a macro is printed expanded).

    Raises:
        STLSyntaxError: on a syntax error, an unknown name, a number that overflows a float or
            nesting deeper than :data:`MAX_NESTING` (column and what was expected).
        SpecificationError: on a bad ``predicates`` mapping.

    Example:
        >>> from stl_cbf import LinearPredicate, parse
        >>> preds = {"x_pos": LinearPredicate([1.0], 0.0), "x_big": LinearPredicate([1.0], 2.0)}
        >>> print(parse("always[0, 2.5](x_pos) && eventually x_big", preds))
        G[0,2.5](x_pos) & F[0,inf](x_big)
    """
    if not isinstance(text, str):
        raise SpecificationError(f"parse expects the formula as a str, got {type(text).__name__}")
    _check_names(predicates)
    parser = _Parser(text, _Names(predicates))
    out = parser.formula()[0]
    if parser.tok[0] != _END:
        raise parser.fail("an operator ('&', '|', '->', 'U') or the end of the formula")
    return out
