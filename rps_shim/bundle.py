"""``python -m rps_shim bundle main.py --out upload/``: the flat upload set for the Robotarium.

The Robotarium accepts files only, no folders (the Robotarium user guide, §1.3), so a
``main.py`` that does ``from stl_cbf.maze.trial import run_trial`` cannot be uploaded with the
``stl_cbf/`` folder. This command writes, into ``--out``:

* the main file, byte-identical;
* for each local package it imports (found by walking imports transitively from the main file,
  through the repository; ``stl_cbf`` comes from this repository when the main file's folder has
  none, e.g. a main file in /tmp), ONE generated top-level file ``<package>.py`` that carries the
  source of every module of the package and registers a meta-path finder, so the same import
  lines work (``import stl_cbf``, ``import stl_cbf.errors``,
  ``from stl_cbf.maze.trial import run_trial``, relative imports) and each module runs only when
  it is first imported (``import stl_cbf`` loads no more than the package's ``__init__`` does).
  Tracebacks name the original files (``stl_cbf/maze/trial.py [bundled in stl_cbf.py]``, also
  each module's ``__file__``) and show their lines (the file installs a ``sys.excepthook`` that
  prints with :mod:`traceback`, which asks the loader for source lines, if the hook is still the
  interpreter's default);
* local plain modules it imports (``helpers.py``), byte-identical; files passed with ``--include``;
* a hidden manifest ``.manifest.json`` (NOT uploaded; the preflight reads it): the files to
  upload with their sha256, the main file, the declared robot count and duration.

Never bundled: ``rps_shim`` (the local fallback; its imports in the main file must sit in a
``try: ... except ImportError:`` block, see README) and ``rps`` (the server supplies it).
Output is deterministic: the same inputs give the same bytes (sorted modules, no timestamps, no
absolute paths).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import importlib.util
import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

from rps_shim._deploy_imports import RelativeImportError, package_of, scan_imports
from rps_shim.server_packages import ALLOWED_EXTENSIONS

MANIFEST_NAME = ".manifest.json"
MANIFEST_FORMAT = "rps_shim-bundle/1"
BUNDLE_MARKER = "_RPS_SHIM_BUNDLE"  # module-level constant naming the bundled package
NEVER_BUNDLED = ("rps_shim", "rps")


class BundleError(ValueError):
    """The main file or its local imports cannot be turned into a flat upload set."""


@dataclass
class LocalPackage:
    """A local package found next to the main file: its modules by dotted name."""

    name: str
    # module name -> (is_package, path relative to the root, original source bytes)
    modules: dict[str, tuple[bool, str, bytes]] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)  # non-.py files and folders left out


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _collect_package(root: Path, name: str) -> LocalPackage:
    """Every module of the package folder ``root/name`` (subfolders need ``__init__.py``)."""
    pkg = LocalPackage(name)
    base = root / name

    def walk(folder: Path, dotted: str) -> None:
        for entry in sorted(folder.iterdir(), key=lambda p: p.name):
            rel = entry.relative_to(root).as_posix()
            if entry.is_dir():
                if entry.name == "__pycache__":
                    continue
                if (entry / "__init__.py").is_file():
                    walk(entry, f"{dotted}.{entry.name}")
                else:
                    pkg.skipped.append(rel + "/")
            elif entry.suffix == ".py":
                data = entry.read_bytes()
                if entry.name == "__init__.py":
                    pkg.modules[dotted] = (True, rel, data)
                else:
                    pkg.modules[f"{dotted}.{entry.stem}"] = (False, rel, data)
            elif entry.suffix not in (".pyc", ".pyo"):
                pkg.skipped.append(rel)

    walk(base, name)
    return pkg


#: the folder holding rps_shim/ and stl_cbf/
REPOSITORY_ROOT = Path(__file__).resolve().parent.parent
#: packages taken from REPOSITORY_ROOT when the main file's folder has none of that name
REPOSITORY_PACKAGES = ("stl_cbf",)


def _local_kind(root: Path, top: str) -> str | None:
    """Kind of a top-level import name as seen from ``root``: "package", "module" or None.

    None means the name is not local.
    """
    if (root / top / "__init__.py").is_file():
        return "package"
    if (root / f"{top}.py").is_file():
        return "module"
    if (root / top).is_dir() and any((root / top).glob("*.py")):
        raise BundleError(
            f"{top}/ is a folder without __init__.py (a namespace package); add an __init__.py "
            "so it can be bundled"
        )
    return None


def _decode(data: bytes) -> str:
    return importlib.util.decode_source(data)


def find_local_imports(
    script: Path, root: Path, warnings: list[str] | None = None
) -> tuple[dict[str, LocalPackage], list[str]]:
    """Walk imports transitively from ``script``: the local packages and plain modules it needs.

    Args:
        script: the main file.
        root: the folder local imports resolve from (the main file's).
        warnings: if given, notes are appended (an import of rps_shim inside a function, outside
            try/except ImportError: it must never run on the server).

    Returns:
        (packages by name, plain local module names), both sorted.

    Raises:
        BundleError: a module-level import of rps_shim outside try/except ImportError, a local
            ``rps``, a broken relative import.
    """
    packages: dict[str, LocalPackage] = {}
    modules: set[str] = set()
    todo: list[tuple[str, str, str | None]] = [(_decode(script.read_bytes()), script.name, None)]
    while todo:
        source, filename, package = todo.pop()
        try:
            refs = scan_imports(source, filename, package)
        except RelativeImportError as exc:
            raise BundleError(str(exc)) from None
        except SyntaxError as exc:
            raise BundleError(f"{filename}:{exc.lineno}: syntax error: {exc.msg}") from None
        for ref in refs:
            top = ref.top
            if top in NEVER_BUNDLED:
                if top == "rps_shim" and ref.kind == "deferred" and warnings is not None:
                    warnings.append(
                        f"{ref.where()} imports {ref.module} inside a function, outside a "
                        "try/except ImportError block: that code must never run on the server, "
                        "which has no rps_shim"
                    )
                if top == "rps_shim" and ref.kind == "eager":
                    raise BundleError(
                        f"{ref.where()} imports {ref.module} outside a try/except ImportError "
                        "block; the Robotarium server has no rps_shim. Guard it: "
                        "try: import rps ... except ImportError: (fall back to rps_shim)"
                    )
                if top == "rps" and _local_kind(root, "rps") is not None:
                    raise BundleError(
                        "a local rps package/module would shadow the server's rps; rename it"
                    )
                continue
            if top in packages or top in modules:
                continue
            kind = _local_kind(root, top)
            source_root = root
            if kind is None and top in REPOSITORY_PACKAGES:
                # a main file outside the repository (e.g. /tmp/x/myscen.py) still uploads this
                # repository's package: the server has no stl_cbf, and a bundle without it only
                # fails later, at verify or on the server
                source_root = REPOSITORY_ROOT
                kind = _local_kind(source_root, top)
            if kind == "package":
                pkg = _collect_package(source_root, top)
                packages[top] = pkg
                for mod, (is_pkg, rel, data) in pkg.modules.items():
                    todo.append((_decode(data), rel, package_of(mod, is_pkg)))
            elif kind == "module" and f"{top}.py" != script.name:
                modules.add(top)
                todo.append((_decode((root / f"{top}.py").read_bytes()), f"{top}.py", None))
    return dict(sorted(packages.items())), sorted(modules)


def _literal(text: str) -> str:
    """A Python literal for ``text``: a raw triple-quoted string when exact, else ``repr``."""
    if '"""' not in text and not text.endswith(("\\", '"')) and "\r" not in text:
        candidate = 'r"""' + text + '"""'
        try:
            if ast.literal_eval(candidate) == text:
                return candidate
        except (SyntaxError, ValueError):
            pass
    return repr(text)


_BOOTSTRAP = '''\
# Generated by `python -m rps_shim bundle` from the package {name}/ ({count} modules). DO NOT EDIT:
# change the package and bundle again. The Robotarium accepts no folders, so this one file carries
# every module of {name}: `import {name}`, `import {name}.x.y` and relative imports work as with the
# folder, each module runs only when it is first imported, and tracebacks name the original files.
# Module sources (sha256 of each original file in the bundle manifest) are in _MODULES at the end.
import sys as _sys

{marker} = {name!r}


def _install(package, modules, bundle_file):
    """Register the finder for `package` and its submodules; replace this module by the package."""
    import importlib.abc
    import importlib.machinery
    import importlib.util
    import linecache
    import os

    label = os.path.basename(bundle_file)

    class BundledModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
        """Finds and loads the modules of one bundled package from their embedded sources."""

        bundled_package = package

        def _filename(self, fullname):
            return "%s [bundled in %s]" % (modules[fullname][1], label)

        def find_spec(self, fullname, path=None, target=None):
            if fullname not in modules:
                return None
            spec = importlib.machinery.ModuleSpec(
                fullname, self, origin=self._filename(fullname), is_package=modules[fullname][0]
            )
            spec.has_location = True
            return spec

        def create_module(self, spec):
            return None

        def exec_module(self, module):
            fullname = module.__spec__.name
            filename = self._filename(fullname)
            code = compile(modules[fullname][2], filename, "exec", dont_inherit=True)
            linecache.lazycache(filename, module.__dict__)
            exec(code, module.__dict__)

        def get_source(self, fullname):
            if fullname not in modules:
                raise ImportError("%s is not bundled in %s" % (fullname, label), name=fullname)
            return modules[fullname][2]

        def is_package(self, fullname):
            return modules[fullname][0]

    if _sys.excepthook is _sys.__excepthook__:
        # The interpreter's own traceback printer reads source lines from files on disk only;
        # the traceback module's (same format) also asks the loader, so bundled lines show.
        import traceback

        def excepthook(kind, value, tb):
            traceback.print_exception(kind, value, tb)

        _sys.excepthook = excepthook
    _sys.meta_path[:] = [
        f for f in _sys.meta_path if getattr(f, "bundled_package", None) != package
    ]
    finder = BundledModules()
    _sys.meta_path.insert(0, finder)
    spec = finder.find_spec(package)
    module = importlib.util.module_from_spec(spec)
    _sys.modules[package] = module  # the import system returns this module, not this file
    spec.loader.exec_module(module)


# name: (is package, original path, source)
_MODULES = {{
{entries}}}

_install({name!r}, _MODULES, __file__)
'''


def generate_bundle_source(pkg: LocalPackage) -> str:
    """Source of the flat ``<package>.py`` carrying every module of ``pkg`` (deterministic)."""
    entries = []
    for mod in sorted(pkg.modules):
        is_pkg, rel, data = pkg.modules[mod]
        entries.append(f"    {mod!r}: ({is_pkg!r}, {rel!r}, {_literal(_decode(data))}),\n")
    return _BOOTSTRAP.format(
        name=pkg.name, count=len(pkg.modules), marker=BUNDLE_MARKER, entries="".join(entries)
    )


def read_bundle_modules(source: str) -> dict[str, tuple[bool, str, str]] | None:
    """The embedded modules of a generated bundle file, or None if ``source`` is not a bundle."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return None
    found_marker = False
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
            if isinstance(target, ast.Name) and target.id == BUNDLE_MARKER:
                found_marker = True
            if found_marker and isinstance(target, ast.Name) and target.id == "_MODULES":
                value = ast.literal_eval(node.value)
                return {k: (bool(v[0]), str(v[1]), str(v[2])) for k, v in value.items()}
    return None


def _int_constant(tree: ast.Module, node: ast.expr) -> int | None:
    """An int literal, or a module-level ``NAME = <int literal>`` that ``node`` names."""
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    if isinstance(node, ast.Name):
        for stmt in tree.body:
            targets = stmt.targets if isinstance(stmt, ast.Assign) else []
            if isinstance(stmt, ast.AnnAssign) and stmt.value is not None:
                targets = [stmt.target]
            value = getattr(stmt, "value", None)
            for target in targets:
                if (
                    isinstance(target, ast.Name)
                    and target.id == node.id
                    and isinstance(value, ast.Constant)
                    and type(value.value) is int
                ):
                    return value.value
    return None


def infer_robot_count(source: str) -> int | None:
    """``number_of_robots=`` of the script's ``Robotarium(...)`` call, when static; else None."""
    tree = ast.parse(source)
    counts = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name == "Robotarium":
                for kw in node.keywords:
                    if kw.arg == "number_of_robots":
                        counts.add(_int_constant(tree, kw.value))
    return counts.pop() if len(counts) == 1 else None


def _prepare_out(out: Path, will_write: set[str]) -> None:
    """Create ``out`` or clear a previous bundle there; refuse to touch unknown files."""
    if not out.exists():
        out.mkdir(parents=True)
        return
    if not out.is_dir():
        raise BundleError(f"--out {out} exists and is not a folder")
    entries = {p.name for p in out.iterdir()}
    if not entries:
        return
    previous: set[str] = set()
    if MANIFEST_NAME in entries:
        try:
            manifest = json.loads((out / MANIFEST_NAME).read_text(encoding="utf-8"))
            previous = {f["name"] for f in manifest.get("upload", [])} | {MANIFEST_NAME}
        except (ValueError, KeyError, TypeError):
            previous = {MANIFEST_NAME}
    unknown = sorted(entries - previous - will_write - {"__pycache__"})
    if unknown:
        raise BundleError(
            f"--out {out} holds files this bundle did not write: {', '.join(unknown)}; remove "
            "them, pass data files with --include, or choose an empty --out folder"
        )
    for name in sorted(entries & (previous | {"__pycache__"})):
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


MAX_ROBOTS = 20  # the testbed runs "as few as one robot or as many as 20 robots"


class BundleUsageError(BundleError):
    """A bad command-line argument of ``bundle`` (exit status 2)."""


def max_duration() -> float:
    """The Robotarium's experiment length limit [s] (one constant, with its source, in
    stl_cbf.maze.parameters)."""
    from stl_cbf.maze.parameters import MAX_DURATION

    return MAX_DURATION


def check_arguments(
    robots: int | None, duration: float | None, include: tuple[Path, ...] = ()
) -> None:
    """Check the form values and extra files before anything is read or written.

    Raises:
        BundleUsageError: naming the argument, its value and the allowed range.
    """
    if robots is not None and (
        isinstance(robots, bool) or not isinstance(robots, int) or not 1 <= robots <= MAX_ROBOTS
    ):
        raise BundleUsageError(
            f"--robots {robots!r}: the Robotarium runs 1 to {MAX_ROBOTS} robots; pass an integer "
            f"in [1, {MAX_ROBOTS}]"
        )
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, int | float):
            raise BundleUsageError(f"--duration {duration!r}: must be a number of seconds")
        limit = max_duration()
        if not (0 < duration <= limit):  # also refuses NaN
            raise BundleUsageError(
                f"--duration {duration!r}: must be a number of seconds in (0, {limit:g}] "
                "(a Robotarium experiment may take up to 15 minutes)"
            )
    for extra in include:
        if not Path(extra).is_file():
            why = "is a folder" if Path(extra).is_dir() else "does not exist"
            raise BundleUsageError(
                f"--include {extra}: {why}; pass an existing data file (e.g. a .npy)"
            )


