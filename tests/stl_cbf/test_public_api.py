"""The scenarios use stl_cbf's public API only (issue 13: "only the public API").

Every module of ``stl_cbf/maze`` (with ``main.py``) and of ``stl_cbf/patrol`` (with
``patrol.py``) is parsed with ``ast``. Each name it imports from the library (``from stl_cbf...
import name``, relative imports resolved, ``import stl_cbf.x`` and attribute chains
``stl_cbf.x.y`` included) must be public and documented:

1. no leading underscore in the name or in its module's path;
2. in its module's ``__all__``, or in ``stl_cbf.__all__`` and the same object there;
3. written in backticks in the README or a page of docs/: the name alone, with arguments
   (``name(...)``) or at the end of a dotted path (``stl_cbf.x.name``).

A scenario may import its own package freely (the maze its ``stl_cbf.maze.*``), never the other
scenario's. Scenario code reads no private attribute of another object (``obj._x``,
``getattr(obj, "_x")`` and the other attribute functions, ``operator.attrgetter("_x")``, or
through the instance dict: ``vars(obj)["_x"]``, ``obj.__dict__["_x"]``, their ``.get("_x")``),
except of ``self``/``cls``: what rps has no public accessor for is read by ``stl_cbf.robotarium``
only. The checker is tested on sources that break each rule.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

import stl_cbf

ROOT = Path(__file__).resolve().parents[2]
#: scenario -> its package and its files (the package's modules and the uploadable script)
SCENARIOS = {
    "maze": ("stl_cbf.maze", [*sorted((ROOT / "stl_cbf/maze").glob("*.py")), ROOT / "main.py"]),
    "patrol": (
        "stl_cbf.patrol",
        [
            *sorted((ROOT / "stl_cbf/patrol").glob("*.py")),
            ROOT / "patrol.py",
            ROOT / "experiments/patrol_campaign.py",  # counted by benchmarks/scenario_lines.py
        ],
    ),
}
SCENARIO_PACKAGES = tuple(package for package, _ in SCENARIOS.values())


def documentation_text() -> str:
    """README.md and every page of docs/, concatenated."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    return "\n".join(page.read_text(encoding="utf-8") for page in pages)


@dataclass(frozen=True)
class Use:
    """One library name a scenario file uses: ``module.name`` at ``line``."""

    path: str
    line: int
    module: str
    name: str | None  # None: the module itself (``import stl_cbf.x``)


def _module_of(path: Path, package: str) -> str:
    """Dotted name of a scenario module (``main.py``/``patrol.py``: top-level scripts)."""
    if path.parent.name == package.rsplit(".", 1)[-1]:
        return f"{package}.{path.stem}"
    return path.stem


def _resolve(node: ast.ImportFrom, module: str) -> str:
    """The absolute module of a (possibly relative) ``from ... import``."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")[: -node.level]
    return ".".join(parts + ([node.module] if node.module else []))


def _attribute_chain(node: ast.AST, aliases: dict[str, str]) -> list[str] | None:
    """``['stl_cbf', 'x', 'y']`` for ``stl_cbf.x.y`` (or ``a.y`` with ``a`` bound to stl_cbf.x)."""
    names = []
    while isinstance(node, ast.Attribute):
        names.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name) and node.id in aliases:
        return [*aliases[node.id].split("."), *reversed(names)]
    return None


def _module_aliases(tree: ast.AST, module: str) -> dict[str, str]:
    """Local names bound to a library module: ``import stl_cbf.tube as tb``, ``from stl_cbf
    import tube`` (a submodule), ``import stl_cbf``."""
    aliases = {"stl_cbf": "stl_cbf"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "stl_cbf" or a.name.startswith("stl_cbf."):
                    aliases[a.asname or "stl_cbf"] = a.name if a.asname else "stl_cbf"
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(node, module)
            if target == "stl_cbf" or target.startswith("stl_cbf."):
                for a in node.names:
                    try:
                        found = importlib.util.find_spec(f"{target}.{a.name}")
                    except (ImportError, ValueError):
                        found = None
                    if found is not None:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
    return aliases


#: calls that read an attribute named by a string: getattr(obj, "_x"), object.__getattribute__
ATTRIBUTE_READERS = ("getattr", "hasattr", "setattr", "delattr")
DUNDER_READERS = ("__getattribute__", "__getattr__", "__setattr__", "__delattr__")


#: methods of a mapping that read (or write) the key given first: vars(obj).get("_x")
KEY_READERS = ("get", "pop", "setdefault", "__getitem__", "__setitem__", "__delitem__")


def _private_key(node: ast.AST) -> str | None:
    """``"_x"`` if ``node`` is the constant string of a private name (``_x``, not ``__x__``)."""
    if (
        isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value.startswith("_")
        and not node.value.startswith("__")
    ):
        return node.value
    return None


def _is_self(node: ast.AST) -> bool:
    return isinstance(node, ast.Name) and node.id in ("self", "cls")


def _instance_dict(node: ast.AST) -> bool:
    """``vars(obj)`` or ``obj.__dict__`` of an object other than ``self``/``cls``."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "vars":
        return len(node.args) == 1 and not _is_self(node.args[0])
    return isinstance(node, ast.Attribute) and node.attr == "__dict__" and not _is_self(node.value)


