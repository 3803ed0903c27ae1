"""``rps_shim bundle``: flat upload files that keep the same import lines working.

The fixture ``deploy_cases/pkgcase`` is a main file with a local package ``fixpkg`` that has a
subpackage (``fixpkg.sub.heavy`` imports matplotlib and uses relative imports upward). Bundles are
imported in fresh subprocesses so that this process's ``sys.modules`` stays clean.
"""

from __future__ import annotations

import ast
import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rps_shim import bundle
from rps_shim.bundle import (
    MANIFEST_NAME,
    BundleError,
    build_bundle,
    find_local_imports,
    read_bundle_modules,
)

CASES = Path(__file__).parent / "deploy_cases"
PKGCASE = CASES / "pkgcase"


def _run_python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``code`` with -I (no PYTHONPATH, no repo on sys.path) and cwd first on the path."""
    prelude = "import sys; sys.path.insert(0, '.');\n"
    return subprocess.run(
        [sys.executable, "-I", "-c", prelude + textwrap.dedent(code)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.fixture
def upload(tmp_path: Path) -> Path:
    out = tmp_path / "upload"
    build_bundle(PKGCASE / "main.py", out, duration=40.0)
    return out


def test_upload_set_is_flat_and_main_is_byte_identical(upload: Path) -> None:
    names = sorted(p.name for p in upload.iterdir())
    assert names == [MANIFEST_NAME, "fixpkg.py", "main.py"]  # no folders, no rps_shim
    assert all(p.is_file() for p in upload.iterdir())
    assert (upload / "main.py").read_bytes() == (PKGCASE / "main.py").read_bytes()


def test_manifest_lists_files_hashes_main_robots_duration(upload: Path) -> None:
    manifest = json.loads((upload / MANIFEST_NAME).read_text())
    assert manifest["main"] == "main.py"
    assert manifest["number_of_robots"] == 2  # number_of_robots=N with N = 2 in the fixture
    assert manifest["declared_duration"] == 40.0
    for entry in manifest["upload"]:
        data = (upload / entry["name"]).read_bytes()
        assert entry["sha256"] == hashlib.sha256(data).hexdigest()
        assert entry["bytes"] == len(data)
    modules = {e["name"]: e.get("modules") for e in manifest["upload"]}["fixpkg.py"]
    assert sorted(modules) == [
        "fixpkg",
        "fixpkg.core",
        "fixpkg.errors",
        "fixpkg.sub",
        "fixpkg.sub.heavy",
    ]
    original = (PKGCASE / "fixpkg" / "sub" / "heavy.py").read_bytes()
    assert modules["fixpkg.sub.heavy"] == hashlib.sha256(original).hexdigest()
    assert manifest["skipped"] == ["fixpkg/notes.txt"]


def test_same_input_gives_same_bytes(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    build_bundle(PKGCASE / "main.py", a, duration=40.0)
    build_bundle(PKGCASE / "main.py", b, duration=40.0)
    for path in sorted(a.iterdir()):
        assert path.read_bytes() == (b / path.name).read_bytes(), path.name
    build_bundle(PKGCASE / "main.py", a, duration=40.0)  # rebuilding in place: same bytes
    for path in sorted(a.iterdir()):
        assert path.read_bytes() == (b / path.name).read_bytes(), path.name


def test_bytes_do_not_depend_on_where_the_repository_lives(tmp_path: Path) -> None:
    import shutil

    first, second = tmp_path / "a" / "repo", tmp_path / "b" / "c" / "other"
    shutil.copytree(PKGCASE, first)
    shutil.copytree(PKGCASE, second)
    build_bundle(first / "main.py", tmp_path / "out1", duration=40.0)
    build_bundle(second / "main.py", tmp_path / "out2", duration=40.0)
    for path in sorted((tmp_path / "out1").iterdir()):
        assert path.read_bytes() == (tmp_path / "out2" / path.name).read_bytes(), path.name


def test_same_import_lines_work_lazily_with_package_semantics(upload: Path) -> None:
    proc = _run_python(
        """
        import sys
        import fixpkg
        # only what fixpkg/__init__.py imports has run: no subpackage, no matplotlib
        assert "fixpkg.sub.heavy" not in sys.modules and "matplotlib" not in sys.modules
        assert sorted(m for m in sys.modules if m.startswith("fixpkg")) == [
            "fixpkg", "fixpkg.core", "fixpkg.errors"], sorted(sys.modules)
        assert fixpkg.__name__ == "fixpkg" and fixpkg.__package__ == "fixpkg"
        assert fixpkg.__path__ == [] and fixpkg.__all__ == ["FixError", "core"]
        import fixpkg.errors
        from fixpkg.sub.heavy import fail, speed
        import fixpkg.sub.heavy as heavy
        assert "matplotlib" in sys.modules
        assert heavy.__package__ == "fixpkg.sub" and heavy.__name__ == "fixpkg.sub.heavy"
        assert fixpkg.errors.FixError is fixpkg.FixError and speed() == 0.05
        assert fixpkg.sub.heavy is heavy
        import inspect
        assert "raised in fixpkg.sub.heavy" in inspect.getsource(fail)
        print("OK")
        """,
        upload,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "OK"


def test_tracebacks_name_the_original_file_and_show_its_line(upload: Path) -> None:
    proc = _run_python("from fixpkg.sub.heavy import fail\nfail()\n", upload)
    assert proc.returncode == 1
    # line 18 of deploy_cases/pkgcase/fixpkg/sub/heavy.py is the raise
    assert 'File "fixpkg/sub/heavy.py [bundled in fixpkg.py]", line 18, in fail' in proc.stderr
    assert 'raise FixError("raised in fixpkg.sub.heavy")' in proc.stderr  # the source line
    assert "fixpkg.errors.FixError: raised in fixpkg.sub.heavy" in proc.stderr


def test_bundle_runs_under_python_3_10_syntax(upload: Path) -> None:
    source = (upload / "fixpkg.py").read_text()
    ast.parse(source, feature_version=(3, 10))
    modules = read_bundle_modules(source)
    assert modules is not None
    for name, (_, rel, text) in modules.items():
        assert text == (PKGCASE / rel).read_text(), name  # sources embedded exactly


def test_rps_shim_fallback_is_optional_and_never_bundled(tmp_path: Path) -> None:
    packages, plain = find_local_imports(PKGCASE / "main.py", PKGCASE)
    assert list(packages) == ["fixpkg"] and plain == []
    root = Path(__file__).resolve().parents[2]
    script = tmp_path / "script.py"
    script.write_text("import rps_shim\n")  # unguarded: the server has no rps_shim
    with pytest.raises(BundleError, match=r"script.py:1 imports rps_shim outside a try/except"):
        find_local_imports(script, root)
    script.write_text("def f():\n    import rps_shim\n")  # only if called: a warning
    notes: list[str] = []
    assert find_local_imports(script, root, notes) == ({}, [])
    assert notes == [
        "script.py:2 imports rps_shim inside a function, outside a try/except ImportError "
        "block: that code must never run on the server, which has no rps_shim"
    ]


def test_walk_is_transitive_through_local_plain_modules(tmp_path: Path) -> None:
    (tmp_path / "pkg_a").mkdir()
    (tmp_path / "pkg_a" / "__init__.py").write_text("import helper_b\n")
    (tmp_path / "helper_b.py").write_text("from pkg_c import X\n")
    (tmp_path / "pkg_c").mkdir()
    (tmp_path / "pkg_c" / "__init__.py").write_text("X = 1\n")
    (tmp_path / "main.py").write_text("def f():\n    import pkg_a\n")
    packages, plain = find_local_imports(tmp_path / "main.py", tmp_path)
    assert list(packages) == ["pkg_a", "pkg_c"] and plain == ["helper_b"]
    out = tmp_path / "out"
    build_bundle(tmp_path / "main.py", out)
    proc = _run_python("import pkg_a, pkg_c; print(pkg_c.X)", out)
    assert proc.stdout.strip() == "1", proc.stderr


def test_refuses_to_overwrite_unknown_files(tmp_path: Path) -> None:
    out = tmp_path / "upload"
    out.mkdir()
    (out / "precious.npy").write_bytes(b"x")
    with pytest.raises(BundleError, match=r"precious.npy"):
        build_bundle(PKGCASE / "main.py", out)
    assert (out / "precious.npy").read_bytes() == b"x"


def test_include_rejects_types_the_robotarium_refuses(tmp_path: Path) -> None:
    extra = tmp_path / "gains.json"
    extra.write_text("{}")
    with pytest.raises(BundleError, match=r"does not accept \.json"):
        build_bundle(PKGCASE / "main.py", tmp_path / "upload", include=(extra,))


def test_cli_writes_the_set_and_reports_the_main_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "upload"
    code = bundle.main([str(PKGCASE / "main.py"), "--out", str(out), "--robots", "2"])
    assert code == 0
    text = capsys.readouterr().out
    assert "main file: main.py" in text and "fixpkg.py, main.py" in text
    assert bundle.main([str(tmp_path / "missing.py"), "--out", str(out)]) == 2  # a usage error


@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=200))
def test_source_literal_round_trips(text: str) -> None:
    literal = bundle._literal(text)
    assert ast.literal_eval(literal) == text


@pytest.mark.parametrize(
    "text",
    ['ends with a quote"', 'three """ quotes', "back\\slash\\", "crlf\r\n", "tab\tand \\n"],
)
def test_source_literal_edge_cases(text: str) -> None:
    assert ast.literal_eval(bundle._literal(text)) == text