def build_bundle(
    script: Path,
    out: Path,
    *,
    robots: int | None = None,
    duration: float | None = None,
    include: tuple[Path, ...] = (),
) -> dict:
    """Write the upload set of ``script`` into ``out``; returns the manifest (also written).

    Args:
        script: the main file (e.g. ``main.py``); local imports are looked up next to it.
        out: the upload folder (created; a previous bundle there is replaced).
        robots: robot count to declare in the form; default: ``number_of_robots=`` of the
            script's ``Robotarium(...)`` call when it is a literal (or a module constant).
        duration: the duration [s] to declare in the form (None: not recorded; pass it to verify).
        include: extra data files to upload (allowed types only, e.g. ``.npy``).

    Raises:
        BundleError: with the problem and the fix (BundleUsageError: a bad argument).
    """
    check_arguments(robots, duration, tuple(include))
    script = Path(script)
    if not script.is_file():
        raise BundleUsageError(f"main file {script}: no such file; pass the script to upload")
    if script.suffix != ".py":
        raise BundleUsageError(f"main file {script} is not a .py file; pass the Python script")
    root = script.resolve().parent
    script_bytes = script.read_bytes()
    notes: list[str] = []
    packages, plain = find_local_imports(script, root, notes)
    files: dict[str, tuple[bytes, str]] = {script.name: (script_bytes, script.name)}
    module_hashes: dict[str, dict[str, str]] = {}
    skipped: list[str] = []
    for name, pkg in packages.items():
        files[f"{name}.py"] = (generate_bundle_source(pkg).encode("utf-8"), f"{name}/")
        module_hashes[f"{name}.py"] = {
            m: _sha256(d) for m, (_, _, d) in sorted(pkg.modules.items())
        }
        skipped += pkg.skipped
    for name in plain:
        files[f"{name}.py"] = ((root / f"{name}.py").read_bytes(), f"{name}.py")
    for extra in include:
        extra = Path(extra)
        if extra.suffix.lower() not in ALLOWED_EXTENSIONS:
            raise BundleError(
                f"--include {extra}: the Robotarium does not accept {extra.suffix or 'no'} files "
                f"(allowed: {' '.join(ALLOWED_EXTENSIONS)}); rename or convert it"
            )
        if extra.name in files:
            raise BundleError(f"--include {extra}: {extra.name} is already in the upload set")
        files[extra.name] = (extra.read_bytes(), extra.name)
    if robots is None:
        robots = infer_robot_count(_decode(script_bytes))
    _prepare_out(out, set(files))
    upload = []
    for name in sorted(files):
        data, source = files[name]
        (out / name).write_bytes(data)
        entry = {"name": name, "sha256": _sha256(data), "bytes": len(data), "source": source}
        if name in module_hashes:
            entry["modules"] = module_hashes[name]
        upload.append(entry)
    manifest = {
        "format": MANIFEST_FORMAT,
        "main": script.name,
        "upload": upload,
        "number_of_robots": robots,
        "declared_duration": None if duration is None else float(duration),
        "not_bundled": sorted(set(NEVER_BUNDLED)),
        "skipped": sorted(skipped),
        "warnings": notes,
        "note": f"{MANIFEST_NAME} is for the preflight; upload only the files under 'upload'",
    }
    text = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    (out / MANIFEST_NAME).write_text(text, encoding="utf-8")
    return manifest


