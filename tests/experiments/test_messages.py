"""One-line messages of the commands for paths and indices that cannot be used: each names the
bad value and the fix; a usage error exits 2."""

from __future__ import annotations

import shutil

import pytest

from experiments.__main__ import main
from experiments.layout import trial_name
from tests.experiments.helpers import TRIALS


def _one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert "Traceback" not in captured.err
    return lines[0]


@pytest.mark.parametrize("command", ["table", "plot", "still", "animate"])
def test_a_missing_campaign_folder_is_a_usage_error_exit_2(command, tmp_path, capsys):
    missing = tmp_path / "nope"
    assert main([command, str(missing)]) == 2
    assert _one_line_error(capsys) == (
        f"error: {missing}: not a campaign folder (no such directory); pass the folder "
        "`python -m experiments run` wrote (default campaigns/<name>)"
    )


def test_a_file_given_as_the_campaign_folder_is_named_a_file(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main(["table", str(afile)]) == 2
    assert f"error: {afile}: not a campaign folder (a file); pass the folder" in (
        _one_line_error(capsys)
    )


def test_plot_hardware_of_a_file_says_it_is_a_file_and_gives_a_folder(reference, tmp_path, capsys):
    afile = tmp_path / "run.npy"
    afile.write_text("")
    assert main(["plot", str(reference), "--hardware", str(afile), "--out", str(tmp_path)]) == 2
    assert _one_line_error(capsys) == (
        f"error: --hardware {afile}: a file, not a folder (e.g. {tmp_path}); give the folder "
        "holding the returned .npy files"
    )


@pytest.mark.parametrize("trial", [-1, TRIALS, 99])
def test_still_of_a_trial_outside_the_campaign_gives_the_valid_range(
    trial, reference, tmp_path, capsys
):
    out = tmp_path / "s.png"
    assert main(["still", str(reference), "--trial", str(trial), "--out", str(out)]) == 2
    assert _one_line_error(capsys) == (
        f"error: --trial {trial}: {reference} has trials 0..{TRIALS - 1}; give one of them"
    )
    assert not out.exists()


def test_the_bad_record_hint_names_the_config_and_overrides_of_the_campaign(
    reference, tmp_path, capsys
):
    import json

    campaign = tmp_path / "c"
    shutil.copytree(reference, campaign)
    (campaign / "trials" / f"{trial_name(1)}.npz").write_bytes(b"truncated")
    assert main(["table", str(campaign)]) == 1
    line = _one_line_error(capsys)
    overrides = json.loads((campaign / "config.json").read_text())["overrides"]
    assert overrides == ["trial.duration=1.0", f"campaign.trials={TRIALS}"]  # tests/helpers.py
    assert (
        f"(python -m experiments run quick --out {campaign} --set trial.duration=1.0 "
        f"--set campaign.trials={TRIALS}) to move them to quarantine/" in line
    )
