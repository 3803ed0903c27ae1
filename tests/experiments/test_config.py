"""Configs: shipped files validate; unknown keys, wrong types, impossible values name the key."""

from __future__ import annotations

import dataclasses

import pytest

from experiments.config import (
    CONFIG_DIR,
    ConfigError,
    config_from_dict,
    load_config,
    parse_override,
    trial_field_hints,
)

BASE = {"campaign": {"name": "t", "reproduces": "a test", "trials": 3, "seed": 5}}


def _doc(**sections):
    doc = {k: dict(v) for k, v in BASE.items()}
    for name, table in sections.items():
        doc.setdefault(name, {}).update(table)
    return doc


@pytest.mark.parametrize(
    "name",
    ["quick", "paper_fig3", "paper_literal", "stress", "hardware_like", "patrol", "guarantee"],
)
def test_shipped_configs_validate_and_say_what_they_reproduce(name):
    config = load_config(name)
    assert config.campaign.name == name
    assert config.campaign.reproduces.strip()
    assert dataclasses.is_dataclass(config) and config.__dataclass_params__.frozen


def test_shipped_trial_counts_match_the_issue():
    # The paper's Figure 3 has 145 simulation trials; the stress config 1000 (issue 5).
    assert load_config("paper_fig3").campaign.trials == 145
    assert load_config("stress").campaign.trials == 1000
    assert load_config("quick").campaign.trials <= 8


def test_stress_obstacles_are_faster_than_the_paper():
    paper = load_config("paper_fig3").trial.parameters(env_seed=0)
    stress = load_config("stress").trial.parameters(env_seed=0)
    assert stress.obstacle_speed > paper.obstacle_speed


def test_every_shipped_config_file_is_covered():
    assert {p.stem for p in CONFIG_DIR.glob("*.toml")} == {
        "quick",
        "paper_fig3",
        "paper_literal",
        "stress",
        "hardware_like",
        "hardware_like_reach",
        "hardware_like_clear",
        "hardware_like_turn",
        "patrol",
        "patrol_ten",
        "guarantee",
    }


@pytest.mark.parametrize(
    ("doc", "fragments"),
    [
        (_doc(campaign={"trails": 3}), ["[campaign]", "unknown key 'trails'", "trials"]),
        (_doc(trial={"durration": 3.0}), ["[trial]", "unknown key 'durration'", "duration"]),
        (_doc(plot={"colour": "red"}), ["[plot]", "unknown key 'colour'"]),
        ({**_doc(), "extra": {"a": 1}}, ["unknown section [extra]"]),
    ],
)
def test_unknown_keys_are_errors_naming_the_key(doc, fragments):
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc, source="x.toml")
    for fragment in fragments:
        assert fragment in str(info.value)


@pytest.mark.parametrize(
    ("doc", "fragments"),
    [
        (_doc(campaign={"trials": "many"}), ["[campaign] trials", "'many'", "an integer"]),
        (_doc(campaign={"trials": 2.5}), ["[campaign] trials", "an integer"]),
        (_doc(campaign={"trials": True}), ["[campaign] trials", "an integer"]),  # bool is not int
        (_doc(trial={"duration": "long"}), ["[trial] duration", "'long'", "a number"]),
        (_doc(trial={"skip_initialization": 1}), ["[trial] skip_initialization", "true or false"]),
        (_doc(plot={"formats": "png"}), ["[plot] formats", "a list"]),
        (_doc(plot={"formats": [1]}), ["[plot] formats[0]", "a string"]),
    ],
)
def test_wrong_types_are_errors_naming_the_key(doc, fragments):
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc, source="x.toml")
    for fragment in fragments:
        assert fragment in str(info.value)


@pytest.mark.parametrize(
    ("doc", "fragments"),
    [
        (_doc(campaign={"trials": -1}), ["[campaign] trials = -1", "[1, 1000000]"]),
        (_doc(campaign={"trials": 0}), ["[campaign] trials = 0", "[1, 1000000]"]),
        (_doc(campaign={"seed": -3}), ["[campaign] seed = -3", "[0, 2**63 - 1]"]),
        (_doc(campaign={"name": "../etc"}), ["[campaign] name", "letters"]),
        (_doc(plot={"zoom": 0.0}), ["[plot] zoom = 0.0", "> 0"]),
        (_doc(plot={"formats": ["jpg"]}), ["[plot] formats", '"png"']),
        (_doc(animation={"fps": 0}), ["[animation] fps = 0", "[1, 60]"]),
        # TrialParameters' own validation, re-raised naming the section and the given values:
        (_doc(trial={"duration": -2.0}), ["[trial]", "duration = -2.0", "> 0"]),
        (_doc(trial={"obstacle_speed": 0.5}), ["[trial]", "obstacle_speed", "0.2"]),
        (_doc(trial={"filter_backend": "gurobi"}), ["[trial]", "filter_backend", "closed_form"]),
    ],
)
def test_impossible_values_are_errors_naming_key_and_range(doc, fragments):
    with pytest.raises(ConfigError) as info:
        config_from_dict(doc, source="x.toml")
    for fragment in fragments:
        assert fragment in str(info.value)