def read_manifest(folder: Path) -> dict | None:
    """The manifest of a bundle folder, or None if there is none."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rps_shim bundle",
        description="Write the flat upload set (no folders) of a Robotarium main file.",
    )
    p.add_argument("script", type=Path, help="the main file, e.g. main.py")
    p.add_argument("--out", type=Path, default=Path("upload"), help="upload folder (upload/)")
    p.add_argument("--robots", type=int, default=None, help="robot count for the form")
    p.add_argument("--duration", type=float, default=None, help="duration [s] for the form")
    p.add_argument(
        "--include", type=Path, action="append", default=[], help="extra data file to upload"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m rps_shim bundle``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        manifest = build_bundle(
            args.script,
            args.out,
            robots=args.robots,
            duration=args.duration,
            include=tuple(args.include),
        )
    except BundleError as exc:
        print(f"bundle: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, BundleUsageError) else 1
    names = [f["name"] for f in manifest["upload"]]
    print(f"bundle: wrote {len(names)} file(s) to {args.out}/: {', '.join(names)}")
    print(f"  main file: {manifest['main']}")
    robots = manifest["number_of_robots"]
    duration = manifest["declared_duration"]
    print(f"  number of robots: {robots if robots is not None else '(unknown: pass --robots)'}")
    print(f"  duration [s]: {duration if duration is not None else '(not set: pass --duration)'}")
    for item in manifest["warnings"]:
        print(f"  warning: {item}")
    for item in manifest["skipped"]:
        print(f"  note: {item} is not a Python module and was not bundled")
    print(f"  upload those files, not {MANIFEST_NAME}; check: python -m rps_shim verify {args.out}")
    return 0
