"""The command line: usage and config errors give exit code 2 and name the key; listings."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.__main__ import main


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        (
            ["campaign.trials=-1"],
            "error: --set campaign.trials = -1: must be an integer in [1, 1000000]",
        ),
        (["trial.duration=fast"], "error: --set trial.duration = 'fast': wrong type"),
        (["trial.nosuch=1"], "error: --set trial.nosuch: unknown key 'nosuch'"),
    ],
)
def test_run_with_a_bad_override_exits_2_naming_the_key(overrides, fragment, capsys, tmp_path):
    args = ["run", "quick", "--out", str(tmp_path / "c")]
    for text in overrides:
        args += ["--set", text]
    assert main(args) == 2
    assert fragment in capsys.readouterr().err
    assert not (tmp_path / "c").exists()  # nothing was started


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--workers", "0"], "--workers 0: must be an integer in [1, 1024]"),
        (["--workers", "5000"], "--workers 5000: must be an integer in [1, 1024]"),
        (["--dask-timeout", "nan"], "--dask-timeout nan: must be a number of seconds in (0, 3600]"),
    ],
)
def test_run_with_a_bad_option_exits_2_and_creates_nothing(args, fragment, capsys, tmp_path):
    assert main(["run", "quick", "--out", str(tmp_path / "c"), *args]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {fragment}\n"
    assert not (tmp_path / "c").exists()


def _shipped() -> list[str]:
    """Every config file in experiments/configs, by name (what `configs` must list)."""
    folder = Path(__file__).resolve().parents[2] / "experiments" / "configs"
    return sorted(p.stem for p in folder.glob("*.toml"))


def test_run_with_a_missing_config_exits_2(capsys):
    assert main(["run", "no_such_config"]) == 2
    err = capsys.readouterr().err
    shipped = ", ".join(_shipped())
    assert "paper_fig3" in shipped
    assert f"shipped configs: {shipped}\n" in err


def test_configs_lists_what_each_reproduces(capsys):
    assert main(["configs"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in out]
    assert names == _shipped()
    assert {"paper_fig3", "paper_literal", "quick", "guarantee", "hardware_like"} <= set(names)
    fig3 = out[names.index("paper_fig3")]
    assert "145 trials" in fig3 and "Figure 3" in fig3


def test_keys_lists_campaign_and_trial_keys(capsys):
    assert main(["keys"]) == 0
    out = capsys.readouterr().out
    keys = ("[campaign]", "trials:", "[trial]", "duration:", "obstacle_speed:", "[plot]")
    for key in (*keys, "[hardware_like]", "latency_steps:"):
        assert key in out


def test_plot_of_a_missing_directory_exits_2(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope")]) == 2
    assert "not a campaign folder" in capsys.readouterr().err
