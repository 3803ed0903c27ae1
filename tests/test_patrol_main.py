"""patrol.py headless end to end in the shim, and its one-line errors (exit status 2)."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import pytest

from experiments.config import load_config
from stl_cbf.patrol.parameters import PatrolParameters
from stl_cbf.patrol.record import PatrolRecord

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def patrol():
    spec = importlib.util.spec_from_file_location("patrol_script", ROOT / "patrol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_headless_run_satisfies_every_spec(patrol, tmp_path, capsys):
    out = tmp_path / "run.npy"
    assert patrol.main(["--headless", "--seed", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Initializing 4 robots" in printed  # rps 2.1.0's initialization phase ran
    assert "No errors or warnings in your simulation!" in printed
    assert "spec satisfied by 4/4" in printed
    record = PatrolRecord.load(out)
    v = record.verdicts()
    assert v["spec_ok"] and v["h_ok"] and v["no_events"]


def test_four_robots_keep_the_defaults_and_more_take_the_patrol_ten_settings(patrol):
    # up to 4 robots: PatrolParameters' defaults, those of the four-robot campaign (patrol.toml)
    four = patrol.parameters(patrol.parse_args(["--headless", "--seed", "3"]), 4)
    assert four == PatrolParameters(instance_seed=3, show_figure=False, sim_in_real_time=False)
    assert four == load_config("patrol").trial.parameters(env_seed=3)
    # above 4: exactly the [trial] of patrol_ten.toml (its n_robots = 10 aside), the grid planner
    for n in (5, 10):
        args = patrol.parse_args(["--headless", "--robots", str(n), "--seed", "3"])
        ten = load_config("patrol_ten").trial.parameters(env_seed=3)
        assert patrol.parameters(args, n) == dataclasses.replace(ten, n_robots=n)
    assert patrol.parameters(args, 10).coordination == "grid"


def test_robots_constant_is_the_count_without_arguments(patrol, monkeypatch):
    # the Robotarium passes no arguments: an upload of 10 robots sets ROBOTS = 10 (docs/patrol.md)
    source = (ROOT / "patrol.py").read_text("utf-8")
    assert "\nROBOTS = 4\n" in source  # the line the docs' sed command edits
    assert patrol.parse_args([]).robots == 4
    monkeypatch.setattr(patrol, "ROBOTS", 10)
    args = patrol.parse_args([])
    assert args.robots == 10
    assert patrol.parameters(args, args.robots).coordination == "grid"


def test_ten_robots_run_with_the_grid_planner(patrol, tmp_path, capsys):
    # instance seed 1: a development seed (docs/patrol.md "Development")
    out = tmp_path / "ten.npy"
    argv = ["--headless", "--skip-init", "--robots", "10", "--seed", "1", "--out", str(out)]
    assert patrol.main(argv) == 0
    assert "Patrol seed 1, 10 robots: spec satisfied by " in capsys.readouterr().out
    record = PatrolRecord.load(out)
    ten = load_config("patrol_ten").trial.parameters(env_seed=1)
    assert record.metadata["params"] == dataclasses.replace(ten, skip_initialization=True).to_dict()
    assert record.n_robots == 10 and record.verdicts()["no_events"]


def test_a_file_of_more_than_four_robots_takes_the_crowded_settings(patrol, tmp_path, monkeypatch):
    # the file's robot count decides, not --robots' default 4: five robots of the shipped file
    text = (ROOT / "experiments" / "instances" / "patrol_four.toml").read_text("utf-8")
    fifth = (
        "\n[[robots]]\nstart = [0.0, -0.8, 1.5708]\nA = [0.5, -0.6, 0.12]\nB = [-0.5, 0.6, 0.12]\n"
        "window_A = [0.0, 20.0]\nwindow_B = [20.0, 40.0]\n"
    )
    path = tmp_path / "five.toml"
    path.write_text(text + fifth, encoding="utf-8")
    seen = {}

    def capture(args, params, instance, attempt):
        seen["params"], seen["n"] = params, instance.n_robots
        return 0

    monkeypatch.setattr(patrol, "experiment", capture)
    assert patrol.main(["--headless", "--instance", str(path)]) == 0
    assert seen["n"] == 5 and seen["params"].n_robots == 5
    assert seen["params"].coordination == "grid" and seen["params"].strict_separation


def test_the_shipped_instance_file_runs(patrol, tmp_path, capsys):
    instance = ROOT / "experiments" / "instances" / "patrol_four.toml"
    out = tmp_path / "file.npy"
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
        patrol.main(["--headless", "--instance", str(path), "--out", str(tmp_path / "x.npy")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert "Error:" not in err  # main.py-style: no class names
    assert not (tmp_path / "x.npy").exists()


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--robots", "11"], "'11': give an integer in [1, 10]"),
        (["--seed", "-1"], "'-1': give an integer >= 0, e.g. --seed 3"),
        (["--instance", ""], "'': give the path of a TOML instance file"),
        (
            ["--seed", "7", "--instance", "experiments/instances/patrol_four.toml"],
            "--seed 7 is the seed of a generated instance; "
            "experiments/instances/patrol_four.toml gives its own starts and regions: drop --seed",
        ),
        (["--out", "/no/such/x.npy"], "folder /no/such does not exist; create it first"),
        (["--out", ""], "'' is empty: give a file name, e.g. run.npy"),
        (
            ["--robots", "3", "--instance", "experiments/instances/patrol_four.toml"],
            "--robots 3 is for generated instances; experiments/instances/patrol_four.toml "
            "gives its own robots (its [[robots]] tables): drop --robots",
        ),
    ],
)
def test_bad_arguments_exit_2(patrol, argv, words, capsys):
    assert patrol.main(["--headless", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


def test_seed_and_robots_have_help(patrol, capsys):
    assert patrol.main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--seed SEED instance seed of a generated instance" in text
    assert "--robots ROBOTS robots of a generated instance, in [1, 10] (default 4)" in text


def test_default_record_is_npy_and_ignored_by_git(patrol):
    # .npy is one of the output types the Robotarium returns (docs/deploy.md)
    assert patrol.DEFAULT_OUT == "patrol_trial.npy"
    assert "patrol_trial.npy" in (ROOT / ".gitignore").read_text("utf-8").split()


def shipped_with(old: str, new: str, tmp_path: Path) -> Path:
    text = (ROOT / "experiments" / "instances" / "patrol_four.toml").read_text("utf-8")
    assert old in text
    path = tmp_path / "four.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        (
            "start = [1.2, 0.6, 3.14159]",
            "start = [-1.1, -0.6, 0.0]",
            ": robots[0] and robots[1] start 0.1 m apart, closer than the robots' separation "
            "0.3 m; move their starts apart",
        ),
        (
            "start = [1.2, 0.6, 3.14159]",
            "start = [-1.2, -0.6, 0.0]",
            ": robots[0] and robots[1] start 0 m apart",
        ),
        (
            "start = [-1.2, -0.6, 0.0]",
            "start = [0.05, 0.0, 0.0]",
            ": robots[0]: start [0.05, 0.0] is inside keep-out disc 0 [0.0, 0.0, 0.2]; move the "
            "start or the disc",
        ),
        (
            'spec = "F[0,20](in_A) & F[20,40](in_B) & G[0,40](!keep_out & arena)"',
            'spec = "F[0,1e9](in_A)"',
            ": robots[0]: spec 'F[0,1e9](in_A)' has horizon 1e+09 s, longer than the 600 s a "
            "trial may last; shorten its time intervals",
        ),
    ],
)
def test_bad_shipped_variants_exit_2_before_the_robotarium(
    patrol, tmp_path, capsys, old, new, words
):
    path = shipped_with(old, new, tmp_path)
    out = tmp_path / "x.npy"
    assert patrol.main(["--headless", "--instance", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith(f"patrol.py: error: {path}{words}")
    assert len(err.splitlines()) == 1
    assert "Initializing" not in captured.out and not out.exists()


def test_a_spec_longer_than_the_others_runs_the_longest_horizon(patrol, tmp_path, capsys):
    # robot 0 patrols for 60 s, the others' specs end at 40 s: the trial lasts 60 s
    path = shipped_with("G[0,40](", "G[0,60](", tmp_path)
    out = tmp_path / "long.npy"
    assert (
        patrol.main(["--headless", "--skip-init", "--instance", str(path), "--out", str(out)]) == 0
    )
    assert "spec satisfied by 4/4" in capsys.readouterr().out
    assert len(PatrolRecord.load(out)) == 1818  # round(60 / 0.033)


def test_a_non_utf8_instance_names_the_file_and_line(patrol, tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b"# ok\n# caf\xe9\n")
    assert patrol.main(["--headless", "--instance", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"patrol.py: error: {path}: not UTF-8 text (byte 0xe9 on line 2); TOML files must be "
        "UTF-8: save the file as UTF-8"
    )


def test_an_unexpected_error_is_one_line_with_its_class(patrol, tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(patrol, "feasible_instance", broken)
    assert patrol.main(["--headless", "--out", str(tmp_path / "x.npy")]) == 1
    assert capsys.readouterr().err.strip() == (
        "patrol.py: error: ZeroDivisionError: division by zero (rerun with --traceback for the "
        "full trace)"
    )


def test_seed_takes_every_campaign_instance_seed(patrol):
    # trial 3 of patrol campaign seed 14 has instance seed 3083407493 > 2**31 - 1
    assert patrol.parse_args(["--seed", "3083407493"]).seed == 3083407493
    assert patrol.parse_args([]).seed == 0


def test_an_instance_file_with_a_utf8_bom_is_read(patrol, tmp_path):
    shipped = ROOT / "experiments" / "instances" / "patrol_four.toml"
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + shipped.read_bytes())
    assert patrol.load_instance(str(path)) == patrol.load_instance(str(shipped))


def test_a_file_run_reports_its_file_and_one_robot(patrol, tmp_path, capsys):
    path = tmp_path / "one.toml"
    path.write_text(
        "arena_margin = 0.1\n[[robots]]\nstart = [-1.0, 0.0, 0.0]\nA = [0.0, 0.5, 0.1]\n"
        "B = [1.0, 0.0, 0.1]\nwindow_A = [0.0, 10.0]\nwindow_B = [10.0, 20.0]\n",
        encoding="utf-8",
    )
    out = tmp_path / "one.npy"
    assert patrol.main(["--headless", "--instance", str(path), "--out", str(out)]) == 0
    last = capsys.readouterr().out.splitlines()[-1]  # above it: the simulator's own lines
    assert last.startswith(f"Patrol {path}, 1 robot: spec satisfied by 1/1 ")


def test_no_replan_switches_the_grid_re_planner_off_too(patrol):
    # --no-replan with 10 robots: patrol_ten's replan_grid = true would need replan = true
    args = patrol.parse_args(["--headless", "--robots", "10", "--no-replan"])
    params = patrol.parameters(args, 10)
    assert params.replan is False and params.replan_grid is False
    assert params.coordination == "grid"  # the rest of the crowded settings stay
    assert patrol.CROWDED["replan_grid"] is True  # (not changed in place)


def test_ci_preflight_bundles_ten_robots_as_the_docs_upload_does(patrol):
    # docs/patrol.md "Upload": a copy with ROBOTS = 10 by this sed command, bundled with
    # --robots 10; .ci/robotarium_preflight runs the same and verifies it on the shim and rps
    sed = "sed 's/^ROBOTS = 4$/ROBOTS = 10/' patrol.py"
    assert sed in (ROOT / "docs" / "patrol.md").read_text("utf-8")
    ci = (ROOT / ".ci" / "robotarium_preflight").read_text("utf-8")
    assert sed in ci and "--robots 10 --duration 180" in ci
    ten = ci[ci.index("--robots 10 --duration 180") :]
    assert '-m rps_shim verify "$PATROL10_OUT"' in ten and '--rps "$RPS"' in ten
    # deploy.md: a venv of requirements-robotarium.txt alone has no vermin, which verify needs
    deploy = (ROOT / "docs" / "deploy.md").read_text("utf-8")
    assert 'pip install -r requirements-robotarium.txt "vermin>=1.6"' in deploy
