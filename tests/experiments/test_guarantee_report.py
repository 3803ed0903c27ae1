"""The counterexample campaign's report (experiments/guarantee_report.py) on tiny real campaigns."""

from __future__ import annotations

import re

import pytest

from experiments import guarantee_report
from experiments.config import load_config
from experiments.runner import run_campaign

STAGE_OFF = ["trial.held_step=false", "trial.trackable_switch=false"]
STAGE_OFF += ["trial.obstacles_keep_clear=false"]


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """guarantee-on-0.2 with 3 trials, guarantee-off-0.2 with 2 (2 s each); no other speed."""
    root = tmp_path_factory.mktemp("guarantee")
    short = ["trial.duration=2.0", "campaign.seed=14003"]
    on = load_config("guarantee", [*short, "campaign.trials=3"])
    off = load_config("guarantee", [*short, "campaign.trials=2", *STAGE_OFF])
    run_campaign(on, out=root / "guarantee-on-0.2", workers=1, progress=False)
    run_campaign(off, out=root / "guarantee-off-0.2", workers=1, progress=False)
    return root


def _row(text: str, label: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_the_report_counts_the_trials_and_bounds_them(campaigns):
    text = guarantee_report.report(campaigns)
    pooled = _row(text, "pooled")
    # trials on, h < 0, OA <= 0: 3 short trials of the stage, none violating
    assert pooled[:5] == ["pooled", "14000–14003", "3", "0", "0"]
    # exact one-sided 95% Clopper-Pearson bound for 0 of 3: 1 - 0.05 ** (1 / 3) = 0.6316
    assert pooled[5] == "6.32e-01"
    # 2 s trials reach no goal (a goal is metres away at <= 0.2 m/s): 0 on, 0 off, equal on the
    # 2 trials both ran
    assert pooled[9] == "0/3 (0.00 %)" and pooled[10] == "2"
    assert pooled[11] == "0/2 (0.00 %)" and pooled[12] == "+0 of 2 (+0.00 pp)"
    # a speed without folders is a row of zero trials
    assert _row(text, "0.05")[2] == "0" and _row(text, "0.05")[10] == "0"
    held = _row(text.split("Stage counts")[1], "0.2")[1].split(" / ")
    assert sum(int(x) for x in held) > 0  # every step of the stage's trials is counted


def test_write_replaces_only_the_campaign_block(campaigns, tmp_path):
    page = tmp_path / "page.md"
    page.write_text("before\n<!-- BEGIN campaign -->\nold\n<!-- END campaign -->\nafter\n")
    guarantee_report.write_block(page, "new\n")
    assert (
        page.read_text() == "before\n<!-- BEGIN campaign -->\nnew\n<!-- END campaign -->\nafter\n"
    )
    page.write_text("no markers\n")
    with pytest.raises(
        ValueError, match=re.escape("no <!-- BEGIN campaign --> ... <!-- END campaign -->")
    ):
        guarantee_report.write_block(page, "new\n")


def test_a_missing_campaigns_folder_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        guarantee_report.main(["--campaigns", str(tmp_path / "none")])
    assert exit_info.value.code == 2
    assert "no such folder" in capsys.readouterr().err