def _private_dict_read(node: ast.AST) -> str | None:
    """The private key of ``vars(obj)["_x"]``, ``obj.__dict__["_x"]`` or ``vars(obj).get("_x")``."""
    if isinstance(node, ast.Subscript) and _instance_dict(node.value):
        return _private_key(node.slice)
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in KEY_READERS
        and _instance_dict(node.func.value)
        and node.args
    ):
        return _private_key(node.args[0])
    return None


def _called(node: ast.Call) -> str | None:
    """The called function's last name (``f`` of ``f(...)`` or ``x.f(...)``)."""
    if isinstance(node.func, ast.Name):
        return node.func.id
    if isinstance(node.func, ast.Attribute):
        return node.func.attr
    return None


def library_uses(source: str, path: str, module: str) -> tuple[list[Use], list[str]]:
    """The library names ``source`` uses, and its private-attribute reads (as messages)."""
    tree = ast.parse(source)
    aliases = _module_aliases(tree, module)
    uses: list[Use] = []
    private: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(node, module)
            if target == "stl_cbf" or target.startswith("stl_cbf."):
                uses += [Use(path, node.lineno, target, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("stl_cbf."):
                    uses.append(Use(path, node.lineno, alias.name, None))
        elif isinstance(node, ast.Attribute):
            chain = _attribute_chain(node, aliases)
            if chain is not None and len(chain) >= 2 and not isinstance(node.ctx, ast.Store):
                uses.append(Use(path, node.lineno, ".".join(chain[:-1]), chain[-1]))
            owner = node.value
            if (
                node.attr.startswith("_")
                and not node.attr.startswith("__")
                and not (isinstance(owner, ast.Name) and owner.id in ("self", "cls"))
            ):
                private.append(f"{path}:{node.lineno}: reads private attribute .{node.attr}")
        elif (
            isinstance(node, ast.Call)
            and _called(node) in ("import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and node.args[0].value.split(".")[0] == "stl_cbf"
        ):  # importlib.import_module("stl_cbf.x"): the module x, as ``import stl_cbf.x``
            uses.append(Use(path, node.lineno, node.args[0].value, None))
        elif (
            isinstance(node, ast.Call)
            and (
                (isinstance(node.func, ast.Name) and node.func.id in ATTRIBUTE_READERS)
                or (isinstance(node.func, ast.Attribute) and node.func.attr in DUNDER_READERS)
            )
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
            and node.args[1].value.startswith("_")
            and not node.args[1].value.startswith("__")
        ):
            private.append(
                f"{path}:{node.lineno}: {_called(node)}(..., {node.args[1].value!r}) reads a "
                "private attribute"
            )
        elif (
            isinstance(node, ast.Call)
            and _called(node) == "attrgetter"
            and any(
                isinstance(a, ast.Constant)
                and isinstance(a.value, str)
                and any(_private_key(ast.Constant(part)) for part in a.value.split("."))
                for a in node.args
            )
        ):
            private.append(f"{path}:{node.lineno}: attrgetter of a private attribute")
        key = _private_dict_read(node)
        if key is not None:
            private.append(
                f"{path}:{node.lineno}: reads private attribute {key!r} through the instance dict"
            )
    return uses, private


def violations(use: Use, own_package: str, docs: str) -> list[str]:
    """Why ``use`` is not a public, documented library name (empty: it is)."""
    where = f"{use.path}:{use.line}: {use.module}" + (f".{use.name}" if use.name else "")
    module = use.module
    if module == own_package or module.startswith(own_package + "."):
        return []  # the scenario's own code
    if any(module == p or module.startswith(p + ".") for p in SCENARIO_PACKAGES):
        return [f"{where}: another scenario's code; use the library, not {module}"]
    if use.name is not None and module in SCENARIO_PACKAGES:
        return []
    out = []
    parts = module.split(".") + ([use.name] if use.name else [])
    if any(part.startswith("_") for part in parts):
        out.append(f"{where}: private (leading underscore)")
        return out
    try:
        mod = importlib.import_module(module)
    except ImportError:
        chain = module.split(".")
        if len(chain) > 2:  # stl_cbf.x.y: the attribute y of module stl_cbf.x
            return violations(
                Use(use.path, use.line, ".".join(chain[:-1]), chain[-1]), own_package, docs
            )
        return [f"{where}: no such module"]
    if use.name is None:
        return []  # ``import stl_cbf.x``: its names are checked where they are used
    if hasattr(mod, "__path__") and importlib.util.find_spec(f"{module}.{use.name}"):
        return []  # a submodule (``from stl_cbf import tracking``)
    exported = use.name in getattr(mod, "__all__", ()) or (
        use.name in stl_cbf.__all__
        and getattr(stl_cbf, use.name) is getattr(mod, use.name, object())
    )
    if not exported:
        out.append(f"{where}: not in {module}.__all__ nor stl_cbf.__all__ (not public)")
    documented = re.search(r"`(?:[\w.]*\.)?" + re.escape(use.name) + r"\b[^`]*`", docs)
    if not documented:
        out.append(f"{where}: not documented in README.md or docs/*.md")
    return out


def audit(files: list[Path], package: str, docs: str) -> list[str]:
    """Every violation in ``files`` of scenario ``package`` (empty: the scenario is clean)."""
    found = []
    for path in files:
        rel = str(path.relative_to(ROOT))
        uses, private = library_uses(
            path.read_text(encoding="utf-8"), rel, _module_of(path, package)
        )
        found += private
        for use in uses:
            found += violations(use, package, docs)
    return found


@pytest.fixture(scope="module")
def docs() -> str:
    return documentation_text()


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_scenarios_use_only_public_documented_library_names(scenario, docs):
    package, files = SCENARIOS[scenario]
    assert len(files) > 5  # the glob found the package
    assert audit(files, package, docs) == []


def _check(source: str, docs: str, package: str = "stl_cbf.patrol") -> list[str]:
    uses, private = library_uses(source, "x.py", f"{package}.x")
    return private + [v for use in uses for v in violations(use, package, docs)]


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from stl_cbf.held_step import _finite_number", "private (leading underscore)"),
        ("from stl_cbf._checks import is_real", "private (leading underscore)"),
        ("from .._checks import real_vector", "stl_cbf._checks.real_vector: private"),
        ("from stl_cbf.trackability import TURN_RATE_GRID", "not in stl_cbf.trackability"),
        ("from stl_cbf.maze.grid import CELL_SIZE", "another scenario's code"),
        ("import stl_cbf.maze.robot", "another scenario's code"),
        ("import stl_cbf\nx = stl_cbf.held_step._vector", "private (leading underscore)"),
        ("import stl_cbf.tube\nx = stl_cbf.tube.np", "not in stl_cbf.tube.__all__"),
        ("x = r._errors", "reads private attribute ._errors"),
        ("x = getattr(r, '_iteration', -1)", "getattr(..., '_iteration') reads a private"),
        ("from stl_cbf import NoSuchName", "not in stl_cbf.__all__"),
        ("from stl_cbf import tube\nx = tube.np", "stl_cbf.tube.np: not in stl_cbf.tube.__all__"),
        ("import stl_cbf.tube as tb\nx = tb.np", "stl_cbf.tube.np: not in stl_cbf.tube.__all__"),
        ("import stl_cbf as s\nx = s.held_step._vector", "private (leading underscore)"),
        (
            "import importlib\nm = importlib.import_module('stl_cbf._checks')",
            "stl_cbf._checks: private (leading underscore)",
        ),
        ("m = __import__('stl_cbf.maze.grid')", "another scenario's code"),
        ("x = object.__getattribute__(r, '_errors')", "__getattribute__(..., '_errors') reads"),
        ("x = setattr(r, '_errors', 1)", "setattr(..., '_errors') reads a private"),
        ("x = getattr(r, '_x')", "getattr(..., '_x') reads a private"),
        ("x = vars(r)['_x']", "'_x' through the instance dict"),
        ("x = r.__dict__['_x']", "'_x' through the instance dict"),
        ("x = a.b.__dict__['_x']", "'_x' through the instance dict"),
        ("x = vars(r).get('_x', 0)", "'_x' through the instance dict"),
        ("x = r.__dict__.get('_x')", "'_x' through the instance dict"),
        ("vars(r)['_x'] = 1", "'_x' through the instance dict"),
        ("del r.__dict__['_x']", "'_x' through the instance dict"),
        ("import operator\nf = operator.attrgetter('a._x')", "attrgetter of a private"),
    ],
)
def test_the_checker_catches_each_kind_of_reach(source, expected, docs):
    found = _check(source, docs)
    assert any(expected in message for message in found), found


def test_the_checker_needs_the_name_documented():
    source = "from stl_cbf import LyapunovTracker"
    assert _check(source, "`LyapunovTracker(gain)`: the law") == []
    assert _check(source, "`stl_cbf.LyapunovTracker`") == []
    assert _check(source, "LyapunovTracker, not in backticks") == [
        "x.py:1: stl_cbf.LyapunovTracker: not documented in README.md or docs/*.md"
    ]
    assert _check(source, "`LyapunovTrackers`") != []


def test_the_checker_accepts_own_package_self_and_public_names(docs):
    source = (
        "from stl_cbf.patrol.planner import _anything\n"  # the scenario's own code
        "from stl_cbf.tube import ExpertTube\n"  # in stl_cbf.tube.__all__
        "from stl_cbf.errors import ScenarioError\n"  # in stl_cbf.__all__, the same object
        "from stl_cbf import SafetyFilter\n"
        "y = self._x + cls._y\n"
        "z = vars(self)['_x'], self.__dict__['_y'], vars(r)['x'], r.__dict__.get('z')\n"
        "k = vars(r)[key], vars(r)['__module__'], d['_x'], vars()['_x']\n"
    )
    assert _check(source, docs) == []
