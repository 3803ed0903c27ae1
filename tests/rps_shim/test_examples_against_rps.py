"""The 19 official rps 2.1.0 example scripts, unchanged, on the shim and on the real rps.

Each script runs twice in a scratch folder, seed 1 for both: ``python -m rps_shim run SCRIPT
--headless --seed 1`` (the shim) and ``rps_example_driver.py SCRIPT 1`` (rps 2.1.0 with
``random``/``np.random`` seeded, real time off, the same headless matplotlib backend). Both must
exit 0 and print one ``debug()`` verdict of the same class (will run / will NOT run). The
shim's runner seeds rps's own streams (``rps_shim.seed_like_rps``) and draws from them in rps's
order, but wherever the two simulators compute differently (the barrier certificates' exact vs
1e-2 QP answers, hence the initialization's paths), the draws drift apart, so trajectories are
not compared here; the step-level cross-checks are in test_against_rps.py.

The distance-sensor example has no time limit: it ends when robot 0 reaches its goal. It skips
the initialization and solves its QP as rps does, so at the same seed both simulators draw the
same sensor noise and drive the same run: at seed 1 both finish after the same number of steps;
at seed 13 rps boxes robot 0 in with obstacles it inferred from outlier readings and never ends
(the example's own behaviour: its QP turns infeasible, it commands zero, and a robot standing
still keeps adding phantom obstacles), and so does the shim.

Both runs stop after ``RPS_SHIM_EXAMPLE_STEPS`` experiment steps through ``RPS_SHIM_MAX_STEPS``,
which the shim's runner and the rps driver honour alike (the verdict then covers the
initialization and those steps). ``0`` runs every script to its own end: the default in CI
(``CI`` or ``HYPOTHESIS_PROFILE=ci`` set; all 19 end at seed 1, ~4 CPU min in all); elsewhere the
default is 150 steps.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DRIVER = Path(__file__).with_name("rps_example_driver.py")
_IN_CI = bool(os.environ.get("CI")) or os.environ.get("HYPOTHESIS_PROFILE") == "ci"
STEPS = int(os.environ.get("RPS_SHIM_EXAMPLE_STEPS", "0" if _IN_CI else "150"))

# rps 2.1.0's examples/ (robotarium_python_simulator b23069e): every script that builds a
# Robotarium (uni_ekf.py is the EKF class ekf_experiment.py imports as rps.examples...).
EXAMPLES = [
    "barrier_certificates/si_barriers.py",
    "barrier_certificates/uni_barriers.py",
    "consensus/consensus.py",
    "consensus/consensus_fewer_errors.py",
    "data_saving/leader_follower_save_data.py",
    "formation_control/formation_control.py",
    "go_to_goal/go_to_point_si.py",
    "go_to_goal/go_to_point_uni.py",
    "go_to_goal/go_to_pose_clf.py",
    "go_to_goal/go_to_pose_hybrid.py",
    "leader_follower/leader_follower.py",
    "plotting/barriers_with_plotting.py",
    "plotting/dead_reckoning_with_plotting.py",
    "plotting/go_to_pose_with_plotting.py",
    "plotting/leader_follower_with_plotting.py",
    "sensors/distance_sensor_avoidance.py",
    "sensors/sensor_readings.py",
    "state_estimation/dead_reckoning/dead_reckoning.py",
    "state_estimation/extended_kalman_filter/ekf_experiment.py",
]

VERDICTS = {
    "No errors or warnings in your simulation!  Your script will run on the Robotarium!": "run",
    "No hard errors detected, your script will run on the Robotarium!": "run",
    "Errors detected, your script will NOT run on the Robotarium!": "not run",
}


def verdicts(stdout: str) -> list[str]:
    """The class of every debug() verdict line printed, in order."""
    return [VERDICTS[line] for line in stdout.splitlines() if line in VERDICTS]


def run(
    command: list[str], cwd: Path, pythonpath: str, steps: int = STEPS
) -> subprocess.CompletedProcess:
    env = {
        "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
        "PYTHONPATH": pythonpath,
        "PYTHONHASHSEED": "0",
        "MPLBACKEND": "Agg",
    }
    if "HOME" in os.environ:  # matplotlib's font cache: built once, not in every scratch folder
        env["HOME"] = os.environ["HOME"]
    if steps:
        env["RPS_SHIM_MAX_STEPS"] = str(steps)
    return subprocess.run(
        [sys.executable, *command], cwd=cwd, env=env, capture_output=True, text=True, timeout=1800
    )


def test_the_reference_has_exactly_these_examples(rps_root):
    found = sorted(
        str(p.relative_to(rps_root / "rps" / "examples"))
        for p in (rps_root / "rps" / "examples").rglob("*.py")
        if p.name not in ("__init__.py", "uni_ekf.py")
    )
    assert found == EXAMPLES


@pytest.mark.parametrize("example", EXAMPLES)
def test_example_reaches_the_same_verdict_on_the_shim_and_on_rps(example, rps_root, tmp_path):
    script = rps_root / "rps" / "examples" / example
    outcomes = {}
    for name, command, pythonpath in [
        ("shim", ["-m", "rps_shim", "run", str(script), "--headless", "--seed", "1"], str(ROOT)),
        ("rps", [str(DRIVER), str(script), "1"], f"{rps_root}{os.pathsep}{ROOT}"),
    ]:
        folder = tmp_path / name
        folder.mkdir()
        done = run(command, folder, pythonpath)
        assert done.returncode == 0, f"{name}: exit {done.returncode}\n{done.stderr[-3000:]}"
        assert re.search(
            r"^Your simulation took approximately \d+\.\d\d real seconds", done.stdout, re.M
        ), f"{name}: no debug() report\n{done.stdout[-2000:]}"
        outcomes[name] = verdicts(done.stdout)
    assert len(outcomes["shim"]) == 1, outcomes
    assert outcomes["shim"] == outcomes["rps"], outcomes


def _both(script: Path, seed: int, rps_root: Path, tmp_path: Path, steps: int) -> dict:
    """stdout and stderr of the shim's and rps's run of script at seed (steps: limit, 0: none)."""
    outputs = {}
    for name, command, pythonpath in [
        ("shim", ["-m", "rps_shim", "run", str(script), "--headless", "--seed", str(seed)], ROOT),
        ("rps", [str(DRIVER), str(script), str(seed)], f"{rps_root}{os.pathsep}{ROOT}"),
    ]:
        folder = tmp_path / f"{name}-{seed}"
        folder.mkdir()
        done = run(command, folder, str(pythonpath), steps)
        assert done.returncode == 0, f"{name}: exit {done.returncode}\n{done.stderr[-3000:]}"
        outputs[name] = done
    return outputs


def test_distance_sensor_example_runs_as_rps_at_the_same_seed(rps_root, tmp_path):
    """Seed 1, no step limit: both finish, with the same verdict after the same simulated time
    (rps at seed 1: 70.65 s, 2141 steps; the same noise, so the same run). Seed 13: rps never
    finishes (robot 0 boxed in; measured still running after 15000 steps, 495 simulated s) and
    neither does the shim: both are still running at 4000 steps (132 s), where rps's runs at the
    seeds 1-19 it finishes end within 66.7-111.4 s."""
    script = rps_root / "rps" / "examples" / "sensors" / "distance_sensor_avoidance.py"
    report = re.compile(r"^Your simulation took approximately (\d+\.\d\d) real seconds", re.M)

    finished = _both(script, 1, rps_root, tmp_path, steps=0)
    times = {name: report.findall(done.stdout) for name, done in finished.items()}
    assert times["shim"] == times["rps"] == ["70.65"], times
    assert verdicts(finished["shim"].stdout) == verdicts(finished["rps"].stdout) == ["run"]

    boxed_in = _both(script, 13, rps_root, tmp_path, steps=4000)
    assert "stopped after 4000 experiment steps" in boxed_in["shim"].stderr
    assert "driver: stopped after 4000 experiment steps" in boxed_in["rps"].stderr
    for done in boxed_in.values():  # the infeasible QP that keeps robot 0 standing
        assert "obstacle_barrier_certificate: QP failed" in done.stderr
