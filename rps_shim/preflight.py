"""``python -m rps_shim verify upload/ --robots 5 --duration 60``: check an upload like the server.

Exits non-zero on anything that would get the submission rejected or make it crash there
(the Robotarium user guide's submission rules, the server's ``libraries.txt`` in the rps
repository github.com/robotarium/robotarium_python_simulator, rps 2.1.0's ``debug()``), each
with a message that names the problem:

1. **files**: only the accepted file types (``.m .jpg .jpeg .png .gif .tiff .bmp .py .mat .npy
   .mexa64``), no folders, the main file present; if the folder holds a bundle manifest
   (``.manifest.json``, written by ``rps_shim bundle``, never uploaded), the files match it.
2. **imports**: every import of the main file, of the other uploaded ``.py`` files and of every
   module inside a bundle (``stl_cbf.py``) resolves from the server's packages
   (:mod:`rps_shim.server_packages`), the Python 3.10 standard library, ``rps`` or the upload
   itself. Imports in ``try/except ImportError`` are optional; imports that only run inside a
   function (or in a bundled module that nothing imports at start) are warnings.
3. **python 3.10**: vermin (``-t=3.10-``) on all of that code.
4. **run**: the main file in a fresh ``python -I`` subprocess from a temporary copy of the upload
   alone, ``rps`` resolving to the shim (initialization phase on, headless), cvxpy and clarabel
   unimportable (see :mod:`rps_shim._deploy_boot`). Checked: the exit code; the ``debug()``
   verdict (parsed from the text it prints); ``number_of_robots`` vs the declared count; the
   simulated duration (iterations x 0.033 s, as ``debug()`` prints it) against 1.5 x the declared
   duration; the compute time per iteration (time between the end of one ``step()`` and the start
   of the next, i.e. without the shim's own step cost; max and p99) against the 33 ms budget
   (a warning unless ``--strict-timing``: a slow loop stretches the experiment on hardware, it is
   not a rejection reason).
5. **rps** (``--rps PATH``): the same run again against the unmodified rps 2.1.0 checkout at
   ``PATH`` (``PATH/rps/robotarium.py``; put on the child's ``sys.path``, so ``import rps`` is the
   real simulator with its cvxopt barrier certificates and per-step sensor noise), in the same
   interpreter (the server-version venv in CI), headless and not real time. Its findings are
   the checks above under ``rps:<check>`` (exit code, ``debug()`` verdict, robots, duration,
   compute per iteration: max, p99, median and the fraction of iterations over 33 ms), plus
   ``verdicts``: both ``debug()`` verdicts side by side (a warning if they differ: the shim is
   then not faithful for this upload). The shim run stays the first and seeded one; rps draws
   from the process-global ``random``/``np.random``, which the child seeds with the same seed.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from rps_shim._deploy_imports import ImportRef, RelativeImportError, package_of, scan_imports
from rps_shim.bundle import MANIFEST_NAME, max_duration, read_bundle_modules, read_manifest
from rps_shim.runner import split_script_args
from rps_shim.server_packages import (
    ALLOWED_EXTENSIONS,
    DURATION_FACTOR,
    MAX_ROBOTS_HARDWARE,
    MISSING_HINTS,
    RPS_MODULES,
    SERVER_PACKAGES,
    SERVER_PYTHON,
    SERVER_SUPPLIED,
    TIME_STEP,
    added_after_3_10,
    server_import_names,
    stdlib_modules,
)

BUDGET_MS = TIME_STEP * 1000.0  # one Robotarium iteration [ms]
BLOCK_ALWAYS = ("cvxpy", "clarabel")
RETURNED_TYPES = (".npy", ".txt", ".mat")  # outputs seen returned (robotarium.md §8, Results)
_PY = f"{SERVER_PYTHON[0]}.{SERVER_PYTHON[1]}"


@dataclass(frozen=True)
class Finding:
    """One result line: ``level`` is "error" (would be rejected / crash), "warning" or "ok"."""

    level: str
    check: str
    message: str


@dataclass
class Report:
    """Everything ``verify`` found; ``ok`` is False iff there is an error."""

    findings: list[Finding] = field(default_factory=list)
    run: dict | None = None  # the child's raw report (robots, steps, debug texts, ...)
    rps_run: dict | None = None  # the same for the run on rps (verify --rps)
    stats: dict = field(default_factory=dict)  # measured numbers (duration, timing)

    def add(self, level: str, check: str, message: str) -> None:
        finding = Finding(level, check, message)
        if finding not in self.findings:
            self.findings.append(finding)

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "error"]

    @property
    def ok(self) -> bool:
        return not self.errors

    def as_dict(self) -> dict:
        """``{"ok", "findings": [{level, check, message}], "stats"}`` (JSON-ready)."""
        return {
            "ok": self.ok,
            "findings": [vars(f) for f in self.findings],
            "stats": self.stats,
        }

    def text(self) -> str:
        """Human-readable report, one line per finding, errors last."""
        order = {"ok": 0, "warning": 1, "error": 2}
        lines = []
        for f in sorted(self.findings, key=lambda f: order[f.level]):
            tag = {"ok": "ok     ", "warning": "WARNING", "error": "ERROR  "}[f.level]
            lines.append(f"  {tag} [{f.check}] {f.message}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# 1. files
# ----------------------------------------------------------------------------------------------


def check_files(folder: Path, main: str, report: Report) -> list[Path]:
    """The uploadable files of ``folder`` (sorted); adds file-type/folder/manifest findings."""
    files: list[Path] = []
    for entry in sorted(folder.iterdir(), key=lambda p: p.name):
        if entry.name == MANIFEST_NAME:
            continue
        if entry.is_dir():
            report.add(
                "error",
                "files",
                f"{entry.name}/ is a folder: the Robotarium accepts files only (no folders); "
                "bundle the package into one file with python -m rps_shim bundle main.py "
                "--out upload/ (or delete the folder)",
            )
            continue
        if entry.suffix.lower() not in ALLOWED_EXTENSIONS:
            report.add(
                "error",
                "files",
                f"{entry.name}: the Robotarium does not accept {entry.suffix or 'extension-less'} "
                f"files (allowed: {' '.join(ALLOWED_EXTENSIONS)}); rename/convert it or leave it "
                "out",
            )
            continue
        if entry.suffix != entry.suffix.lower():
            report.add("warning", "files", f"{entry.name}: upper-case extension; use lower case")
        files.append(entry)
    names = [f.name for f in files]
    if main not in names:
        report.add("error", "files", f"the main file {main} is not in {folder}/")
    elif not main.endswith(".py"):
        report.add("error", "files", f"the main file {main} is not a .py file")
    stdlib = stdlib_modules()
    server = server_import_names()
    for f in files:
        if f.suffix == ".py" and f.name != main and (f.stem in stdlib or f.stem in server):
            what = "the standard library module" if f.stem in stdlib else "the server package"
            report.add(
                "warning", "files", f"{f.name} shadows {what} {f.stem} on the server; rename it"
            )
        if f.suffix == ".py" and f.stem in SERVER_SUPPLIED:
            report.add(
                "error",
                "files",
                f"{f.name} would replace the server's own rps; do not upload Robotarium files",
            )
    manifest = read_manifest(folder)
    if manifest is not None:
        listed = {e["name"]: e for e in manifest.get("upload", [])}
        for name, entry in sorted(listed.items()):
            path = folder / name
            if not path.is_file():
                report.add("error", "files", f"{name} is in the bundle manifest but missing")
            elif hashlib.sha256(path.read_bytes()).hexdigest() != entry["sha256"]:
                report.add(
                    "error",
                    "files",
                    f"{name} differs from the bundle manifest (changed after bundling); "
                    "bundle again: python -m rps_shim bundle",
                )
        for name in names:
            if name not in listed:
                report.add("warning", "files", f"{name} is not in the bundle manifest")
    if files and not any(f.level == "error" and f.check == "files" for f in report.findings):
        note = f" ({MANIFEST_NAME}: bundle manifest, not uploaded)" if manifest else ""
        report.add("ok", "files", f"{len(files)} file(s): {', '.join(names)}{note}")
    return files


# ----------------------------------------------------------------------------------------------
# 2. imports
# ----------------------------------------------------------------------------------------------


@dataclass
class _Code:
    """One unit of uploaded Python code: a file, or one module inside a bundle file."""

    module: str  # dotted module name ("__main__" for the main file)
    filename: str  # shown in messages
    source: str
    package: str | None
    bundle: str | None = None  # name of the bundle file that carries it


def collect_code(folder: Path, files: list[Path], main: str) -> tuple[list[_Code], dict]:
    """All uploaded Python code, and the upload's module table.

    Returns:
        (code units, table) where table maps each importable top-level name of the upload to
        ``("module", None)`` or ``("bundle", {module: is_package})``.
    """
    units: list[_Code] = []
    table: dict[str, tuple[str, dict | None]] = {}
    for path in files:
        if path.suffix != ".py":
            continue
        source = path.read_bytes().decode("utf-8", errors="replace")
        bundled = read_bundle_modules(source)
        if path.name == main:
            units.append(_Code("__main__", path.name, source, None))
            continue
        if bundled is None:
            table[path.stem] = ("module", None)
            units.append(_Code(path.stem, path.name, source, None))
            continue
        table[path.stem] = ("bundle", {m: v[0] for m, v in bundled.items()})
        for mod, (is_pkg, rel, src) in sorted(bundled.items()):
            units.append(_Code(mod, rel, src, package_of(mod, is_pkg), bundle=path.name))
    return units, table


def _upload_has(table: dict, module: str) -> bool:
    top = module.split(".")[0]
    kind, modules = table[top]
    if kind == "module":
        return module == top
    return module in modules


def _resolve(ref: ImportRef, table: dict, stdlib, server) -> tuple[bool, str]:
    """(found, why-not message) for one import."""
    top = ref.top
    if top in table:
        if _upload_has(table, ref.module):
            return True, ""
        kind, modules = table[top]
        parent = ref.module.rpartition(".")[0]
        siblings = sorted(m.rpartition(".")[2] for m in modules if m.rpartition(".")[0] == parent)
        if kind == "module":
            return False, (
                f"{ref.where()} imports {ref.module}, but {top}.py in the upload is a plain "
                "module, not a package (folders cannot be uploaded): bundle the package with "
                "python -m rps_shim bundle"
            )
        return False, (
            f"{ref.where()} imports {ref.module}, which {top}.py does not contain ({len(modules)} "
            f"modules bundled; {parent or top} has: {', '.join(siblings) or 'none'}); if the "
            "module exists now, bundle again"
        )
    if added_after_3_10(top):
        hint = " (use tomli: tomli 2.4.0 is on the server)" if top == "tomllib" else ""
        return False, (
            f"{ref.where()} imports {top}, which Python {_PY}'s standard library does not have "
            f"(the server runs Python {_PY}){hint}"
        )
    if top in stdlib or top in server:
        return True, ""
    if top == "rps":
        if ref.module in RPS_MODULES:
            return True, ""
        return False, (
            f"{ref.where()} imports {ref.module}, which rps 2.1.0 does not have (modules: "
            f"{', '.join(RPS_MODULES)})"
        )
    hint = MISSING_HINTS.get(top)
    uploaded = ", ".join(sorted(t + ".py" for t in table)) or "none"
    return False, (
        f"{ref.where()} imports {ref.module}, which the Robotarium server does not have (not "
        f"among its {len(SERVER_PACKAGES)} packages, Python {_PY}'s standard library or the "
        f"upload's modules: {uploaded}"
        + (f"; {hint}" if hint else "")
        + "; `python -m rps_shim verify --server-packages` lists the packages)"
    )


def _executed_at_start(units: list[_Code], refs: dict[str, list[ImportRef]], table) -> set[str]:
    """Upload modules that run when the main file starts (eager imports, transitively)."""
    by_module = {u.module: u for u in units}
    done: set[str] = set()
    todo = ["__main__"]
    while todo:
        mod = todo.pop()
        if mod in done or mod not in by_module:
            continue
        done.add(mod)
        for ref in refs.get(mod, []):
            if ref.kind != "eager" or ref.top not in table:
                continue
            parts = ref.module.split(".")
            targets = [".".join(parts[: i + 1]) for i in range(len(parts))]
            targets += [f"{ref.module}.{n}" for n in ref.names]
            todo += [t for t in targets if t in by_module]
    return done


def _uses_file(source: str) -> bool:
    return any(
        isinstance(node, ast.Name) and node.id == "__file__" for node in ast.walk(ast.parse(source))
    )


def check_imports(units: list[_Code], table: dict, folders: set[str], report: Report) -> None:
    """Adds one finding per unresolvable import (see the module docstring for the levels)."""
    stdlib, server = stdlib_modules(), server_import_names()
    refs: dict[str, list[ImportRef]] = {}
    for unit in units:
        try:
            refs[unit.module] = scan_imports(
                unit.source, unit.filename, unit.package, python=SERVER_PYTHON
            )
        except SyntaxError as exc:
            report.add(
                "error",
                "imports",
                f"{unit.filename}:{exc.lineno}: syntax error under Python "
                f"{sys.version_info[0]}.{sys.version_info[1]}: {exc.msg}",
            )
        except RelativeImportError as exc:
            report.add("error", "imports", str(exc))
    at_start = _executed_at_start(units, refs, table)
    for unit in units:
        if unit.bundle is not None and unit.module in refs and _uses_file(unit.source):
            report.add(
                "warning",
                "imports",
                f"{unit.filename} uses __file__: bundled in {unit.bundle} it is "
                f"'{unit.filename} [bundled in {unit.bundle}]', not a path on the server, and "
                "files next to it are not uploaded (pass data files with bundle --include)",
            )
    count = 0
    for unit in units:
        for ref in refs.get(unit.module, []):
            count += 1
            found, why = _resolve(ref, table, stdlib, server)
            if found or ref.kind in ("typing", "version"):  # never run on the server
                continue
            if ref.top in folders and ref.top not in table:
                why = (
                    f"{ref.where()} imports {ref.module} from the folder {ref.top}/, which cannot "
                    "be uploaded (no folders): bundle it into one file with python -m rps_shim "
                    "bundle main.py --out upload/"
                )
            if ref.kind == "optional":
                continue  # the script handles ImportError itself (e.g. the rps_shim fallback)
            if ref.kind == "eager" and unit.module in at_start:
                report.add("error", "imports", why)
            elif ref.kind == "eager":
                report.add(
                    "warning",
                    "imports",
                    f"{why} [only if {unit.module} is imported: nothing imports it at start]",
                )
            else:
                report.add("warning", "imports", f"{why} [inside a function: only if called]")
    if not any(f.check == "imports" and f.level == "error" for f in report.findings):
        report.add(
            "ok",
            "imports",
            f"{count} imports in {len(units)} module(s) resolve from the server's packages, "
            f"Python {_PY}'s standard library, rps and the upload",
        )


# ----------------------------------------------------------------------------------------------
# 3. Python 3.10 (vermin)
# ----------------------------------------------------------------------------------------------


def _vermin_command() -> list[str] | None:
    import importlib.util

    if importlib.util.find_spec("vermin") is not None:  # its console script: vermin:main
        return [sys.executable, "-c", "import sys, vermin; sys.exit(vermin.main())"]
    exe = shutil.which("vermin")
    return [exe] if exe else None


def check_python310(units: list[_Code], bundle_files: list[Path], report: Report) -> None:
    """vermin ``-t=3.10-`` on every code unit (bundled modules under their original paths)."""
    command = _vermin_command()
    if command is None:
        report.add(
            "error",
            "python",
            "vermin is not installed, so Python 3.10 compatibility was not checked; "
            "pip install vermin (it is in requirements-dev.txt)",
        )
        return
    with tempfile.TemporaryDirectory(prefix="rps_preflight_vermin_") as tmp:
        paths = []
        for unit in units:
            rel = unit.filename
            path = Path(tmp, rel)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(unit.source, encoding="utf-8")
            paths.append(rel)
        for bundle in bundle_files:
            shutil.copyfile(bundle, Path(tmp, bundle.name))
            paths.append(bundle.name)
        flags = ["-q", "--no-tips", "--violations", "--no-make-paths-absolute", "--processes"]
        flags += ["1", f"-t={_PY}-"]
        proc = subprocess.run(
            [*command, *flags, *sorted(set(paths))],
            cwd=tmp,
            capture_output=True,
            text=True,
            check=False,
        )
        problems = _parse_vermin(proc.stdout, tmp)
    for filename, reasons in problems.items():
        report.add(
            "error",
            "python",
            f"{filename} needs a Python newer than {_PY} (the server's): {'; '.join(reasons)}",
        )
    if proc.returncode != 0 and not problems:
        report.add(
            "error",
            "python",
            f"vermin failed (exit {proc.returncode}): "
            f"{(proc.stderr.strip() or proc.stdout.strip() or 'no output').splitlines()[-1]}",
        )
    if proc.returncode == 0:
        report.add("ok", "python", f"vermin: all {len(set(paths))} file(s) run on Python {_PY}")


def _parse_vermin(stdout: str, folder: str) -> dict[str, list[str]]:
    """``{file relative to folder: [reason, ...]}`` from vermin's ``--violations`` output."""
    out: dict[str, list[str]] = {}
    current = None
    for line in stdout.splitlines():
        if not line.strip():
            continue
        match = re.match(r"^(?:!2, )?[\d.!, ~]+\s{2,}(\S.*)$", line)
        if match and not line.startswith(" "):
            current = match.group(1).strip()
            if os.path.isabs(current):
                current = os.path.relpath(current, folder)
            out.setdefault(current, [])
        elif current is not None and line.startswith(" "):
            out[current].append(line.strip())
    return out


