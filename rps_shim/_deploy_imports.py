"""Static import scanning shared by ``rps_shim bundle`` and ``rps_shim verify`` (shim-only).

Every ``import``/``from ... import`` statement (and ``importlib.import_module("literal")`` /
``__import__("literal")`` call) of a source file is found with :mod:`ast` and classified by when
it runs:

* ``"eager"``: at module level (also inside ``if``/``with``/class bodies): runs on import.
* ``"deferred"``: inside a function body: runs only if that function is called.
* ``"optional"``: inside the body of a ``try`` whose handlers catch ``ImportError`` (or
  ``ModuleNotFoundError``, ``Exception``, ``BaseException``, a bare ``except``): a missing module
  is handled by the script itself; or inside such a handler (the local fallback, e.g.
  ``except ImportError: import rps_shim``), which runs only where the first import failed.
* ``"typing"``: under ``if TYPE_CHECKING:``: never runs.
* ``"version"``: in the branch of an ``if sys.version_info <op> (major, minor)`` test (also
  ``sys.version_info[:2]``, ``[0]``, ``[1]``) that is false on the target Python given to
  :func:`scan_imports` (the server's 3.10): never runs there, e.g. ``import tomllib`` under
  ``if sys.version_info >= (3, 11):`` (vermin judges such guards the same way).
"""

from __future__ import annotations

import ast
import operator
from dataclasses import dataclass

_IMPORT_ERRORS = frozenset({"ImportError", "ModuleNotFoundError", "Exception", "BaseException"})
_KIND_ORDER = {"eager": 0, "deferred": 1, "optional": 2, "typing": 3, "version": 4}
_COMPARE = {
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
}


@dataclass(frozen=True)
class ImportRef:
    """One import found in a source file.

    Attributes:
        module: absolute dotted module name (relative imports already resolved).
        names: for ``from module import a, b``: ``("a", "b")`` (each may be a submodule); else ().
        kind: "eager", "deferred", "optional", "typing" or "version" (module docstring).
        filename: the file as shown in messages (e.g. "main.py", "stl_cbf/maze/trial.py").
        lineno: 1-based line of the statement.
    """

    module: str
    names: tuple[str, ...]
    kind: str
    filename: str
    lineno: int

    @property
    def top(self) -> str:
        """The top-level package name (``"stl_cbf"`` for ``stl_cbf.maze.trial``)."""
        return self.module.split(".")[0]

    def where(self) -> str:
        """``"main.py:12"``."""
        return f"{self.filename}:{self.lineno}"


class RelativeImportError(ValueError):
    """A relative import that cannot be resolved (in a script, or beyond the top package)."""


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    if handler.type is None:
        return True
    types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    for node in types:
        name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", None)
        if name in _IMPORT_ERRORS:
            return True
    return False


def _is_version_info(node: ast.expr) -> bool:
    if isinstance(node, ast.Attribute):
        return node.attr == "version_info" and getattr(node.value, "id", None) == "sys"
    return isinstance(node, ast.Name) and node.id == "version_info"


def _version_test(test: ast.expr, python: tuple[int, int]) -> bool | None:
    """The value of ``sys.version_info <op> literal`` on ``python`` (major, minor), or None if
    ``test`` is not such a test or its value depends on more than (major, minor)."""
    if isinstance(test, ast.UnaryOp) and isinstance(test.op, ast.Not):
        inner = _version_test(test.operand, python)
        return None if inner is None else not inner
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1):
        return None
    compare = _COMPARE.get(type(test.ops[0]))
    left, right = test.left, test.comparators[0]
    if compare is None:
        return None
    if _is_version_info(left):
        # (major, minor, 0) stands for the real 5-tuple: against a literal of at most two
        # entries both compare alike (equal prefixes: the longer tuple is the greater)
        known: int | tuple = (*python, 0)
    elif isinstance(left, ast.Subscript) and _is_version_info(left.value):
        index = left.slice
        if isinstance(index, ast.Slice) and index.lower is None and index.step is None:
            stop = getattr(index.upper, "value", None)
            if type(stop) is not int or not 1 <= stop <= 2:
                return None
            known = tuple(python[:stop])
        elif isinstance(index, ast.Constant) and index.value in (0, 1):
            known = python[index.value]
        else:
            return None
    else:
        return None
    try:
        literal = ast.literal_eval(right)
    except ValueError:
        return None
    if isinstance(known, tuple):
        if not (isinstance(literal, tuple) and all(type(v) is int for v in literal)):
            return None
        if len(literal) > len(python):
            return None  # the micro version of the target is not known
    elif type(literal) is not int:
        return None
    return bool(compare(known, literal))


def _is_type_checking(test: ast.expr) -> bool:
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


