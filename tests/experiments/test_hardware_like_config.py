"""The ``[hardware_like]`` campaign section: validation, round trip, records, resume refusal.

Absent, nothing changes (results key, config.json, records); present, every trial runs under the
shim's hardware-like mode with exactly those parameters, which the results key, campaign.json and
each record hold, so a resume or a folder of records with another section is refused.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.config import ConfigError, load_config
from experiments.layout import CampaignLayout, Expectation
from experiments.runner import CampaignError, run_campaign
from rps_shim.hardware_like import HardwareLikeParams
from stl_cbf.maze.record import TrialRecord
from tests.experiments.helpers import quick_config

TWO = ["campaign.trials=2", "trial.duration=0.5"]


def test_absent_section_leaves_key_and_config_unchanged():
    config = quick_config()
    assert config.hardware_like is None
    assert set(config.results_key()) == {"seed", "trial"}
    assert "hardware_like" not in config.to_dict()
    assert load_config("paper_fig3").hardware_like is None


def test_section_round_trip_fills_the_defaults_by_name():
    config = quick_config("hardware_like.latency_steps=2", "hardware_like.position_noise=0.003")
    want = HardwareLikeParams(latency_steps=2, position_noise=0.003).as_dict()
    assert dict(config.hardware_like) == want
    assert config.results_key()["hardware_like"] == want
    assert config.to_dict()["hardware_like"] == want
    assert json.loads(json.dumps(config.results_key()))["hardware_like"] == want
    # one key given: every other parameter at its documented default
    empty = quick_config("hardware_like.seed=3")
    assert dict(empty.hardware_like) == {**HardwareLikeParams().as_dict(), "seed": 3}


def test_shipped_config_is_the_paper_campaign_under_the_documented_defaults():
    config = load_config("hardware_like")
    paper = load_config("paper_fig3")
    assert dict(config.hardware_like) == HardwareLikeParams().as_dict()
    assert config.results_key()["trial"] == paper.results_key()["trial"]
    assert config.campaign.trials == 145 and config.campaign.seed == 12


def test_reach_config_is_the_reach_variant_at_the_documented_defaults():
    from experiments.robust_margin import compensation_overrides

    config = load_config("hardware_like_reach")
    base = load_config("hardware_like")
    assert dict(config.hardware_like) == dict(base.hardware_like)
    assert (config.campaign.trials, config.campaign.seed) == (145, 12)
    want = compensation_overrides(HardwareLikeParams(), "reach")  # Eq. (H6): 0.020482 m
    got = config.trial.parameters(env_seed=0)
    for name, value in want.items():
        assert getattr(got, name) == pytest.approx(value, abs=5e-5), name


def test_clear_config_is_the_clear_variant_at_the_documented_defaults():
    from experiments.robust_margin import compensation_overrides

    config = load_config("hardware_like_clear")
    reach = load_config("hardware_like_reach")
    assert dict(config.hardware_like) == dict(reach.hardware_like)
    assert (config.campaign.trials, config.campaign.seed) == (145, 12)
    want = compensation_overrides(HardwareLikeParams(), "clear")
    assert want["clearance_radius"] == want["hold_radius"]
    got = config.trial.parameters(env_seed=0)
    for name, value in want.items():
        assert getattr(got, name) == pytest.approx(value, abs=5e-5), name
    assert got.clearance_tubes and not got.clearance_planner


def test_turn_config_is_the_turnplan_variant_at_the_documented_defaults():
    from experiments.robust_margin import compensation_overrides

    config = load_config("hardware_like_turn")
    clear = load_config("hardware_like_clear")
    assert dict(config.hardware_like) == dict(clear.hardware_like)
    assert (config.campaign.trials, config.campaign.seed) == (145, 12)
    want = compensation_overrides(HardwareLikeParams(), "turnplan")
    got = config.trial.parameters(env_seed=0)
    for name, value in want.items():
        assert getattr(got, name) == pytest.approx(value, abs=5e-5), name
    assert got.slow_creep and got.turning_hold and got.clearance_planner


@pytest.mark.parametrize(
    ("override", "fragments"),
    [
        (
            "hardware_like.latency=2",
            ["--set hardware_like.latency:", "unknown key 'latency'", "latency_steps"],
        ),
        ("hardware_like.latency_steps=1.5", ["latency_steps", "1.5", "whole steps"]),
        ("hardware_like.latency_steps=99", ["latency_steps = 99", "[0, 30]"]),
        ("hardware_like.position_noise=-0.001", ["position_noise", "-0.001", ">= 0"]),
        ("hardware_like.time_constant=fast", ["time_constant", "'fast'", "number"]),
        ("hardware_like.wheel_speed_limit=0", ["wheel_speed_limit = 0", "> 0"]),
        ("hardware_like.seed=-1", ["seed", "-1"]),
        # a robot that cannot move: every wheel command below the dead zone
        ("hardware_like.wheel_dead_zone=20", ["wheel_dead_zone = 20", "< wheel_speed_limit"]),
        ("hardware_like.wheel_speed_limit=20", ["wheel_speed_limit = 20", "<= 12.5"]),
        ("hardware_like.dead_zone_omega=0.5", ["dead_zone_omega = 0.5", "<= 0.3"]),
    ],
)
def test_bad_section_names_the_key_and_the_value(override, fragments):
    with pytest.raises(ConfigError) as err:
        quick_config(override)
    for fragment in fragments:
        assert fragment in str(err.value), (fragment, str(err.value))


def test_records_carry_the_section_and_a_resume_with_another_is_refused(tmp_path):
    config = quick_config(*TWO, "hardware_like.latency_steps=2")
    report = run_campaign(config, out=tmp_path, workers=1, progress=False)
    assert report.ran == 2
    saved = json.loads((tmp_path / "campaign.json").read_text())["results_key"]
    assert saved["hardware_like"] == dict(config.hardware_like)
    layout = CampaignLayout(tmp_path)
    record = TrialRecord.load(layout.record_path(0))
    assert record.metadata["hardware_like"] == dict(config.hardware_like)
    with pytest.raises(CampaignError, match=r"hardware_like\.latency_steps: 2 -> 1"):
        run_campaign(quick_config(*TWO, "hardware_like.latency_steps=1"), out=tmp_path,
                     workers=1, progress=False)  # fmt: skip
    with pytest.raises(CampaignError, match="hardware_like"):
        run_campaign(quick_config(*TWO), out=tmp_path, workers=1, progress=False)
    # without campaign.json the records themselves say which section made them
    other = Expectation.from_results_key(quick_config(*TWO).results_key())
    assert "[hardware_like]" in layout.check_record(0, other)
    assert layout.check_record(0, Expectation.from_results_key(config.results_key())) is None


def test_section_changes_the_trial_and_is_reproducible(tmp_path):
    ideal = quick_config(*TWO)
    noisy = quick_config(*TWO, "hardware_like.position_noise=0.01")
    run_campaign(ideal, out=tmp_path / "ideal", workers=1, progress=False)
    run_campaign(noisy, out=tmp_path / "a", workers=1, progress=False)
    run_campaign(noisy, out=tmp_path / "b", workers=1, progress=False)

    def poses(folder):
        return TrialRecord.load(CampaignLayout(folder).record_path(1)).poses

    assert np.array_equal(poses(tmp_path / "a"), poses(tmp_path / "b"))  # seeded by sim_seed
    assert not np.array_equal(poses(tmp_path / "a"), poses(tmp_path / "ideal"))
    assert (
        "hardware_like"
        not in TrialRecord.load(CampaignLayout(tmp_path / "ideal").record_path(1)).metadata
    )
