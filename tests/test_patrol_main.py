"""patrol.py headless end to end in the shim, and its one-line errors (exit status 2)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from stl_cbf.patrol.record import PatrolRecord

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def patrol():
    spec = importlib.util.spec_from_file_location("patrol_script", ROOT / "patrol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_headless_run_satisfies_every_spec(patrol, tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert patrol.main(["--headless", "--seed", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Initializing 4 robots" in printed  # rps 2.1.0's initialization phase ran
    assert "No errors or warnings in your simulation!" in printed
    assert "spec satisfied by 4/4" in printed
    record = PatrolRecord.load(out)
    v = record.verdicts()
    assert v["spec_ok"] and v["h_ok"] and v["no_events"]


def test_the_shipped_instance_file_runs(patrol, tmp_path, capsys):
    instance = ROOT / "experiments" / "instances" / "patrol_four.toml"
    out = tmp_path / "file.npz"
    assert (
        patrol.main(["--headless", "--skip-init", "--instance", str(instance), "--out", str(out)])
        == 0
    )
    assert "spec satisfied by 4/4" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("robots = [", "not valid TOML"),
        (
            "keep_out = []\n[[robots]]\nstart = [0, 0, 0]\nA = [1, 0, 0.1]\nB = [-1, 0, 0.1]\n"
            'window_A = [0, 10]\nwindow_B = [10, 20]\nspec = "F[0,10](in_Q)"\n',
            "does not parse",
        ),
        (
            "[[robots]]\nstart = [-1.3, 0, 0]\nA = [1.3, 0, 0.1]\nB = [1.3, 0.5, 0.1]\n"
            "window_A = [0, 2]\nwindow_B = [2, 4]\n",
            "no demonstration",
        ),
    ],
)
def test_bad_instances_exit_2_with_one_line(patrol, tmp_path, capsys, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    assert (
        patrol.main(["--headless", "--instance", str(path), "--out", str(tmp_path / "x.npz")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize(
    "argv", [["--robots", "11"], ["--seed", "-1"], ["--out", "/no/such/x.npz"]]
)
def test_bad_arguments_exit_2(patrol, argv, capsys):
    assert patrol.main(["--headless", *argv]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