def resolve_relative(module: str | None, level: int, package: str | None, filename: str) -> str:
    """Absolute name of ``from <level dots><module> import ...`` inside ``package``.

    Raises:
        RelativeImportError: in a top-level script (``package`` None/empty) or above the top.
    """
    if level == 0:
        return module or ""
    if not package:
        raise RelativeImportError(
            f"{filename}: relative import {'.' * level}{module or ''} in a top-level script; "
            "use an absolute import (the main file is not part of a package)"
        )
    parts = package.split(".")
    if level > len(parts):
        raise RelativeImportError(
            f"{filename}: relative import {'.' * level}{module or ''} goes above the top package "
            f"{parts[0]!r}"
        )
    base = ".".join(parts[: len(parts) - level + 1])
    return f"{base}.{module}" if module else base


class _Scanner(ast.NodeVisitor):
    def __init__(
        self, filename: str, package: str | None, python: tuple[int, int] | None = None
    ) -> None:
        self.filename = filename
        self.package = package
        self.python = python
        self.refs: list[ImportRef] = []
        self._function = 0
        self._optional = 0

    def _kind(self) -> str:
        if self._optional:
            return "optional"
        return "deferred" if self._function else "eager"

    def _add(self, module: str, names: tuple[str, ...], lineno: int, kind: str | None = None):
        self.refs.append(ImportRef(module, names, kind or self._kind(), self.filename, lineno))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, (), node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        module = resolve_relative(node.module, node.level, self.package, self.filename)
        if module == "__future__":
            return
        self._add(module, tuple(a.name for a in node.names if a.name != "*"), node.lineno)

    def _function_body(self, node: ast.AST) -> None:
        self._function += 1
        self.generic_visit(node)
        self._function -= 1

    visit_FunctionDef = _function_body  # noqa: N815 (ast.NodeVisitor names)
    visit_AsyncFunctionDef = _function_body  # noqa: N815
    visit_Lambda = _function_body  # noqa: N815

    def visit_Try(self, node: ast.Try) -> None:
        optional = any(_catches_import_error(h) for h in node.handlers)
        self._optional += optional
        for stmt in node.body:
            self.visit(stmt)
        # a handler of ImportError runs only where an import failed: the local fallback
        for handler in node.handlers:
            fallback = _catches_import_error(handler)
            self._optional += fallback
            self.visit(handler)
            self._optional -= fallback
        self._optional -= optional
        for part in (node.orelse, node.finalbody):
            for stmt in part:
                self.visit(stmt)

    visit_TryStar = visit_Try  # noqa: N815 - Python 3.11 ``except*`` (flagged separately by vermin)

    def _visit_as(self, statements: list[ast.stmt], kind: str | None) -> None:
        """Visit ``statements``; with ``kind``, every import found there gets that kind."""
        before = len(self.refs)
        for stmt in statements:
            self.visit(stmt)
        if kind is not None:
            self.refs[before:] = [
                ImportRef(r.module, r.names, kind, r.filename, r.lineno) for r in self.refs[before:]
            ]

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test):
            self._visit_as(node.body, "typing")
            self._visit_as(node.orelse, None)
            return
        verdict = None if self.python is None else _version_test(node.test, self.python)
        if verdict is None:
            self.generic_visit(node)
            return
        self.visit(node.test)
        self._visit_as(node.body, None if verdict else "version")
        self._visit_as(node.orelse, "version" if verdict else None)

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if (
            name in ("import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and not node.args[0].value.startswith(".")
        ):
            self._add(node.args[0].value, (), node.lineno)
        self.generic_visit(node)


def scan_imports(
    source: str,
    filename: str,
    package: str | None = None,
    python: tuple[int, int] | None = None,
) -> list[ImportRef]:
    """All imports of ``source`` in file order.

    Args:
        source: Python source text.
        filename: name used in messages.
        package: the module's ``__package__`` (None for a top-level script or module).
        python: the (major, minor) the code will run on; imports in a branch of an
            ``if sys.version_info ...`` test that is false there get kind "version". None: no
            branch is judged by version.

    Raises:
        SyntaxError: if the source does not parse with the running interpreter.
        RelativeImportError: for an unresolvable relative import.
    """
    tree = ast.parse(source, filename=filename)
    scanner = _Scanner(filename, package, python)
    scanner.visit(tree)
    return sorted(scanner.refs, key=lambda r: (r.lineno, _KIND_ORDER[r.kind], r.module))


def package_of(module: str, is_package: bool) -> str | None:
    """``__package__`` of a module: itself for a package, else its parent (None at top level)."""
    if is_package:
        return module
    parent = module.rpartition(".")[0]
    return parent or None
