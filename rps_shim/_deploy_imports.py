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
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

_IMPORT_ERRORS = frozenset({"ImportError", "ModuleNotFoundError", "Exception", "BaseException"})
_KIND_ORDER = {"eager": 0, "deferred": 1, "optional": 2, "typing": 3}


@dataclass(frozen=True)
class ImportRef:
    """One import found in a source file.

    Attributes:
        module: absolute dotted module name (relative imports already resolved).
        names: for ``from module import a, b``: ``("a", "b")`` (each may be a submodule); else ().
        kind: "eager", "deferred", "optional" or "typing" (see the module docstring).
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
    def __init__(self, filename: str, package: str | None) -> None:
        self.filename = filename
        self.package = package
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

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test):
            before = len(self.refs)
            for stmt in node.body:
                self.visit(stmt)
            self.refs[before:] = [
                ImportRef(r.module, r.names, "typing", r.filename, r.lineno)
                for r in self.refs[before:]
            ]
            for stmt in node.orelse:
                self.visit(stmt)
            return
        self.generic_visit(node)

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


def scan_imports(source: str, filename: str, package: str | None = None) -> list[ImportRef]:
    """All imports of ``source`` in file order.

    Args:
        source: Python source text.
        filename: name used in messages.
        package: the module's ``__package__`` (None for a top-level script or module).

    Raises:
        SyntaxError: if the source does not parse with the running interpreter.
        RelativeImportError: for an unresolvable relative import.
    """
    tree = ast.parse(source, filename=filename)
    scanner = _Scanner(filename, package)
    scanner.visit(tree)
    return sorted(scanner.refs, key=lambda r: (r.lineno, _KIND_ORDER[r.kind], r.module))


def package_of(module: str, is_package: bool) -> str | None:
    """``__package__`` of a module: itself for a package, else its parent (None at top level)."""
    if is_package:
        return module
    parent = module.rpartition(".")[0]
    return parent or None
