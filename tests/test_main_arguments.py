"""main.py's argument checks that tie to the rest of the tools: the one experiment length limit
(``stl_cbf.maze.parameters.MAX_DURATION``) and ``--basing-time`` only where it is used."""

from __future__ import annotations

import importlib

import pytest

from stl_cbf.maze.parameters import MAX_DURATION


@pytest.fixture(scope="module")
def main_module():
    import rps_shim

    module = importlib.import_module("main")
    yield module
    rps_shim.uninstall_rps_alias()


def test_the_experiment_length_limit_is_one_constant_used_everywhere(main_module):
    # 900 s: "each experiment may take up to 15 minutes (900 seconds)" (Robotarium user guide).
    from experiments.config import TRIAL_LIMITS
    from rps_shim.bundle import max_duration

    assert MAX_DURATION == 900.0
    assert main_module.MAX_DURATION is MAX_DURATION
    assert max_duration() == MAX_DURATION
    assert TRIAL_LIMITS["duration"][0] == TRIAL_LIMITS["basing_time"][0] == MAX_DURATION
    assert main_module.parse_args(["--duration", "900"]).duration == 900.0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "901"], "--duration: 901 s: give a time limit in (0, 900] s"),
        (["--basing-time", "901", "--basing", "at_time"], "<= 900 s"),
        (
            ["--basing", "never", "--basing-time", "20"],
            "--basing-time: 20 s is used only with --basing at_time (got --basing never); "
            "add --basing at_time or drop --basing-time",
        ),
        (["--basing-time", "20"], "(got --basing on_goal)"),
    ],
)
def test_arguments_past_the_limit_or_without_effect_are_refused(main_module, capsys, argv, message):
    assert main_module.main(["--headless", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # refused before anything ran
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("main.py: error: argument ")
    assert message in lines[0]


def test_basing_time_with_at_time_and_the_default_are_kept(main_module):
    assert main_module.parse_args(["--basing", "at_time", "--basing-time", "12"]).basing_time == 12
    args = main_module.parse_args(["--basing", "never"])
    assert args.basing_time == main_module.DEFAULTS.basing_time


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("", "argument --out: '' is empty: give a file name, e.g. --out run.npy"),
        (" ", "argument --out: ' ' is empty: give a file name, e.g. --out run.npy"),
        (".", "argument --out: . is a folder: give a file name, e.g. ./run.npy"),
        (
            "{tmp}/new/",
            "argument --out: {tmp}/new/ is a folder: give a file name, e.g. {tmp}/new/run.npy",
        ),
        ("{tmp}/new/.", "is a folder: give a file name, e.g. {tmp}/new/./run.npy"),
        (
            "{tmp}/afile/x.npy",
            "{tmp}/afile/x.npy: {tmp}/afile is a file, not a folder; save the record in a folder",
        ),
        ("{tmp}/afile/y/x.npy", "{tmp}/afile is a file, not a folder"),
        ("{tmp}/no/x.npy", "{tmp}/no/x.npy: folder {tmp}/no does not exist; create it first"),
    ],
)
def test_an_out_path_that_cannot_be_a_record_file_is_refused_before_the_run(
    main_module, capsys, tmp_path, out, message
):
    (tmp_path / "afile").write_text("")
    out, message = out.format(tmp=tmp_path), message.format(tmp=tmp_path)
    assert main_module.main(["--headless", "--duration", "1", "--out", out]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # refused before the trial ran, not after it
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("main.py: error: argument --out: ")
    assert message in lines[0]


def test_main_and_patrol_check_their_record_path_with_one_function(tmp_path):
    # the two scripts refuse the same paths with the same words (stl_cbf.record_path)
    import argparse

    import main
    import patrol

    (tmp_path / "afile").write_text("")
    for bad in ("", str(tmp_path), f"{tmp_path}/afile/x.npy", f"{tmp_path}/no/x.npy"):
        messages = []
        for script in (main, patrol):
            with pytest.raises(argparse.ArgumentTypeError) as info:
                script._out(bad)
            messages.append(str(info.value).replace("e.g. --out run.npy", "e.g. run.npy"))
        assert messages[0] == messages[1]
