"""The ablation command (experiments/ablation.py): variants, the table, and a tiny real run."""

from __future__ import annotations

import math

import pytest

from experiments import ablation


def test_every_addition_has_its_own_variant():
    from stl_cbf.maze.parameters import ADDITIONS, GUARANTEE, OFF_BY_DEFAULT

    names = [name for name, _, _ in ablation.variants()]
    today = [a for a in ADDITIONS if a not in OFF_BY_DEFAULT]
    assert names[:2] == ["paper_literal", "ours"]
    assert names[2 : 2 + len(today)] == [f"ours - {a}" for a in today]
    for name, config, overrides in ablation.variants()[2 : 2 + len(today)]:
        assert config == "paper_fig3" and overrides == [f"trial.{name[7:]}=false"]
    stage = [f"trial.{g}=true" for g in GUARANTEE]
    assert ablation.variants()[2 + len(today)] == ("ours + guarantee", "paper_fig3", stage)
    for (name, _, overrides), g in zip(
        ablation.variants()[3 + len(today) :], GUARANTEE, strict=True
    ):
        assert name == f"ours + guarantee - {g}" and f"trial.{g}=true" not in overrides


def test_paper_literal_config_is_every_addition_off():
    from experiments.config import load_config
    from stl_cbf.maze.parameters import TrialParameters

    literal = load_config("paper_literal").trial.parameters(env_seed=5)
    ours = load_config("paper_fig3").trial.parameters(env_seed=5)
    assert literal == TrialParameters.paper_literal(
        env_seed=5, skip_initialization=True, show_figure=False, sim_in_real_time=False
    )
    from stl_cbf.maze.parameters import OFF_BY_DEFAULT

    on = {name: value for name, value in ours.additions().items() if name not in OFF_BY_DEFAULT}
    assert all(on.values()) and not any(literal.additions().values())
    assert not any(ours.additions()[name] for name in OFF_BY_DEFAULT)  # guarantee.toml, hw


def test_the_report_seed_is_not_a_development_seed():
    assert ablation.REPORT_SEED not in ablation.DEVELOPMENT_SEEDS


def test_table_by_hand():
    row = ablation.VariantResult(
        name="ours",
        trials=4,
        counts={key: (4, 0.5272) for key, _ in ablation.COUNTED},
        worst_h=-1.5e-5,
        worst_oa=0.0123,
        collision_boundary=0,
        actuator=1,
        queries=(100, 7),
    )
    md = ablation.markdown([row], seed=0)
    assert "campaign seed 0 (a development seed: tuned on), 4 trials" in md
    assert (
        "| ours | 4/4 (0.527) | 4/4 (0.527) |" in md
        and "-1.50e-05 | 0.0123 | 0 | 1 | 100 (7) |" in md
    )
    header, rule = md.splitlines()[2:4]
    assert header.count("|") == rule.count("|")
    csv = ablation.to_csv([row], seed=12).splitlines()
    assert csv[0].startswith("variant,seed,trials,rho_ok_satisfied,rho_ok_upper_bound_95")
    assert csv[1].startswith("ours,12,4,4,0.527200")


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="--seed -1"):
        ablation.run_ablation(seed=-1)
    with pytest.raises(ValueError, match="--trials 0"):
        ablation.run_ablation(trials=0)
    with pytest.raises(ValueError, match="unknown"):
        ablation.run_ablation(trials=1, only=["ours - nothing"])


def test_a_tiny_ablation_runs_and_writes_its_tables(tmp_path):
    results = ablation.run_ablation(
        seed=12, trials=1, out=tmp_path, workers=1, progress=False, only=["paper_literal", "ours"]
    )
    assert [r.name for r in results] == ["paper_literal", "ours"]
    # the same maze in both variants; the paper's U (no wheel cap) gives actuator events
    assert results[0].actuator == 1 and results[1].actuator == 0
    assert all(r.trials == 1 and math.isfinite(r.worst_oa) for r in results)
    assert (tmp_path / "ablation.md").read_text().count("\n| ") == 3
    assert (tmp_path / "paper_literal" / "trials" / "trial_00000.npz").exists()