def test_missing_required_key_and_section():
    with pytest.raises(ConfigError, match="missing key 'trials'"):
        config_from_dict({"campaign": {"name": "t", "reproduces": "r"}})
    with pytest.raises(ConfigError, match=r"missing section \[campaign\]"):
        config_from_dict({"trial": {}})


@pytest.mark.parametrize("key", ["env_seed", "show_figure", "sim_in_real_time"])
def test_runner_owned_trial_fields_are_rejected(key):
    with pytest.raises(ConfigError, match=f"key '{key}' cannot be set"):
        config_from_dict(_doc(trial={key: 1}))


def test_trial_keys_are_the_fields_of_trial_parameters():
    from stl_cbf.maze.trial import TrialParameters

    names = {f.name for f in dataclasses.fields(TrialParameters)}
    assert set(trial_field_hints()) == names - {"env_seed", "show_figure", "sim_in_real_time"}


def test_trial_section_builds_headless_parameters_with_the_env_seed():
    config = config_from_dict(_doc(trial={"duration": 4}))  # an integer is a valid float
    params = config.trial.parameters(env_seed=123)
    assert params.duration == 4.0 and isinstance(params.duration, float)
    assert params.env_seed == 123
    assert params.show_figure is False and params.sim_in_real_time is False


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("campaign.trials=10", ("campaign", "trials", 10)),
        ("trial.duration=2.5", ("trial", "duration", 2.5)),
        ("trial.filter_backend=cvxopt", ("trial", "filter_backend", "cvxopt")),  # bare word
        ('trial.filter_backend="qp"', ("trial", "filter_backend", "qp")),
        ('plot.formats=["png"]', ("plot", "formats", ["png"])),
        ("trial.wheel_limit=false", ("trial", "wheel_limit", False)),
    ],
)
def test_parse_override_reads_toml_values(text, expected):
    assert parse_override(text) == expected


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("trials=10", "expected section.key=value"),
        ("campaign.trials", "expected section.key=value"),
        ("nosuch.trials=1", "unknown section 'nosuch'"),
        ("campaign.trials=[1,", "is not TOML"),
    ],
)
def test_parse_override_errors(text, fragment):
    with pytest.raises(ConfigError, match=fragment.replace("[", r"\[")):
        parse_override(text)


def test_overrides_apply_before_validation():
    config = load_config("quick", ["campaign.trials=2", "trial.duration=1.5"])
    assert config.campaign.trials == 2
    assert config.trial.parameters(env_seed=0).duration == 1.5
    assert config.overrides == ("campaign.trials=2", "trial.duration=1.5")
    with pytest.raises(ConfigError, match=r"^--set campaign.trials = -4: must be an integer"):
        load_config("quick", ["campaign.trials=-4"])
    with pytest.raises(ConfigError, match="unknown key 'speed'"):
        load_config("quick", ["trial.speed=1"])


def test_results_key_ignores_trial_count_and_drawing_options():
    a = load_config("quick")
    b = load_config("quick", ["campaign.trials=9", "plot.dpi=300", "campaign.name=other"])
    c = load_config("quick", ["trial.duration=3"])
    assert a.results_key() == b.results_key()
    assert a.results_key() != c.results_key()


def test_missing_config_file_lists_the_shipped_ones(tmp_path):
    with pytest.raises(ConfigError, match="quick"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "hardware_like.latency_steps=1.5",
            "--set hardware_like.latency_steps = 1.5: HardwareLikeParams.latency_steps must be an "
            "int (whole steps), got 1.5",
        ),
        ("hardware_like.nope=1", "--set hardware_like.nope: unknown key 'nope'; allowed keys"),
        ("campaign.nope=1", "--set campaign.nope: unknown key 'nope'; allowed keys"),
        ("trial.duration=1000", "--set trial.duration = 1000: larger than its limit 900"),
        ("trial.duration='x'", "--set trial.duration = 'x': wrong type str; expected a number"),
    ],
)
def test_a_bad_override_is_named_as_the_set_alone_not_the_shipped_file(override, message):
    with pytest.raises(ConfigError) as info:
        load_config("hardware_like", [override])
    text = str(info.value)
    assert text.startswith(message)
    assert "configs/hardware_like.toml" not in text and "dead_zone_omega" not in text.split(";")[0]


def test_a_bad_key_in_the_file_names_the_file_and_that_key_alone(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        '[campaign]\nname = "c"\nreproduces = "x"\ntrials = 1\n'
        "[hardware_like]\nlatency_steps = 1.5\nposition_noise = 0.01\n"
    )
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == (
        f"{path}: [hardware_like] latency_steps = 1.5: HardwareLikeParams.latency_steps must be "
        "an int (whole steps), got 1.5"
    )


def test_keys_lists_the_patrol_trial_keys():
    # docs/experiments.md: `python -m experiments keys` lists every key; the patrol's [trial]
    # keys are PatrolParameters' fields but the runner's own
    import dataclasses

    from experiments.config import describe_keys
    from experiments.patrol_campaign import RUNNER_OWNED
    from stl_cbf.patrol.parameters import PatrolParameters

    text = describe_keys()
    patrol = text[text.index('[trial] with scenario = "patrol"') :]
    for field in dataclasses.fields(PatrolParameters):
        assert (f"  {field.name}: default" in patrol) is (field.name not in RUNNER_OWNED)