# ----------------------------------------------------------------------------------------------
# 4. run
# ----------------------------------------------------------------------------------------------

_RE_V2_TIME = re.compile(r"took approximately ([0-9.]+) real seconds")
_RE_V1_TIME = re.compile(r"will take approximately ([0-9.]+) real seconds")
_RE_TOO_CLOSE = re.compile(r"had (\d+) (?:time steps|iteration\(s\)) where robots (?:were too "
                           r"close|collided)")  # fmt: skip
_RE_OUTSIDE = re.compile(r"had (\d+) (?:time steps|iteration\(s\)) (?:where )?robots were "
                         r"outside (?:the )?boundaries")  # fmt: skip
_RE_ACTUATOR = re.compile(r"(\d+) out of (\d+) \(~(\d+)%\) timesteps had velocity command")


def parse_debug_text(text: str) -> dict:
    """The verdict of rps's ``debug()`` (V2) or ``call_at_scripts_end()`` (V1) printed text.

    Returns:
        dict with ``seconds`` (float or None), ``verdict`` ("clean", "warnings", "errors" or
        "unknown"), ``too_close``, ``outside`` (int), ``actuator`` (int or None).
    """
    seconds = None
    match = _RE_V2_TIME.search(text) or _RE_V1_TIME.search(text)
    if match:
        seconds = float(match.group(1))
    too_close = sum(int(m) for m in _RE_TOO_CLOSE.findall(text))
    outside = sum(int(m) for m in _RE_OUTSIDE.findall(text))
    act = _RE_ACTUATOR.search(text)
    if "Errors detected" in text or too_close or outside:
        verdict = "errors"
    elif "No hard errors detected" in text:
        verdict = "warnings"
    elif "No errors" in text:
        verdict = "clean"
    else:
        verdict = "unknown"
    return {
        "seconds": seconds,
        "verdict": verdict,
        "too_close": too_close,
        "outside": outside,
        "actuator": int(act.group(1)) if act else None,
    }


