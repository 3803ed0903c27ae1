"""Figure 3, the table, the animation and the still picture, all from saved records only."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from experiments.plotting import _runs, campaign_records, figure3, query_counts
from tests.experiments.helpers import ROOT, TRIALS

pytestmark = pytest.mark.slow

# Runs `python -m experiments ARGS` with the simulator and the trial loop made unimportable, then
# checks they were never imported: plotting must read saved results, never re-simulate.
NO_SIMULATOR = """
import sys

BLOCKED = ("rps_shim", "rps", "stl_cbf.maze.trial", "stl_cbf.maze.moving_obstacles")

class Block:
    def find_spec(self, name, path=None, target=None):
        if any(name == b or name.startswith(b + ".") for b in BLOCKED):
            raise ImportError(f"{name} is blocked in this test: plot must not simulate")
        return None

sys.meta_path.insert(0, Block())
from experiments.__main__ import main
rc = main(sys.argv[1:])
leaked = [m for m in sys.modules if any(m == b or m.startswith(b + ".") for b in BLOCKED)]
assert not leaked, leaked
sys.exit(rc)
"""


def _run_without_simulator(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", NO_SIMULATOR, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"},
    )


def test_runs_split_at_nan():
    t = np.arange(6.0)
    y = np.array([0.0, 1.0, np.nan, 3.0, 4.0, np.nan])
    runs = _runs(t, y)
    assert [r[:, 0].tolist() for r in runs] == [[0.0, 1.0], [3.0, 4.0]]
    assert _runs(t, np.full(6, np.nan)) == []


class _Record:
    """The three fields query_counts reads."""

    def __init__(self, rho, query, metadata):
        self.rho, self.query, self.metadata = np.array(rho), np.array(query), metadata


def test_held_counts_are_the_controllers_hold_queries_as_in_the_summary():
    # reachable_hold: the expert held (rho = 0) at the 2nd query, the record holds the reachable
    # hold tube's rho = 0.004 there; the controller counted 1 hold query, so 1 held (summary too)
    reachable = _Record([0.02, 0.004, 0.0], [True, True, False], {"counts": {"hold_queries": 1}})
    assert query_counts([reachable]) == (2, 1)
    # counts win over the recorded rho; without counts the recorded rho == 0 is the fallback
    plain = _Record([0.0, 0.03, 0.0], [True, True, True], {})
    assert query_counts([plain]) == (3, 2)
    assert query_counts([reachable, plain]) == (5, 3)


def test_figure3_has_the_six_panels_with_every_query_and_step(reference):
    import matplotlib.pyplot as plt

    records = campaign_records(reference)
    assert len(records) == TRIALS
    fig = figure3(records, hardware_records=records[:1], zoom=0.02)
    try:
        assert len(fig.axes) == 6
        rho_ax, h_ax = fig.axes[0], fig.axes[1]
        rho_zoom = fig.axes[2]
        assert rho_zoom.get_ylim()[1] == pytest.approx(0.02)
        # one point per expert query, simulation (all trials) then hardware (trial 0 again)
        points = sum(len(c.get_offsets()) for c in rho_ax.collections)
        queries = sum(int(r.query.sum()) for r in records) + int(records[0].query.sum())
        assert points == queries
        # every finite h sample is a vertex of some drawn segment
        vertices = sum(len(s) for c in h_ax.collections for s in c.get_segments())
        finite = sum(int(np.isfinite(r.h).sum()) for r in records) + int(
            np.isfinite(records[0].h).sum()
        )
        assert vertices == finite
        # one hardware trial: singular; the legend sits below the panels, clear of the title
        title = fig._suptitle.get_text()
        assert title.startswith(f"Figure 3: {TRIALS} simulation trials, 1 hardware trial;")
        queries, held = query_counts(records)
        assert title.endswith(f"; {queries} expert queries, {held} held (the expert's rho = 0)")
        # the same definition as the summary table's "of which N held"
        assert held == sum(int(r.metadata["counts"]["hold_queries"]) for r in records)
        (legend,) = fig.legends
        texts = [t.get_text() for t in legend.get_texts()]
        assert texts == [f"simulation ({TRIALS} trials)", "hardware (1 trial)"]
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        box, top = legend.get_window_extent(renderer), fig._suptitle.get_window_extent(renderer)
        assert not box.overlaps(top)
        assert box.y1 <= min(ax.get_tightbbox(renderer).y0 for ax in fig.axes) + 1.0
    finally:
        plt.close(fig)


def test_plot_reads_saved_results_only(reference, tmp_path):
    # hardware records as main.py writes them on the testbed: one structured .npy per run
    from stl_cbf.maze.record import TrialRecord

    hardware = tmp_path / "hardware"
    hardware.mkdir()
    for k, record in enumerate(campaign_records(reference)[:2]):
        record.save_npy(hardware / f"run_{k}.npy")
    assert (
        TrialRecord.load(hardware / "run_0.npy").t.shape == campaign_records(reference)[0].t.shape
    )
    stem = tmp_path / "fig3"
    result = _run_without_simulator(
        "plot",
        str(reference),
        "--hardware",
        str(hardware),
        "--out",
        str(stem),
        "--set",
        'plot.formats=["png", "pdf"]',
    )
    assert result.returncode == 0, result.stderr
    # the side-by-side table of the same criteria is compare-runs': the exact command is printed
    assert result.stdout.splitlines()[-1] == (
        f"criteria side by side: python -m experiments compare-runs --sim {reference} "
        f"--returned {hardware}"
    )
    for suffix in (".png", ".pdf"):
        path = stem.with_suffix(suffix)
        assert path.is_file() and path.stat().st_size > 1000
    assert stem.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert stem.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"


def test_table_command_reads_saved_results_only(reference):
    result = _run_without_simulator("table", str(reference))
    assert result.returncode == 0, result.stderr
    assert "95% upper bound on P(failure)" in result.stdout
    assert f"Trials: {TRIALS} finished of {TRIALS}" in result.stdout


def test_plot_of_an_empty_campaign_says_what_to_do(tmp_path):
    (tmp_path / "trials").mkdir()
    result = _run_without_simulator("plot", str(tmp_path))
    assert result.returncode == 1 and "run `python -m experiments run" in result.stderr


def test_still_picture_and_animation_of_one_trial(reference, tmp_path):
    from PIL import Image

    from experiments.__main__ import main

    still = tmp_path / "still.png"
    assert main(["still", str(reference), "--trial", "1", "--out", str(still)]) == 0
    with Image.open(still) as image:
        assert image.size[0] > 300
    movie = tmp_path / "trial.gif"
    args = [
        "animate",
        str(reference),
        "--trial",
        "1",
        "--out",
        str(movie),
        "--set",
        "animation.stride=10",
        "--set",
        "animation.format=gif",
    ]
    assert main(args) == 0
    with Image.open(movie) as gif:
        frames = gif.n_frames
    record = campaign_records(reference)[1]
    assert frames == len(range(0, len(record), 10)) + (0 if (len(record) - 1) % 10 == 0 else 1)


def test_animation_rebuilds_the_environment_and_the_expert_from_the_record(reference):
    from experiments.animation import ExpertSignals, env_seed_of
    from stl_cbf.maze.environment import generate_environment

    record = campaign_records(reference)[0]
    env = generate_environment(env_seed_of(record))
    assert record.metadata["environment"]["static_cells"] == [list(c) for c in env.static_cells]
    experts = ExpertSignals(record, env)
    first_query = int(experts.query_steps[0])
    signal = experts.at_query(first_query)
    # the recomputed expert signal has the recorded robustness, so it is the one the trial used
    assert signal is not None and signal.shape[1] == 3
    start = record.poses[first_query, :2, 0]
    np.testing.assert_allclose(signal[0, :2], start, atol=1e-12)
