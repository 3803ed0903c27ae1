"""`python -m experiments run patrol`: the scenario dispatch, patrol records, table and figures."""

from __future__ import annotations

import json

import pytest

from experiments.__main__ import main as cli
from experiments.config import ConfigError, config_from_dict, load_config
from experiments.patrol_campaign import main as patrol_main
from experiments.runner import run_campaign
from experiments.summary import write_summary


def tiny(**trial):
    raw = {
        "campaign": {
            "name": "p",
            "scenario": "patrol",
            "reproduces": "test",
            "trials": 2,
            "seed": 1,
        },
        "trial": {"window_a": [0.0, 20.0], "window_b": [20.0, 24.0], "n_robots": 2, **trial},
    }
    return config_from_dict(raw)


def test_shipped_config_is_the_reported_one():
    config = load_config("patrol")
    assert config.campaign.scenario == "patrol" and config.campaign.trials >= 200
    assert config.campaign.seed == 14  # reported; 1 and 13 were development (docs/patrol.md)
    assert config.results_key()["trial"]["scenario"] == "patrol"


def test_ten_robot_config_is_a_reported_patrol_campaign():
    config = load_config("patrol_ten")
    assert config.campaign.scenario == "patrol" and config.campaign.trials >= 200
    assert config.campaign.seed == 21  # never used for tuning (docs/patrol.md)
    trial = config.results_key()["trial"]
    assert trial["n_robots"] == 10 and trial["coordination"] == "grid"
    assert trial["robot_alpha"] == 3.0 and trial["turn_rate"] == 2.0
    assert trial["strict_separation"] is True and trial["start_spacing"] == 0.5
    assert trial["replan_grid"] is True and trial["plan_requested_starts"] is True


@pytest.mark.parametrize(
    ("trial", "words"),
    [({"coordination": "joint"}, "coordination"), ({"start_spacing": -1}, "start_spacing")],
)
def test_bad_planner_keys_are_config_errors(trial, words):
    with pytest.raises(ConfigError, match=words):
        tiny(**trial)


def test_maze_configs_keep_their_results_key():
    key = load_config("quick").results_key()
    assert "scenario" not in key["trial"] and load_config("quick").campaign.scenario == "maze"


@pytest.mark.parametrize(
    ("trial", "words"),
    [
        ({"instance_seed": 3}, "set by the runner"),
        ({"speed": 1}, "unknown key 'speed'"),
        ({"n_robots": 12}, "n_robots"),
    ],
)
def test_bad_trial_keys_are_config_errors(trial, words):
    with pytest.raises(ConfigError, match=words):
        tiny(**trial)


def test_a_patrol_campaign_runs_resumes_and_draws(tmp_path, capsys):
    config = tiny()
    report = run_campaign(config, out=tmp_path / "c", workers=1, progress=False)
    assert report.ran == 2 and report.failures == 0
    summary = write_summary(tmp_path / "c")
    rows = {row["criterion"].split(":")[0]: row for row in summary.rows()}
    assert rows["all of the above"]["trials"] == 2
    assert "spec satisfied" in summary.markdown()
    saved = json.loads((tmp_path / "c" / "summary.json").read_text("utf-8"))
    assert len(saved["per_trial"]) == 2
    again = run_campaign(config, out=tmp_path / "c", workers=1, progress=False)
    assert again.ran == 0 and again.skipped == 2  # the patrol records pass the runner's check
    assert patrol_main(["figures", str(tmp_path / "c"), "--trial", "1", "--dpi", "50"]) == 0
    assert (tmp_path / "c" / "figures" / "patrol_trial_00001.png").stat().st_size > 0
    assert cli(["plot", str(tmp_path / "c"), "--out", str(tmp_path / "f")]) == 0  # the plot command
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == [
        "patrol_trial_00000.png",
        "patrol_trial_00001.png",
    ]
    capsys.readouterr()
    for dpi in ("0", "-5"):  # the range of plot.dpi
        assert patrol_main(["figures", str(tmp_path / "c"), "--trial", "0", "--dpi", dpi]) == 2
        assert (
            capsys.readouterr().err.strip() == f"error: --dpi {dpi}: give an integer in [50, 600]"
        )
    hardware = tmp_path / "hw"
    hardware.mkdir()
    assert cli(["plot", str(tmp_path / "c"), "--hardware", str(hardware)]) == 2
    assert "patrol campaigns are not supported by plot --hardware" in capsys.readouterr().err
    assert cli(["compare-runs", "--sim", str(tmp_path / "c")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: compare-runs: --sim {tmp_path / 'c'} is a patrol campaign; patrol campaigns "
        "are not supported by compare-runs (it compares maze records)"
    )
    toml = tmp_path / "p.toml"  # tiny() as a file: `run` resumes the finished campaign
    toml.write_text(
        '[campaign]\nname = "p"\nscenario = "patrol"\nreproduces = "test"\ntrials = 2\n'
        "seed = 1\n[trial]\nwindow_a = [0.0, 20.0]\nwindow_b = [20.0, 24.0]\nn_robots = 2\n",
        encoding="utf-8",
    )
    args = ["run", str(toml), "--out", str(tmp_path / "c"), "--no-progress", "--no-table"]
    assert cli(args) == 0
    err = capsys.readouterr().err
    assert "0 trials run (2 already done)" in err and "nothing simulated;" in err
    assert "nan" not in err
    for command in ("still", "animate"):  # maze pictures: refused, naming the patrol command
        assert cli([command, str(tmp_path / "c"), "--trial", "0"]) == 2
        assert capsys.readouterr().err.strip() == (
            f"error: {tmp_path / 'c'} is a patrol campaign; {command} draws maze campaigns "
            f"only: draw a patrol trial with python -m experiments.patrol_campaign figures "
            f"{tmp_path / 'c'} --trial 0"
        )


def test_a_bad_set_value_is_blamed_on_the_set_override():
    with pytest.raises(ConfigError, match=r"--set trial.replan_grid = 2: .*true or false"):
        load_config("patrol_ten", ["trial.replan_grid=2"])
    # replan_grid = true in the file, replan = false from --set: the override is named
    with pytest.raises(ConfigError, match=r"--set trial.replan = False: .*replan_grid"):
        load_config("patrol_ten", ["trial.replan=false"])
    with pytest.raises(ConfigError, match=r"^--set trial.bogus: unknown key"):
        load_config("patrol_ten", ["trial.bogus=1"])