def verdict_line(text: str) -> str:
    """The verdict line of a ``debug()`` text ("No errors ...", "No hard errors ...", "Errors
    detected ..."), stripped; "" if there is none."""
    starts = ("No errors", "No hard errors", "Errors detected")
    return next((ln.strip() for ln in text.splitlines() if ln.lstrip().startswith(starts)), "")


def _percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in [0, 100]) of a non-empty list."""
    ordered = sorted(values)
    rank = max(1, math.ceil(q / 100.0 * len(ordered)))
    return ordered[rank - 1]


def compute_times(steps: list[list]) -> dict:
    """Per-iteration compute time [ms] from the child's step records.

    ``steps`` rows are ``[robotarium index, initializing, t_enter, t_exit]`` (perf_counter [s]).
    The compute time of an iteration is the gap between the end of one ``step()`` and the start
    of the next one of the same Robotarium, both after the initialization phase. The first gap
    after initialization (the script's setup) is reported separately, and so is the time spent
    inside ``step()`` (``step_p99_ms``, ``step_max_ms``: the shim's integration and drawing).
    """
    gaps: list[float] = []
    inside: list[float] = []  # time spent in step() itself (the shim's cost: drawing, pacing)
    setup = None
    init_steps = sum(1 for s in steps if s[1])
    last: dict[int, tuple[bool, float]] = {}
    for index, initializing, t0, t1 in steps:
        if not initializing:
            inside.append((t1 - t0) * 1000.0)
        prev = last.get(index)
        if prev is not None and not initializing:
            if prev[0]:
                setup = (t0 - prev[1]) * 1000.0
            else:
                gaps.append((t0 - prev[1]) * 1000.0)
        last[index] = (initializing, t1)
    stats = {
        "steps": len(steps),
        "initialization_steps": init_steps,
        "experiment_steps": len(steps) - init_steps,
        "setup_ms": setup,
        "iterations_timed": len(gaps),
    }
    if gaps:
        stats.update(
            max_ms=max(gaps),
            p99_ms=_percentile(gaps, 99.0),
            median_ms=_percentile(gaps, 50.0),
            over_budget=sum(1 for g in gaps if g > BUDGET_MS),
        )
        stats["over_budget_fraction"] = stats["over_budget"] / len(gaps)
    if inside:
        stats.update(step_p99_ms=_percentile(inside, 99.0), step_max_ms=max(inside))
    return stats


def _text(data: bytes | str | None) -> str:
    if isinstance(data, bytes):
        return data.decode("utf-8", errors="replace")
    return data or ""


def run_main(
    folder: Path,
    files: list[Path],
    main: str,
    table: dict,
    *,
    args: tuple[str, ...] = (),
    python: str | None = None,
    timeout: float = 600.0,
    keep: Path | None = None,
    seed: int | None = None,
    figure: bool = False,
    allow_skip_init: bool = False,
    rps_path: Path | None = None,
) -> dict:
    """Run the main file in a fresh subprocess from a temporary copy of the upload alone.

    ``rps_path``: run against the rps checkout there (``PATH/rps``) instead of the shim.

    Returns:
        the child's report (see :mod:`rps_shim._deploy_boot`) plus ``stdout``, ``stderr``,
        ``wall_s``, ``timed_out``, ``outputs`` (files the run created).
    """
    shim_dir = Path(__file__).resolve().parent
    allowed = set(stdlib_modules()) | set(server_import_names()) | set(SERVER_SUPPLIED)
    allowed |= set(table) | {main[:-3]}
    with tempfile.TemporaryDirectory(prefix="rps_preflight_") as tmp:
        run_dir = Path(tmp, "run")
        boot_dir = Path(tmp, "boot")
        run_dir.mkdir()
        boot_dir.mkdir()
        for f in files:
            shutil.copyfile(f, run_dir / f.name)
        before = {p.name for p in run_dir.iterdir()}
        boot = boot_dir / "_rps_preflight_boot.py"
        shutil.copyfile(shim_dir / "_deploy_boot.py", boot)
        config = {
            "run_dir": str(run_dir),
            "shim_dir": str(shim_dir),
            "main": main,
            "args": list(args),
            "report": str(boot_dir / "report.json"),
            "block_always": list(BLOCK_ALWAYS),
            "allowed_tops": sorted(allowed - set(BLOCK_ALWAYS)),
            "user_tops": sorted(set(table) | {main[:-3]}),
            "seed": seed,
            "figure": figure,
            "allow_skip_init": allow_skip_init,
            "rps_path": None if rps_path is None else str(Path(rps_path).resolve()),
        }
        (boot_dir / "config.json").write_text(json.dumps(config), encoding="utf-8")
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env["MPLBACKEND"] = "Agg"
        env["RPS_SHIM_HEADLESS"] = "0" if figure else "1"
        start = time.perf_counter()
        timed_out = False
        try:
            proc = subprocess.run(
                [python or sys.executable, "-I", str(boot), str(boot_dir / "config.json")],
                cwd=run_dir,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout,
                check=False,
            )
            stdout, stderr, returncode = proc.stdout, proc.stderr, proc.returncode
        except subprocess.TimeoutExpired as exc:
            timed_out = True
            stdout, stderr = _text(exc.stdout), _text(exc.stderr)
            returncode = None
        wall = time.perf_counter() - start
        report_path = boot_dir / "report.json"
        result = json.loads(report_path.read_text()) if report_path.is_file() else {}
        outputs = sorted(p.name for p in run_dir.iterdir() if p.name not in before)
        outputs = [o for o in outputs if o != "__pycache__"]
        if keep is not None:
            if keep.exists():
                shutil.rmtree(keep)
            shutil.copytree(run_dir, keep)
            (keep / "log.txt").write_text(stdout, encoding="utf-8")
    result.update(
        stdout=stdout,
        stderr=stderr,
        returncode=returncode,
        wall_s=wall,
        timed_out=timed_out,
        outputs=outputs,
    )
    return result


def check_run(
    result: dict, main: str, robots: int, duration: float, timeout: float, strict_timing: bool,
    report: Report,
) -> None:  # fmt: skip
    """Turn the child's report into findings (exit code, debug verdict, robots, duration, time)."""
    report.run = result
    for entry in result.get("blocked", []):
        if "file" not in entry:
            continue  # a library probing for cvxpy/clarabel: its own business
        where = f"{entry['file']}:{entry['line']}"
        module = entry["module"].split(".")[0]
        hint = MISSING_HINTS.get(module)
        report.add(
            "warning",
            "run",
            f"{where} tried to import {entry['module']}, which the Robotarium server does not "
            f"have (blocked by the preflight)" + (f"; {hint}" if hint else ""),
        )
    for entry in result.get("ignored_seed", []):
        report.add(
            "warning",
            "run",
            f"{entry['file']}:{entry['line']} calls rps_shim.seed(): ignored in the preflight "
            "(the server has no rps_shim, and its initialization phase is random); use --seed "
            "for a repeatable preflight run",
        )
    if result.get("timed_out"):
        report.add(
            "error",
            "run",
            f"{main} did not finish within {timeout:g} s (--timeout); a Robotarium script must "
            "terminate (guide §2.6 item 3)",
        )
        return
    code = result.get("returncode")
    crashed = code != 0 or result.get("exit_code") not in (0, None)
    if code != 0 or result.get("exit_code") not in (0, None):
        tail = [ln for ln in result.get("stderr", "").strip().splitlines() if ln.strip()]
        last = tail[-1].strip() if tail else "(no error output)"
        report.add("error", "run", f"{main} exited with code {code}: {last}")
    elif "exit_code" not in result:
        report.add("error", "run", f"{main} exited without the preflight's report (os._exit?)")
    else:
        mode = "figure under Agg" if result.get("figure") else "headless"
        sim = "shim" if result.get("simulator", "shim") == "shim" else "rps 2.1.0"
        report.add(
            "ok", "run", f"{main} exited with code 0 in {result['wall_s']:.1f} s "
            f"(Python {result.get('python', '?')}, {sim} {mode}, cvxpy/clarabel blocked)"
        )  # fmt: skip
    instances = result.get("robotarium", [])
    if not instances:
        report.add("error", "robots", f"{main} never constructed a Robotarium")
    else:
        counts = [e.get("number_of_robots") for e in instances]
        if len(instances) > 1:
            report.add(
                "warning",
                "robots",
                f"{main} constructed {len(instances)} Robotarium objects; the server runs one",
            )
        for e in instances:
            if e.get("skip_initialization_ignored"):
                report.add(
                    "warning",
                    "robots",
                    f"{main} passes skip_initialization=True; the verifier ignores it (rps 2.1: "
                    '"the verifier will always use the initialization phase"), so the preflight '
                    "ran the initialization phase too",
                )
            n = e.get("number_of_robots")
            if n is None:
                report.add(
                    "error", "robots", f"number_of_robots={e['requested']} is not a Python int"
                )
            elif n != robots:
                report.add(
                    "error",
                    "robots",
                    f"{main} asks for number_of_robots={n} but {robots} robot(s) are declared "
                    "in the form; the Robotarium rejects a mismatch: declare "
                    f"--robots {n} or change the script",
                )
        if all(c == robots for c in counts):
            report.add("ok", "robots", f"number_of_robots={robots}, as declared")
        if robots > MAX_ROBOTS_HARDWARE:
            report.add(
                "error", "robots", f"{robots} robots: the testbed has at most {MAX_ROBOTS_HARDWARE}"
            )
    debug = result.get("debug", [])
    parsed = None
    if not debug and instances and not crashed:
        report.add(
            "error",
            "debug",
            f"{main} never called r.debug() (rps 2.1; call_at_scripts_end() in the classic API) "
            "at its end, so there is no verdict",
        )
    elif debug:
        parsed = parse_debug_text(debug[-1]["text"])
        first = verdict_line(debug[-1]["text"])
        if parsed["verdict"] == "errors":
            parts = []
            if parsed["too_close"]:
                parts.append(
                    f"{parsed['too_close']} time steps where robots were too close "
                    "(potential collision)"
                )
            if parsed["outside"]:
                parts.append(f"{parsed['outside']} time steps where robots were outside boundaries")
            report.add(
                "error",
                "debug",
                f"debug() reported {' and '.join(parts) or 'errors'}: the Robotarium rejects "
                "experiments with collisions or boundary violations",
            )
        elif parsed["verdict"] == "warnings":
            report.add(
                "warning",
                "debug",
                f"debug(): {first} (actuator limits exceeded in {parsed['actuator']} timesteps; "
                "a warning only)",
            )
        elif parsed["verdict"] == "clean":
            report.add("ok", "debug", f"debug(): {first}")
        else:
            report.add("error", "debug", "could not read the debug() verdict from its output")
    timing = compute_times(result.get("steps", []))
    seconds = parsed["seconds"] if parsed and parsed["seconds"] is not None else None
    if seconds is None and timing["steps"]:
        seconds = timing["steps"] * TIME_STEP
    report.stats.update(timing)
    report.stats["simulated_s"] = seconds
    report.stats["wall_s"] = result.get("wall_s")
    if seconds is not None:
        limit = DURATION_FACTOR * duration
        detail = (
            f"simulated {seconds:.2f} s ({timing['steps']} iterations, "
            f"{timing['initialization_steps']} of them in the initialization phase)"
        )
        if seconds > limit:
            report.add(
                "error",
                "duration",
                f"{detail} exceeds {DURATION_FACTOR:g} x the declared {duration:g} s = {limit:g} s;"
                f" the verifier rejects runs that long: declare at least "
                f"{math.ceil(seconds):d} s or shorten the run",
            )
        elif seconds > duration:
            report.add(
                "warning",
                "duration",
                f"{detail} is longer than the declared {duration:g} s (within {DURATION_FACTOR:g}"
                f"x); the experiment may be cut short: declare {math.ceil(seconds):d} s",
            )
        else:
            report.add("ok", "duration", f"{detail} <= declared {duration:g} s")
    if timing.get("iterations_timed"):
        msg = (
            f"compute per iteration: max {timing['max_ms']:.2f} ms, p99 {timing['p99_ms']:.2f} ms"
            f", median {timing['median_ms']:.2f} ms over {timing['iterations_timed']} iterations "
            f"(budget {BUDGET_MS:.0f} ms; {timing['over_budget']} over = "
            f"{100 * timing['over_budget_fraction']:.1f}%); step() itself: p99 "
            f"{timing['step_p99_ms']:.2f} ms"
        )
        if timing["p99_ms"] > BUDGET_MS:
            level = "error" if strict_timing else "warning"
            report.add(
                level,
                "timing",
                f"{msg}: on hardware a loop slower than {BUDGET_MS:.0f} ms stretches the "
                "experiment",
            )
        elif timing["max_ms"] > BUDGET_MS:
            report.add("warning", "timing", msg)
        else:
            report.add("ok", "timing", msg)
    if result.get("outputs"):
        report.add(
            "ok", "run", f"files written (returned as Data Files): {', '.join(result['outputs'])}"
        )
        odd = [o for o in result["outputs"] if Path(o).suffix.lower() not in RETURNED_TYPES]
        if odd:
            report.add(
                "warning",
                "run",
                f"{', '.join(odd)}: which output types the Robotarium returns is unverified; "
                f"{' '.join(RETURNED_TYPES)} are the ones seen in official examples (prefer .npy)",
            )


# ----------------------------------------------------------------------------------------------
# entry points
# ----------------------------------------------------------------------------------------------


def verify(
    folder: Path,
    *,
    robots: int | None = None,
    duration: float | None = None,
    main: str | None = None,
    args: tuple[str, ...] = (),
    python: str | None = None,
    timeout: float = 600.0,
    run: bool = True,
    strict_timing: bool = False,
    keep: Path | None = None,
    seed: int | None = None,
    repeat: int = 1,
    figure: bool = False,
    allow_skip_init: bool = False,
    rps: Path | None = None,
) -> Report:
    """Check the upload folder as the Robotarium server would (see the module docstring).

    Args:
        folder: the upload folder (e.g. ``upload/`` from ``rps_shim bundle``).
        robots: robot count declared in the form (default: the bundle manifest's).
        duration: duration [s] declared in the form (default: the bundle manifest's).
        main: the main file's name (default: the manifest's, else ``main.py``).
        args: command-line arguments for the main file (the server passes none).
        python: interpreter for the run (default: this one).
        timeout: wall-clock limit of the run [s].
        run: False skips the run (static checks only).
        strict_timing: a p99 compute time over 33 ms is an error instead of a warning.
        keep: copy the run folder (outputs, ``log.txt`` = stdout) there (the last run's).
        seed: ``rps_shim.seed(seed)`` in the run (initialization and other shim randomness);
            None: unseeded, like the server.
        repeat: run this many times (seeds ``seed``, ``seed + 1``, ... when seeded): the shim's
            initialization phase is random, so one clean run does not prove the next one is.
        figure: keep the script's ``show_figure`` (drawn under Agg, as the server draws what is
            projected onto the testbed) instead of headless; ``sim_in_real_time`` is still off.
        allow_skip_init: honour the script's ``skip_initialization=True`` (debugging only; the
            verifier always runs the initialization phase, so by default it is overridden).
        rps: an unmodified rps 2.1.0 checkout (the folder holding ``rps/``): run the upload
            against it too, once (seed ``seed``), after the shim run(s); see check 5.
    """
    folder = Path(folder)
    report = Report()
    if not folder.is_dir():
        report.add("error", "files", f"{folder} is not a folder")
        return report
    manifest = read_manifest(folder) or {}
    main = main or manifest.get("main") or "main.py"
    robots = robots if robots is not None else manifest.get("number_of_robots")
    duration = duration if duration is not None else manifest.get("declared_duration")
    if robots is None or duration is None:
        report.add(
            "error",
            "declared",
            "declare the robot count and duration you will type into the Robotarium form: "
            "--robots N --duration SECONDS (or bundle with --robots/--duration)",
        )
    elif not (isinstance(robots, int) and robots >= 1) or not duration > 0:
        report.add("error", "declared", f"bad declaration: robots={robots}, duration={duration}")
    elif duration > max_duration():
        report.add(
            "warning",
            "declared",
            f"declared {duration:g} s: the Robotarium schedules experiments of up to "
            f"{max_duration():g} s (Robotarium user guide, §2.7.10)",
        )
    files = check_files(folder, main, report)
    folders = {p.name for p in folder.iterdir() if p.is_dir()}
    units, table = collect_code(folder, files, main)
    check_imports(units, table, folders, report)
    bundles = [folder / f"{t}.py" for t, (kind, _) in table.items() if kind == "bundle"]
    check_python310(units, bundles, report)
    if run and main in {f.name for f in files} and robots is not None and duration is not None:
        for i in range(max(1, repeat)):
            run_seed = None if seed is None else seed + i
            result = run_main(
                folder, files, main, table, args=args, python=python, timeout=timeout,
                keep=keep, seed=run_seed, figure=figure, allow_skip_init=allow_skip_init,
            )  # fmt: skip
            if repeat <= 1:
                check_run(
                    result, main, int(robots), float(duration), timeout, strict_timing, report
                )
                continue
            one = Report()
            check_run(result, main, int(robots), float(duration), timeout, strict_timing, one)
            label = f"run {i + 1}/{repeat}" + ("" if run_seed is None else f", seed {run_seed}")
            for f in one.findings:
                report.add(f.level, f.check, f"({label}) {f.message}")
            report.run, report.stats = one.run, one.stats
        if rps is not None:
            _run_on_rps(
                Path(rps), folder, files, main, table, int(robots), float(duration), report,
                args=args, python=python, timeout=timeout, seed=seed, figure=figure,
                allow_skip_init=allow_skip_init, strict_timing=strict_timing,
            )  # fmt: skip
    return report


def check_rps_checkout(path: Path) -> str | None:
    """Why ``path`` is not an rps checkout (None if it is one: ``path/rps/robotarium.py``)."""
    if not (path / "rps" / "robotarium.py").is_file():
        return (
            f"--rps {path}: no rps package there (expected {path / 'rps' / 'robotarium.py'}); "
            "pass the folder that holds rps/, e.g. a clone of "
            "github.com/robotarium/robotarium_python_simulator at commit b23069e (rps 2.1.0)"
        )
    return None


def rps_version(path: Path) -> str | None:
    """``VERSION`` of the checkout's setup.py (``'2.1.0'`` for rps 2.1.0), None if not found."""
    setup = path / "setup.py"
    if not setup.is_file():
        return None
    match = re.search(r"""^VERSION\s*=\s*['"]([^'"]+)['"]""", setup.read_text(), re.MULTILINE)
    return match.group(1) if match else None


def _verdict(run: dict | None) -> tuple[str, str]:
    """(verdict, first verdict line) of a run's last ``debug()`` text; ("none", "") without."""
    debug = (run or {}).get("debug") or []
    if not debug:
        return "none", ""
    text = debug[-1]["text"]
    return parse_debug_text(text)["verdict"], verdict_line(text)


def _run_on_rps(
    path: Path, folder: Path, files: list[Path], main: str, table: dict, robots: int,
    duration: float, report: Report, *, args: tuple[str, ...], python: str | None,
    timeout: float, seed: int | None, figure: bool, allow_skip_init: bool, strict_timing: bool,
) -> None:  # fmt: skip
    """Check 5: the run against the rps checkout at ``path``; findings under ``rps:<check>``."""
    problem = check_rps_checkout(path)
    if problem is not None:
        report.add("error", "rps", problem)
        return
    version = rps_version(path)
    if version != "2.1.0":
        report.add(
            "warning",
            "rps",
            f"--rps {path}: setup.py says VERSION = {version!r}; the server runs rps 2.1.0",
        )
    result = run_main(
        folder, files, main, table, args=args, python=python, timeout=timeout, seed=seed,
        figure=figure, allow_skip_init=allow_skip_init, rps_path=path,
    )  # fmt: skip
    one = Report()
    check_run(result, main, robots, duration, timeout, strict_timing, one)
    where = result.get("rps_file") or str(path / "rps")
    for f in one.findings:
        report.add(f.level, f"rps:{f.check}", f.message)
    shim_verdict, shim_line = _verdict(report.run)
    rps_verdict, rps_line = _verdict(result)
    report.stats["rps"] = dict(one.stats, verdict=rps_verdict, rps_file=where, version=version)
    report.stats["verdict"] = shim_verdict
    report.rps_run = result
    both = f"shim: {shim_line or shim_verdict}; rps 2.1.0 ({where}): {rps_line or rps_verdict}"
    if shim_verdict != rps_verdict:
        report.add(
            "warning",
            "verdicts",
            f"the debug() verdicts differ ({both}); the shim is not faithful for this upload: "
            "trust rps's",
        )
    else:
        report.add("ok", "verdicts", f"same debug() verdict ({both})")


def timing_table(stats: dict) -> str:
    """Compute per iteration on the shim and on rps side by side (``verify --rps``)."""
    rows = [("shim", stats), ("rps 2.1.0", stats.get("rps", {}))]
    lines = [
        "  compute per iteration [ms]   median      p99      max   > 33 ms   iterations",
    ]
    for name, st in rows:
        if not st.get("iterations_timed"):
            lines.append(f"  {name:<26} (not timed)")
            continue
        lines.append(
            f"  {name:<26} {st['median_ms']:7.2f}  {st['p99_ms']:7.2f}  {st['max_ms']:7.2f}"
            f"   {100 * st['over_budget_fraction']:5.1f}%   {st['iterations_timed']:10d}"
        )
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rps_shim verify",
        description="Check a Robotarium upload folder as the server would; exit 1 if it would "
        "be rejected. Arguments after -- go to the main file.",
    )
    p.add_argument(
        "folder", type=Path, nargs="?", help="upload folder (from python -m rps_shim bundle)"
    )
    p.add_argument(
        "--server-packages",
        action="store_true",
        help="print the Robotarium server's packages (name version, one a line) and exit",
    )
    p.add_argument("--robots", type=int, default=None, help="robot count declared in the form")
    p.add_argument("--duration", type=float, default=None, help="duration [s] declared")
    p.add_argument("--main", default=None, help="main file (default: manifest's, else main.py)")
    p.add_argument("--python", default=None, help="interpreter for the run (default: this one)")
    p.add_argument("--timeout", type=float, default=600.0, help="run wall-clock limit [s]")
    p.add_argument("--static-only", action="store_true", help="skip the run")
    p.add_argument("--strict-timing", action="store_true", help="p99 > 33 ms is an error")
    p.add_argument("--keep", type=Path, default=None, help="keep the run folder + log.txt here")
    p.add_argument("--seed", type=int, default=None, help="rps_shim.seed(N) in the run")
    p.add_argument("--repeat", type=int, default=1, help="run K times (seeds N, N+1, ...)")
    p.add_argument(
        "--figure", action="store_true", help="keep the script's figure (Agg) instead of headless"
    )
    p.add_argument(
        "--allow-skip-init",
        action="store_true",
        help="honour skip_initialization=True (the verifier does not; debugging only)",
    )
    p.add_argument(
        "--rps",
        type=Path,
        default=None,
        metavar="PATH",
        help="also run against the unmodified rps 2.1.0 checkout at PATH (holding rps/)",
    )
    p.add_argument("--show-log", action="store_true", help="print the run's stdout/stderr")
    p.add_argument("--json", type=Path, default=None, help="also write the findings as JSON")
    return p


def argument_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with verify's command line, in one line (None: nothing), checked before
    anything runs: the declared robots and duration in the Robotarium's ranges, a seed >= 0, a
    repeat count >= 1, a positive finite timeout, an existing folder and an rps checkout."""
    if args.folder is None:
        return "give the upload folder (python -m rps_shim bundle main.py --out upload/)"
    if not args.folder.is_dir():
        what = "a file, not a folder" if args.folder.exists() else "no such folder"
        return f"{args.folder}: {what}; give the upload folder (python -m rps_shim bundle)"
    if not any(p.suffix == ".py" for p in args.folder.iterdir() if p.is_file()):
        return (
            f"{args.folder}: no .py file in it (the upload needs its main file); give the upload "
            f"folder (python -m rps_shim bundle main.py --out {args.folder})"
        )
    if args.robots is not None and not 1 <= args.robots <= 20:
        return f"--robots {args.robots}: the Robotarium runs 1 to 20 robots"
    limit = max_duration()
    if args.duration is not None and not 0 < args.duration <= limit:  # also refuses NaN
        return f"--duration {args.duration:g}: must be a number of seconds in (0, {limit:g}]"
    if args.seed is not None and args.seed < 0:
        return f"--seed {args.seed}: must be an integer >= 0"
    if args.repeat < 1:
        return f"--repeat {args.repeat}: must be an integer >= 1"
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        return f"--timeout {args.timeout:g}: must be a number of seconds > 0"
    if args.rps is not None:
        problem = check_rps_checkout(args.rps)
        if problem is not None:
            return problem
        if args.static_only:
            return "--rps needs a run: drop --static-only"
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m rps_shim verify``; returns 0 if the upload passes, 1 if not,
    2 for a bad argument (one line, before anything runs)."""
    argv, script_args = split_script_args(argv)
    args = _parser().parse_args(argv)
    if args.server_packages:
        print(f"The Robotarium server's {len(SERVER_PACKAGES)} packages (Python {_PY}):")
        print("\n".join(f"  {dist} {version}" for dist, version in SERVER_PACKAGES.items()))
        return 0
    problem = argument_problem(args)
    if problem is not None:
        print(f"verify: error: {problem}", file=sys.stderr)
        return 2
    report = verify(
        args.folder,
        robots=args.robots,
        duration=args.duration,
        main=args.main,
        args=tuple(script_args),
        python=args.python,
        timeout=args.timeout,
        run=not args.static_only,
        strict_timing=args.strict_timing,
        keep=args.keep,
        seed=args.seed,
        repeat=args.repeat,
        figure=args.figure,
        allow_skip_init=args.allow_skip_init,
        rps=args.rps,
    )
    print(f"verify {args.folder}:")
    for label, run in (("", report.run), (" on rps", report.rps_run)):
        if run is None:
            continue
        for entry in run.get("debug", []):
            print(f"  --- debug() output{label} ---")
            print("\n".join("  | " + ln for ln in entry["text"].rstrip().splitlines()))
        if args.show_log or not report.ok:
            for name in ("stdout", "stderr"):
                text = run.get(name, "").rstrip()
                if text and (args.show_log or name == "stderr"):
                    lines = text.splitlines()
                    if not args.show_log:
                        lines = lines[-25:]
                    what = "all" if args.show_log else "end"
                    print(f"  --- {name} of the run{label} ({what}) ---")
                    print("\n".join("  | " + ln for ln in lines))
    print(report.text())
    if "rps" in report.stats:
        print(timing_table(report.stats))
    if args.json is not None:
        args.json.write_text(json.dumps(report.as_dict(), indent=2) + "\n", encoding="utf-8")
    if report.ok:
        print("verify: PASS (the Robotarium should accept this upload)")
        return 0
    print(f"verify: FAIL ({len(report.errors)} error(s)); fix the ERROR lines above")
    return 1