def test_robot_count_inference() -> None:
    infer = bundle.infer_robot_count
    assert infer("r = Robotarium(number_of_robots=4)") == 4
    assert infer("N = 3\nr = robotarium.Robotarium(number_of_robots=N)") == 3
    assert infer("r = Robotarium(number_of_robots=params.n)") is None  # not static
    assert infer("a = Robotarium(number_of_robots=1)\nb = Robotarium(number_of_robots=2)") is None


def test_bundle_of_main_py_keeps_import_stl_cbf_light(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "upload"
    manifest = build_bundle(root / "main.py", out, robots=5, duration=90.0)
    assert [f["name"] for f in manifest["upload"]] == ["main.py", "stl_cbf.py"]
    proc = _run_python(
        """
        import sys
        import stl_cbf
        import stl_cbf.errors
        heavy = {"matplotlib", "cvxpy", "clarabel", "rps", "rps_shim"} & set(sys.modules)
        print(sorted(heavy))
        """,
        out,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"  # CONTRACTS: import stl_cbf loads none of these


def test_a_main_file_outside_the_repository_still_gets_stl_cbf(tmp_path: Path) -> None:
    # review finding 17: /tmp/x/myscen.py importing stl_cbf was bundled without stl_cbf.py (and
    # verify then said to bundle it). The package now comes from this repository.
    main = tmp_path / "myscen.py"
    main.write_text("import stl_cbf\nfrom stl_cbf.errors import FilterError\n", encoding="utf-8")
    manifest = build_bundle(main, tmp_path / "up", robots=1, duration=12.0)
    names = [entry["name"] for entry in manifest["upload"]]
    assert names == ["myscen.py", "stl_cbf.py"]
    modules = manifest["upload"][1]["modules"]
    assert "stl_cbf" in modules and "stl_cbf.errors" in modules
    local = tmp_path / "local"  # a folder with its own stl_cbf/ keeps using that one
    (local / "stl_cbf").mkdir(parents=True)
    (local / "stl_cbf" / "__init__.py").write_text("X = 1\n", encoding="utf-8")
    (local / "main.py").write_text("import stl_cbf\n", encoding="utf-8")
    manifest = build_bundle(local / "main.py", tmp_path / "up2", robots=1, duration=12.0)
    assert list(manifest["upload"][1]["modules"]) == ["stl_cbf"]
