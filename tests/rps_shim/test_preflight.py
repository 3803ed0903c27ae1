"""``rps_shim verify``: each way an upload gets rejected fails with a message naming the problem.

Fixture scripts live in ``deploy_cases/``; each test copies one into a fresh upload folder as
``main.py``. Static cases use ``run=False``; run cases start one short subprocess each, seeded
(``rps_shim.seed(0)`` in the run: reproducible). The shim's initialization phase is on, as on the
server: 300-1300 iterations, i.e. 10-43 simulated seconds, so declared durations leave room.
The bundle of the real main.py is the one slow test.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rps_shim import preflight
from rps_shim.bundle import build_bundle
from rps_shim.preflight import compute_times, parse_debug_text, verify
from rps_shim.server_packages import (
    SERVER_PACKAGES,
    server_import_names,
    stdlib_modules,
)

CASES = Path(__file__).parent / "deploy_cases"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def rps_checkout() -> Path:
    """The unmodified rps 2.1.0 (``RPS_PATH``, default ``../shared/reference/rps-2.1.0`` beside
    the repository, as in CI). Missing: a failure in CI (``CI`` or ``HYPOTHESIS_PROFILE=ci``
    set), a skip elsewhere."""
    path = Path(os.environ.get("RPS_PATH") or ROOT.parent / "shared" / "reference" / "rps-2.1.0")
    if not (path / "rps" / "robotarium.py").is_file():
        message = f"no rps 2.1.0 checkout at {path} (set RPS_PATH to the folder holding rps/)"
        if os.environ.get("CI") or os.environ.get("HYPOTHESIS_PROFILE") == "ci":
            pytest.fail(message)
        pytest.skip(message)
    return path


def _upload(tmp_path: Path, case: str, extra: dict[str, str] | None = None) -> Path:
    """A fresh upload folder holding deploy_cases/<case>.py as main.py (+ extra files)."""
    folder = tmp_path / "upload"
    folder.mkdir()
    shutil.copyfile(CASES / f"{case}.py", folder / "main.py")
    for name, text in (extra or {}).items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return folder


def _errors(report, check: str | None = None) -> list[str]:
    return [f.message for f in report.errors if check is None or f.check == check]


def _warnings(report, check: str) -> list[str]:
    return [f.message for f in report.findings if f.level == "warning" and f.check == check]


# ---------------------------------------------------------------------------------------------
# static checks (no subprocess run)
# ---------------------------------------------------------------------------------------------


def test_import_from_a_folder_fails_naming_the_folder(tmp_path: Path) -> None:
    folder = _upload(tmp_path, "folder_import", {"helpers/__init__.py": "", "helpers/util.py": ""})
    report = verify(folder, robots=1, duration=30, run=False)
    assert not report.ok
    files = _errors(report, "files")
    assert files == [
        "helpers/ is a folder: the Robotarium accepts files only (no folders); bundle the "
        "package into one file with python -m rps_shim bundle main.py --out upload/ (or delete "
        "the folder)"
    ]
    (imports,) = _errors(report, "imports")
    assert imports.startswith("main.py:3 imports helpers.util from the folder helpers/")
    assert "no folders" in imports


def test_module_missing_from_the_upload_fails(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "folder_import"), robots=1, duration=30, run=False)
    (message,) = _errors(report, "imports")
    assert message.startswith(
        "main.py:3 imports helpers.util, which the Robotarium server does not have (not among "
        f"its {len(SERVER_PACKAGES)} packages, Python 3.10's standard library or the upload's "
        "modules: none; `python -m rps_shim verify --server-packages` lists the packages)"
    )


def test_cvxpy_import_fails_naming_cvxpy_and_the_server_packages(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "cvxpy_import"), robots=1, duration=30, run=False)
    (message,) = _errors(report)
    assert message == (
        "main.py:3 imports cvxpy, which the Robotarium server does not have (not among its "
        f"{len(SERVER_PACKAGES)} packages, Python 3.10's standard library or the upload's modules: "
        "none; solve the QP with cvxopt (cvxopt 1.3.2 is there) or scipy.optimize; "
        "`python -m rps_shim verify --server-packages` lists the packages)"
    )
    assert len(message) < 300  # one readable line, not the package list


def test_server_packages_are_listed_one_a_line_on_request(capsys) -> None:
    assert preflight.main(["--server-packages"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"The Robotarium server's {len(SERVER_PACKAGES)} packages (Python 3.10):"
    assert "  numpy 2.2.6" in lines and "  cvxopt 1.3.2" in lines
    assert len(lines) == 1 + len(SERVER_PACKAGES)


def test_tomllib_fails_as_not_in_python_3_10(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "py311_tomllib"), robots=1, duration=30, run=False)
    assert _errors(report, "imports") == [
        "main.py:3 imports tomllib, which Python 3.10's standard library does not have (the "
        "server runs Python 3.10) (use tomli: tomli 2.4.0 is on the server)"
    ]
    (vermin,) = _errors(report, "python")
    assert vermin.startswith("main.py needs a Python newer than 3.10 (the server's): ")
    assert "'tomllib' module requires !2, 3.11" in vermin


def test_version_guarded_imports_are_judged_on_python_3_10(tmp_path: Path) -> None:
    # The usual idiom: tomllib only where Python >= 3.11, tomli otherwise. On the server (3.10)
    # the first branch never runs; vermin accepts it, and so must the import check. The inverted
    # guard does import tomllib on 3.10 and must still fail.
    folder = tmp_path / "upload"
    folder.mkdir()
    script = (CASES / "good.py").read_text()
    guarded = (
        "import sys\n"
        "if sys.version_info >= (3, 11):\n    import tomllib\n"
        "else:\n    import tomli as tomllib\n"
        "if sys.version_info[:2] < (3, 11):\n    import tomli\n"
        "else:\n    import tomllib\n"
    )
    (folder / "main.py").write_text(guarded + script)
    report = verify(folder, robots=2, duration=30, run=False)
    assert _errors(report) == []
    (folder / "main.py").write_text(
        "import sys\nif sys.version_info < (3, 11):\n    import tomllib\n" + script
    )
    report = verify(folder, robots=2, duration=30, run=False)
    (error,) = _errors(report, "imports")
    assert error.startswith("main.py:3 imports tomllib, which Python 3.10's standard library")


def test_exception_group_fails_the_python_3_10_check(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "py311_exceptiongroup"), robots=1, duration=30, run=False)
    assert _errors(report) == [
        "main.py needs a Python newer than 3.10 (the server's): 'ExceptionGroup' member "
        "requires !2, 3.11"
    ]


def test_disallowed_file_type_fails(tmp_path: Path) -> None:
    folder = _upload(tmp_path, "good", {"gains.json": "{}"})
    report = verify(folder, robots=2, duration=40, run=False)
    (message,) = _errors(report)
    assert message.startswith("gains.json: the Robotarium does not accept .json files (allowed: ")


def test_missing_declaration_fails(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "good"), run=False)
    (message,) = _errors(report, "declared")
    assert "--robots N --duration SECONDS" in message


def test_optional_and_deferred_imports(tmp_path: Path) -> None:
    source = (
        "try:\n    import cvxpy\nexcept ImportError:\n    cvxpy = None\n"
        "def solve():\n    import clarabel\n"
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pandas\n"
    )
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text(source)
    report = verify(folder, robots=1, duration=30, run=False)
    assert report.ok, report.text()
    (warning,) = _warnings(report, "imports")
    assert warning.startswith("main.py:6 imports clarabel, which the Robotarium server")
    assert warning.endswith("[inside a function: only if called]")


def test_edited_bundle_fails_the_manifest_check(tmp_path: Path) -> None:
    out = tmp_path / "upload"
    build_bundle(CASES / "pkgcase" / "main.py", out, duration=40.0)
    with (out / "fixpkg.py").open("a") as f:
        f.write("# edited\n")
    report = verify(out, run=False)
    assert _errors(report) == [
        "fixpkg.py differs from the bundle manifest (changed after bundling); bundle again: "
        "python -m rps_shim bundle"
    ]


def test_server_package_data() -> None:
    # 83 pins in ../shared/robotarium-libraries.txt (robotarium.md §0 says 82; the file has 83)
    assert len(SERVER_PACKAGES) == 83
    assert SERVER_PACKAGES["numpy"] == "2.2.6" and SERVER_PACKAGES["cvxopt"] == "1.3.2"
    names = server_import_names()
    for module in ("numpy", "scipy", "matplotlib", "cvxopt", "cv2", "sklearn", "yaml", "PIL"):
        assert module in names
    for module in ("cvxpy", "clarabel", "osqp", "pandas", "jax", "rps_shim", "stl_cbf"):
        assert module not in names
    std = stdlib_modules()
    assert {"asyncore", "distutils", "imp", "json", "dataclasses"} <= std  # all in 3.10
    assert "tomllib" not in std  # added in 3.11


def test_server_package_data_matches_the_shared_list() -> None:
    # The server's list: ../shared/robotarium-libraries.txt, or rps 2.1.0's own libraries.txt
    # (the same pins) in the reference that RPS_PATH points at (CI sets it).
    from tests.rps_shim.conftest import rps_reference

    reference, problem = rps_reference()
    if problem:
        pytest.fail(problem)
    candidates = [ROOT.parent / "shared" / "robotarium-libraries.txt"]
    if reference is not None:
        candidates.append(reference / "libraries.txt")
    listing = next((path for path in candidates if path.is_file()), None)
    if listing is None:
        pytest.skip(f"none of {[str(p) for p in candidates]} present; set RPS_PATH (CI sets it)")
    pins = dict(line.strip().split("==") for line in listing.read_text().splitlines() if line)
    assert pins == SERVER_PACKAGES


# ---------------------------------------------------------------------------------------------
# parsing and statistics
# ---------------------------------------------------------------------------------------------

# The V2 debug() texts, as quoted in ../shared/robotarium.md §5.1; the V1 one from §5.2.
_CLEAN = (
    "Your simulation took approximately 45.21 real seconds to execute.\n\n"
    "No errors or warnings in your simulation!  Your script will run on the Robotarium!\n"
)
_ACTUATOR = (
    "Your simulation took approximately 3.30 real seconds to execute.\n\n"
    "No hard errors detected, your script will run on the Robotarium!\n"
    "WARNING: 7 out of 100 (~7%) timesteps had velocity command(s) exceed actuator limits.\n"
)
_ERRORS = (
    "Your simulation took approximately 9.90 real seconds to execute.\n\n"
    "Errors detected, your script will NOT run on the Robotarium!\nErrors:\n"
    "\t Simulation had 12 time steps where robots were too close (potential collision).\n"
    "\t Simulation had 3 time steps where robots were outside boundaries.\n"
    "\nPlease fix the noted errors in your simulation; otherwise, your experiment will be "
    "rejected.\n"
)
_V1 = (
    "##### DEBUG OUTPUT #####\nYour simulation will take approximately 34 real seconds when "
    "deployed on the Robotarium. \n\nNo errors in your simulation! Acceptance of your experiment "
    "is likely!\n"
)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (_CLEAN, {"seconds": 45.21, "verdict": "clean", "too_close": 0, "outside": 0}),
        (_ACTUATOR, {"seconds": 3.3, "verdict": "warnings", "actuator": 7}),
        (_ERRORS, {"seconds": 9.9, "verdict": "errors", "too_close": 12, "outside": 3}),
        (_V1, {"seconds": 34.0, "verdict": "clean"}),
        ("hello", {"seconds": None, "verdict": "unknown"}),
    ],
)
def test_parse_debug_text(text: str, expected: dict) -> None:
    parsed = parse_debug_text(text)
    assert {k: parsed[k] for k in expected} == expected


def test_compute_times_measure_the_gaps_between_steps() -> None:
    # robot set 0: two initialization steps, then steps entered at 2.0, 2.1, 2.2, 2.5 [s] that
    # each take 0.01 s. Gaps (end of one step -> start of the next) [ms]: setup 2.0 - 1.01 =
    # 990; then 2.1 - 2.01 = 90, 2.2 - 2.11 = 90, 2.5 - 2.21 = 290.
    steps = [
        [0, True, 0.0, 0.01],
        [0, True, 1.0, 1.01],
        [0, False, 2.0, 2.01],
        [0, False, 2.1, 2.11],
        [0, False, 2.2, 2.21],
        [0, False, 2.5, 2.51],
    ]
    stats = compute_times(steps)
    assert stats["initialization_steps"] == 2 and stats["experiment_steps"] == 4
    assert stats["setup_ms"] == pytest.approx(990.0)
    assert stats["iterations_timed"] == 3
    assert stats["max_ms"] == pytest.approx(290.0)
    assert stats["p99_ms"] == pytest.approx(290.0)  # nearest rank: ceil(0.99 * 3) = 3rd of 3
    assert stats["median_ms"] == pytest.approx(90.0)  # ceil(0.5 * 3) = 2nd of [90, 90, 290]
    assert stats["over_budget"] == 3  # all above 33 ms
    assert stats["over_budget_fraction"] == 1.0  # 3 of 3
    assert stats["step_p99_ms"] == pytest.approx(10.0)  # each experiment step lasts 0.01 s


def test_figure_mode_keeps_the_scripts_figure(tmp_path: Path) -> None:
    # good.py with show_figure=True, and skip_initialization=True so that only its 40 steps are
    # drawn (keeps the test short)
    source = (CASES / "good.py").read_text()
    source = source.replace("show_figure=False", "show_figure=True, skip_initialization=True")
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text(source)
    report = verify(folder, robots=2, duration=40, seed=0, figure=True, allow_skip_init=True)
    assert report.ok, report.text()
    assert report.run["robotarium"][0]["show_figure"] is True  # drawn under Agg
    assert report.stats["initialization_steps"] == 0  # skipped, as allowed


def test_skip_initialization_and_figure_are_overridden_by_default(tmp_path: Path) -> None:
    source = (CASES / "good.py").read_text()
    source = source.replace("show_figure=False", "show_figure=True, skip_initialization=True")
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text(source)
    report = verify(folder, robots=2, duration=40, seed=0)
    assert report.ok, report.text()
    assert report.stats["initialization_steps"] > 0  # the phase ran anyway
    assert report.run["robotarium"][0]["show_figure"] is False  # headless
    (warning,) = _warnings(report, "robots")
    assert warning.startswith("main.py passes skip_initialization=True; the verifier ignores it")


def test_script_that_never_ends_fails_on_the_timeout(tmp_path: Path) -> None:
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text("import time\nwhile True:\n    time.sleep(0.05)\n")
    report = verify(folder, robots=1, duration=30, timeout=1)
    assert _errors(report, "run") == [
        "main.py did not finish within 1 s (--timeout); a Robotarium script must terminate "
        "(guide §2.6 item 3)"
    ]


# ---------------------------------------------------------------------------------------------
# run checks (one short subprocess each)
# ---------------------------------------------------------------------------------------------


def test_good_script_passes(tmp_path: Path, capsys) -> None:
    code = preflight.main(
        [str(_upload(tmp_path, "good")), "--robots", "2", "--duration", "40", "--seed", "0"]
    )
    text = capsys.readouterr().out
    assert code == 0, text
    assert "verify: PASS" in text
    assert "No errors or warnings in your simulation!" in text  # the shim's debug() text
    assert "[timing] compute per iteration: max" in text


def test_bundle_with_a_subpackage_passes(tmp_path: Path) -> None:
    out = tmp_path / "upload"
    build_bundle(CASES / "pkgcase" / "main.py", out, duration=40.0)
    keep = tmp_path / "returned"
    report = verify(out, keep=keep, seed=0)  # robots and duration from the manifest
    assert report.ok, report.text()
    assert report.run["robotarium"][0]["number_of_robots"] == 2
    assert report.run["outputs"] == ["fixture_poses.npy"]  # the data file the server returns
    assert "answer 42" in (keep / "log.txt").read_text()  # stdout, as the server's log.txt


def test_wrong_robot_count_fails(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "good"), robots=3, duration=40, seed=0)
    assert _errors(report) == [
        "main.py asks for number_of_robots=2 but 3 robot(s) are declared in the form; the "
        "Robotarium rejects a mismatch: declare --robots 2 or change the script"
    ]


def test_run_too_long_fails_the_1_5x_rule(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "too_long"), robots=1, duration=20, seed=0)
    (message,) = _errors(report)
    # 1500 iterations after initialization alone: 1500 * 0.033 = 49.5 s > 1.5 * 20 s = 30 s
    assert report.stats["experiment_steps"] == 1500
    assert "exceeds 1.5 x the declared 20 s = 30 s; the verifier rejects runs that long" in message
    assert message.startswith("simulated ")


def test_robots_driving_into_each_other_fail(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "collide"), robots=2, duration=40, seed=0)
    (message,) = _errors(report)
    assert message.startswith("debug() reported ")
    assert message.endswith(
        " time steps where robots were too close (potential collision): the Robotarium "
        "rejects experiments with collisions or boundary violations"
    )


def test_cvxpy_is_unimportable_in_the_run(tmp_path: Path) -> None:
    # cvxpy and rtamt are installed here; in the run cvxpy is blocked for everyone and rtamt
    # (not a server package) for the upload's own code, as on the server.
    report = verify(_upload(tmp_path, "cvxpy_runtime"), robots=1, duration=40, seed=0)
    assert _errors(report) == [
        "main.py exited with code 1: ModuleNotFoundError: No module named 'cvxpy'"
    ]
    assert "rtamt available: False" in report.run["stdout"]
    blocked = {(b["module"], b.get("file"), b.get("line")) for b in report.run["blocked"]}
    assert ("cvxpy", "main.py", 20) in blocked and ("rtamt", "main.py", 12) in blocked


def test_missing_debug_call_fails(tmp_path: Path) -> None:
    report = verify(_upload(tmp_path, "no_debug"), robots=1, duration=40, seed=0)
    assert _errors(report) == [
        "main.py never called r.debug() (rps 2.1; call_at_scripts_end() in the classic API) at "
        "its end, so there is no verdict"
    ]


@pytest.mark.slow
def test_bundle_of_main_py_passes_the_preflight(tmp_path: Path, rps_checkout: Path) -> None:
    out = tmp_path / "upload"
    build_bundle(ROOT / "main.py", out, robots=5, duration=60.0)
    main_bytes = (ROOT / "main.py").read_bytes()
    assert (
        hashlib.sha256((out / "main.py").read_bytes()).digest()
        == hashlib.sha256(main_bytes).digest()
    )
    # a 10 s trial (main.py --duration 10) keeps the test short; declared 60 s covers it plus
    # the initialization phase
    report = verify(out, args=("--duration", "10"), timeout=300, seed=0, rps=rps_checkout)
    assert report.ok, report.text() + "\n" + report.run.get("stderr", "")[-3000:]
    assert report.run["robotarium"][0]["number_of_robots"] == 5
    # the same bundle, unpatched, on the real rps 2.1.0: same verdict, rps-side timing reported
    assert report.rps_run["simulator"] == "rps", report.rps_run.get("stderr", "")[-3000:]
    assert report.rps_run["robotarium"][0]["number_of_robots"] == 5
    assert report.stats["rps"]["verdict"] == report.stats["verdict"] == "clean"
    rps_timing = report.stats["rps"]
    assert rps_timing["iterations_timed"] > 0
    assert rps_timing["max_ms"] >= rps_timing["p99_ms"] >= rps_timing["median_ms"] > 0
    assert 0.0 <= rps_timing["over_budget_fraction"] <= 1.0


# ---------------------------------------------------------------------------------------------
# import classification (shared by bundle and verify)
# ---------------------------------------------------------------------------------------------


def test_scan_imports_classifies_when_each_import_runs() -> None:
    from rps_shim._deploy_imports import scan_imports

    source = (
        "import os, numpy.linalg\n"  # 1: eager (two refs)
        "from . import sibling\n"  # 2: relative, resolved against the package
        "try:\n    import rps.robotarium\n"  # 4: optional (try body)
        "except ImportError:\n    from rps_shim import install_rps_alias\n"  # 6: fallback
        "def f():\n    import cvxpy\n"  # 8: deferred
        "if TYPE_CHECKING:\n    import pandas\n"  # 10: typing only
        "class C:\n    import json\n"  # 12: class bodies run on import
        "importlib.import_module('scipy.sparse')\n"  # 13: literal dynamic import
        "try:\n    import yaml\nexcept KeyError:\n    pass\n"  # 15: KeyError: still eager
        "if sys.version_info >= (3, 11):\n    import tomllib\n"  # 19: not on Python 3.10
        "else:\n    import tomli\n"  # 21: what 3.10 runs
        "if sys.version_info >= (3, 9, 1):\n    import zoneinfo\n"  # 23: micro unknown: eager
    )
    refs = scan_imports(source, "pkg/mod.py", package="pkg", python=(3, 10))
    got = [(r.lineno, r.module, r.kind) for r in refs]
    assert got == [
        (1, "numpy.linalg", "eager"),
        (1, "os", "eager"),
        (2, "pkg", "eager"),
        (4, "rps.robotarium", "optional"),
        (6, "rps_shim", "optional"),
        (8, "cvxpy", "deferred"),
        (10, "pandas", "typing"),
        (12, "json", "eager"),
        (13, "scipy.sparse", "eager"),
        (15, "yaml", "eager"),
        (19, "tomllib", "version"),
        (21, "tomli", "eager"),
        (23, "zoneinfo", "eager"),
    ]
    # without a target Python nothing is judged by version
    assert [r.kind for r in scan_imports(source, "pkg/mod.py", package="pkg")][-3:] == ["eager"] * 3
    assert refs[2].names == ("sibling",)


def test_relative_import_in_the_main_file_is_an_error(tmp_path: Path) -> None:
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text("from . import helpers\n")
    report = verify(folder, robots=1, duration=30, run=False)
    assert _errors(report, "imports") == [
        "main.py: relative import . in a top-level script; use an absolute import (the main "
        "file is not part of a package)"
    ]


def test_unknown_rps_module_fails(tmp_path: Path) -> None:
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text("import rps.utilities.barrier_certificates2\n")  # V1 only
    report = verify(folder, robots=1, duration=30, run=False)
    (message,) = _errors(report, "imports")
    assert message.startswith(
        "main.py:1 imports rps.utilities.barrier_certificates2, which rps 2.1.0 does not have"
    )


def test_bundled_module_using_file_is_warned(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    (repo / "datapkg").mkdir(parents=True)
    (repo / "datapkg" / "__init__.py").write_text(
        "from pathlib import Path\nTABLE = Path(__file__).parent / 'table.npy'\n"
    )
    (repo / "main.py").write_text("import datapkg\n")
    build_bundle(repo / "main.py", tmp_path / "upload", robots=1, duration=30)
    report = verify(tmp_path / "upload", run=False)
    assert report.ok
    (warning,) = _warnings(report, "imports")
    assert warning.startswith(
        "datapkg/__init__.py uses __file__: bundled in datapkg.py it is "
        "'datapkg/__init__.py [bundled in datapkg.py]', not a path on the server"
    )


def test_json_report_and_long_declaration(tmp_path: Path) -> None:
    import json

    folder = _upload(tmp_path, "cvxpy_import")
    out = tmp_path / "report.json"
    code = preflight.main(
        [str(folder), "--robots", "1", "--duration", "40", "--static-only", "--json", str(out)]
    )
    assert code == 1
    data = json.loads(out.read_text())
    assert data["ok"] is False
    levels = {(f["level"], f["check"]) for f in data["findings"]}
    assert ("error", "imports") in levels
    # a declaration past the 900 s experiment limit (e.g. an old manifest's) is warned about;
    # on the command line it is refused (test_a_bad_verify_argument_is_refused_before_the_run)
    report = verify(folder, robots=1, duration=1200, run=False)
    assert ("warning", "declared") in {(f.level, f.check) for f in report.findings}


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seed", "-4"], "--seed -4: must be an integer >= 0"),
        (["--repeat", "0"], "--repeat 0: must be an integer >= 1"),
        (["--timeout", "nan"], "--timeout nan: must be a number of seconds > 0"),
        (["--timeout", "-1"], "--timeout -1: must be a number of seconds > 0"),
        (["--robots", "21"], "--robots 21: the Robotarium runs 1 to 20 robots"),
        (["--duration", "1200"], "--duration 1200: must be a number of seconds in (0, 900]"),
        (["--duration", "nan"], "--duration nan: must be a number of seconds in (0, 900]"),
        (["--rps", "no/such/rps"], "--rps no/such/rps: no rps package there"),
        (["--rps", ".", "--static-only"], "--rps needs a run: drop --static-only"),
    ],
)
def test_a_bad_verify_argument_is_refused_before_the_run(
    tmp_path: Path, capsys, monkeypatch, extra, message
) -> None:
    folder = _upload(tmp_path, "good")
    ran = []
    monkeypatch.setattr(preflight, "verify", lambda *a, **k: ran.append(a))
    if "." in extra:  # an rps checkout that exists, for the --static-only case
        (tmp_path / "rps").mkdir()
        (tmp_path / "rps" / "robotarium.py").write_text("")
        extra = [str(tmp_path) if e == "." else e for e in extra]
    code = preflight.main([str(folder), "--robots", "2", "--duration", "40", *extra])
    captured = capsys.readouterr()
    assert code == 2 and not ran and captured.out == ""
    assert captured.err.startswith(f"verify: error: {message}"), captured.err
    assert captured.err.count("\n") == 1
    assert preflight.main([str(tmp_path / "missing"), "--robots", "2"]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_verify_of_an_empty_folder_or_a_file_says_why_before_the_run(tmp_path: Path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("")
    assert preflight.main([str(empty), "--robots", "2"]) == 2
    assert capsys.readouterr().err == (
        f"verify: error: {empty}: no .py file in it (the upload needs its main file); give the "
        f"upload folder (python -m rps_shim bundle main.py --out {empty})\n"
    )
    assert preflight.main([str(empty / "notes.txt"), "--robots", "2"]) == 2
    assert capsys.readouterr().err == (
        f"verify: error: {empty / 'notes.txt'}: a file, not a folder; give the upload folder "
        "(python -m rps_shim bundle)\n"
    )


def test_user_seeding_of_the_shim_is_ignored(tmp_path: Path) -> None:
    seeding = "try:\n    import rps_shim\n\n    rps_shim.seed(5)\nexcept ImportError:\n    pass\n"
    source = (CASES / "good.py").read_text().replace("N = 2\n", "N = 2\n" + seeding)
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "main.py").write_text(source)
    report = verify(folder, robots=2, duration=40, seed=0)
    assert report.ok, report.text()
    assert report.run["ignored_seed"] == [{"file": "main.py", "line": 17}]  # rps_shim.seed(5)
    (warning,) = _warnings(report, "run")
    assert warning.startswith("main.py:17 calls rps_shim.seed(): ignored in the preflight")


@given(
    left=st.sampled_from(["sys.version_info", "sys.version_info[:2]", "sys.version_info[:1]"]),
    op=st.sampled_from(["<", "<=", ">", ">=", "==", "!="]),
    literal=st.lists(st.integers(2, 4) | st.integers(8, 14), min_size=1, max_size=2),
    negate=st.booleans(),
)
def test_version_tests_are_decided_as_the_interpreter_decides_them(left, op, literal, negate):
    # Judged for the running interpreter's (major, minor), the static verdict must equal what
    # evaluating the test here gives, whatever the micro version.
    import ast as ast_module
    import sys

    from rps_shim._deploy_imports import _version_test

    text = f"{'not ' if negate else ''}{left} {op} {tuple(literal)!r}"
    verdict = _version_test(ast_module.parse(text, mode="eval").body, sys.version_info[:2])
    assert verdict == eval(text, {"sys": sys})


# ---------------------------------------------------------------------------------------------
# --rps: the same run on the unmodified rps 2.1.0
# ---------------------------------------------------------------------------------------------


def test_rps_run_uses_the_real_simulator(tmp_path: Path, rps_checkout: Path, capsys) -> None:
    folder = _upload(tmp_path, "good")
    code = preflight.main(
        [str(folder), "--robots", "2", "--duration", "40", "--seed", "0", "--rps",
         str(rps_checkout)]
    )  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    # the child imported rps from the checkout, not the shim through the alias
    report = verify(folder, robots=2, duration=40, seed=0, rps=rps_checkout)
    assert report.rps_run["simulator"] == "rps"
    assert Path(report.rps_run["rps_file"]) == (rps_checkout / "rps").resolve()
    assert report.stats["rps"]["version"] == "2.1.0"  # the checkout's setup.py
    # good.py: 40 experiment steps -> 39 gaps between them, on both simulators
    assert report.stats["iterations_timed"] == 39
    assert report.stats["rps"]["iterations_timed"] == 39
    assert report.stats["rps"]["experiment_steps"] == 40
    checks = {(f.level, f.check) for f in report.findings}
    assert {("ok", "rps:run"), ("ok", "rps:debug"), ("ok", "rps:timing"), ("ok", "verdicts")} <= (
        checks
    )
    assert "rps 2.1.0" in text and "> 33 ms" in text  # the side-by-side timing table


def test_rps_run_reports_a_verdict_the_shim_does_not_see(
    tmp_path: Path, rps_checkout: Path
) -> None:
    # disagree.py collides only where `import rps` is the real simulator
    report = verify(_upload(tmp_path, "disagree"), robots=2, duration=40, seed=0, rps=rps_checkout)
    assert "real rps: False" in report.run["stdout"]
    assert "real rps: True" in report.rps_run["stdout"]
    assert report.stats["verdict"] == "clean" and report.stats["rps"]["verdict"] == "errors"
    (error,) = _errors(report)
    assert error.startswith("debug() reported ") and "too close" in error
    assert [f.check for f in report.errors] == ["rps:debug"]
    (warning,) = _warnings(report, "verdicts")
    assert warning.startswith("the debug() verdicts differ (shim: No errors or warnings")
    assert "Errors detected, your script will NOT run on the Robotarium!" in warning


def test_rps_path_without_rps_fails_naming_the_path(tmp_path: Path) -> None:
    empty = tmp_path / "not-rps"
    empty.mkdir()
    report = verify(_upload(tmp_path, "good"), robots=2, duration=40, seed=0, rps=empty)
    assert _errors(report) == [
        f"--rps {empty}: no rps package there (expected {empty / 'rps' / 'robotarium.py'}); "
        "pass the folder that holds rps/, e.g. a clone of "
        "github.com/robotarium/robotarium_python_simulator at commit b23069e (rps 2.1.0)"
    ]
