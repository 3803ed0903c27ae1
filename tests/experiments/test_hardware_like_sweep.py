"""experiments.hardware_like_sweep: the paper campaign's trials, ideal, under the mode, and with
the compensation switches.

Two trials per run keep it short; what is checked: the ideal run is the campaign's own trial
(bit-identical to experiments.worker.execute_trial with the same seeds), a hardware-like run is
the same trial with the ``[hardware_like]`` section's task field, a compensated run carries its
switches as trial parameters, the table counts are those of experiments.summary over the saved
records, and a rerun skips the finished trials and rewrites the same table.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments import hardware_like_sweep as sweep
from experiments.compare import result_digest
from experiments.runner import trial_seeds
from experiments.summary import summarize, trial_metrics
from experiments.worker import TrialTask, execute_trial
from rps_shim.hardware_like import HardwareLikeParams


def _load(path: Path):
    from stl_cbf.maze.record import TrialRecord

    return TrialRecord.load(path)


@pytest.mark.slow
def test_sweep_runs_records_and_table(tmp_path: Path) -> None:
    kwargs = {"noise": (0.002,), "latency": (1,), "variants": ("plain", "both"), "seed": 3}
    table = sweep.run_sweep(tmp_path, trials=2, workers=1, **kwargs)
    names = [run["name"] for run in table["runs"]]
    assert names == ["ideal", "noise2mm_latency1_plain", "noise2mm_latency1_both"]
    records = {n: [_load(tmp_path / "records" / n / f"trial_{k:04d}.npz") for k in range(2)]
               for n in names}  # fmt: skip
    level = {"position_noise": 0.002, "heading_noise": 0.02, "latency_steps": 1}
    section = tuple(sorted(HardwareLikeParams(**level).as_dict().items()))
    for k in range(2):
        env_seed, sim_seed = trial_seeds(3, k)
        for name, hw in (("ideal", None), ("noise2mm_latency1_plain", section)):
            direct = execute_trial(
                TrialTask(k, env_seed, sim_seed, sweep.TRIAL_OVERRIDES, hardware_like=hw)
            )
            path = tmp_path / f"direct_{k}.npz"
            path.write_bytes(direct.npz)
            assert result_digest(records[name][k]) == result_digest(_load(path))
        both = records["noise2mm_latency1_both"][k].metadata
        assert both["params"]["latency_predictor"] and both["params"]["robust_margin"]
        assert both["params"]["actuation_latency"] == 1
        assert both["hardware_like"] == dict(section)
    for run in table["runs"]:
        expected = summarize([trial_metrics(r, k) for k, r in enumerate(records[run["name"]])])
        rows = {row["key"]: row for row in expected.rows}
        for key, _ in sweep.PANELS:
            assert run["rows"][key] == rows[key]
    saved = json.loads((tmp_path / "sweep.json").read_text())
    mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "records").rglob("*.npz")}
    again = sweep.run_sweep(tmp_path, trials=2, workers=1, **kwargs)
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes  # nothing rerun
    assert json.loads(json.dumps(again)) == saved
    assert (tmp_path / "hardware_like_sweep.png").stat().st_size > 0
    assert "| noise2mm_latency1_both |" in (tmp_path / "sweep.md").read_text()


def test_bad_arguments(capsys) -> None:
    assert sweep.main(["--workers", "0"]) == 2
    assert "--workers 0: must be >= 1" in capsys.readouterr().err
    assert sweep.main(["--noise", "-0.001"]) == 2
    assert "each level must be finite and >= 0" in capsys.readouterr().err
    assert sweep.main(["--trials", "0", "--out", "/nonexistent/never"]) == 2
    assert "--trials 0: must be an int >= 1" in capsys.readouterr().err
    assert sweep.main(["--latency", "40", "--out", "/nonexistent/never"]) == 2
    assert "--latency [40]: each level must be in [0, 30]" in capsys.readouterr().err
    assert sweep.main(["--latency", "-1", "--out", "/nonexistent/never"]) == 2
    assert "--latency [-1]: each level must be in [0, 30]" in capsys.readouterr().err
    # --hw of a swept parameter would override every level under the levels' names
    for hw, option in (
        ("position_noise=0.002", "--noise"),
        ("heading_noise=0.02", "--noise"),
        ("latency_steps=2", "--latency"),
    ):
        assert sweep.main(["--hw", hw, "--out", "/nonexistent/never"]) == 2
        key, _, value = hw.partition("=")
        err = capsys.readouterr().err
        assert f"--hw {key}={float(value) if '.' in value else int(value)!r}" in err
        assert f"{key} is swept; set its levels with {option} instead" in err
    assert sweep.main(["--hw", "lag=1", "--out", "/nonexistent/never"]) == 2
    assert "unknown hardware-like parameter(s) ['lag']" in capsys.readouterr().err
    assert sweep.main(["--variants", "all", "--out", "/nonexistent/never"]) == 2
    assert "--variants 'all'" in capsys.readouterr().err


def test_fixed_parameters_join_every_level() -> None:
    names = sweep.levels((0.0, 0.001), (0, 1), {"time_constant": 0.0})
    assert names[0] == ("ideal", None)
    assert [n for n, _ in names[1:]] == [
        "noise0mm_latency0", "noise0mm_latency1", "noise1mm_latency0", "noise1mm_latency1"
    ]  # fmt: skip
    assert names[3][1] == {
        "position_noise": 0.001, "heading_noise": 0.01, "latency_steps": 0, "time_constant": 0.0
    }  # fmt: skip


def test_figure_title_names_the_fixed_parameters_that_differ_from_the_defaults() -> None:
    default = HardwareLikeParams().as_dict()
    assert sweep.fixed_description(default) == "lag τ = 0.1 s, other parameters at their defaults"
    changed = HardwareLikeParams(time_constant=0.0, wheel_dead_zone=0.5, seed=3).as_dict()
    assert sweep.fixed_description(changed) == (
        "lag τ = 0 s, seed = 3, wheel_dead_zone = 0.5, other parameters at their defaults"
    )
    # the swept ones are on the x axis, not in the title
    swept = HardwareLikeParams(position_noise=0.003, heading_noise=0.03, latency_steps=2)
    assert sweep.fixed_description(swept.as_dict()) == sweep.fixed_description(default)


def test_runs_are_the_ideal_shim_then_every_level_times_every_variant() -> None:
    out = sweep.runs((0.001,), (0, 2), None, ("plain", "predictor"))
    assert [(r["name"], r["variant"]) for r in out] == [
        ("ideal", "plain"),
        ("noise1mm_latency0_plain", "plain"),
        ("noise1mm_latency0_predictor", "predictor"),
        ("noise1mm_latency2_plain", "plain"),
        ("noise1mm_latency2_predictor", "predictor"),
    ]
    assert out[0]["hardware_like"] is None and out[0]["overrides"] == {}
    assert out[4]["overrides"] == {
        "actuation_latency": 2, "actuation_time_constant": 0.1, "latency_predictor": True
    }  # fmt: skip
    assert (
        out[4]["hardware_like"]
        == HardwareLikeParams(position_noise=0.001, heading_noise=0.01, latency_steps=2).as_dict()
    )
