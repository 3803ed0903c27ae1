"""Benchmark: wall time of the 145-trial paper campaign (paper_fig3) on this machine.

Measures, in one process:

* warm-up: a 2-trial quick campaign (imports, forkserver, caches);
* ``--runs`` times, interleaved (so a burst of load from other jobs hits both alike):
  the baseline, the first ``--baseline-trials`` trials of paper_fig3 run serially in this process
  (``--workers 1``: serial wall time per simulated second), then the full paper_fig3 campaign
  with ``--workers`` processes (default: every core) into a fresh directory. Medians are reported;
  the speed-up is the median over runs of (serial s/s) / (parallel s/s).

Figures: campaign wall time [s] (target <= 60 s on 2 cores), wall time per simulated second of the
campaign, the same per worker (core-seconds per simulated second), and the parallel speed-up
against the serial baseline. The last line printed is one JSON object.

    python benchmarks/campaign.py                 # 3 runs
    python benchmarks/campaign.py --runs 1 --keep campaigns/paper_fig3
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TARGET = 60.0  # [s] issue 5: the whole 145-trial campaign on 2 cores


def _campaign(config, out: Path, workers: int):
    from experiments.runner import run_campaign

    start = time.perf_counter()
    report = run_campaign(config, out=out, workers=workers, progress=False)
    return time.perf_counter() - start, report


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; prints a table, then one JSON line."""
    from experiments.config import load_config
    from experiments.runner import default_workers

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="full campaigns to time (median)")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--baseline-trials", type=int, default=16)
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        help="keep the first timed campaign in this directory (must not exist)",
    )
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args(argv)

    paper = load_config("paper_fig3", args.overrides)
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        tmp = Path(tmp)
        warm = load_config("quick", ["campaign.trials=2", "trial.duration=1.0"])
        _campaign(warm, tmp / "warmup", args.workers)

        n_base = min(args.baseline_trials, paper.campaign.trials)
        base_cfg = load_config("paper_fig3", [*args.overrides, f"campaign.trials={n_base}"])

        walls, reports, serials, ratios = [], [], [], []
        for run in range(args.runs):
            base_wall, base = _campaign(base_cfg, tmp / f"baseline{run}", 1)
            serials.append(base_wall / base.sim_time)
            out = tmp / f"run{run}"
            wall, report = _campaign(paper, out, args.workers)
            walls.append(wall)
            reports.append(report)
            ratios.append(serials[-1] / (wall / report.sim_time))
            print(
                f"run {run}: {wall:.1f} s wall, {report.sim_time:.0f} s simulated, "
                f"{report.failures} failures",
                file=sys.stderr,
            )
            if run == 0 and args.keep is not None:
                shutil.copytree(out, args.keep)
    wall = statistics.median(walls)
    report = reports[walls.index(sorted(walls)[(len(walls) - 1) // 2])]
    per_sim = wall / report.sim_time
    per_core = per_sim * report.workers
    serial_per_sim = statistics.median(serials)
    speedup = statistics.median(ratios)
    rows = [
        ("trials", f"{report.total}"),
        ("workers", f"{report.workers} ({report.backend})"),
        ("simulated time [s]", f"{report.sim_time:.1f}"),
        (
            "campaign wall time, median [s]",
            f"{wall:.1f}  (runs: {', '.join(f'{w:.1f}' for w in walls)})",
        ),
        ("target [s]", f"{TARGET:.0f}  ({'met' if wall <= TARGET else 'NOT met'})"),
        ("wall per simulated second [s/s]", f"{per_sim:.4f}"),
        ("core-seconds per simulated second", f"{per_core:.4f}"),
        (f"serial baseline ({n_base} trials) [s/s]", f"{serial_per_sim:.4f}"),
        ("speed-up vs serial", f"{speedup:.2f}x"),
        ("failures", f"{report.failures}"),
    ]
    width = max(len(name) for name, _ in rows)
    print("benchmark: paper_fig3 campaign (python -m experiments run paper_fig3)")
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    print(
        json.dumps(
            {
                "benchmark": "campaign",
                "config": "paper_fig3",
                "trials": report.total,
                "workers": report.workers,
                "runs": args.runs,
                "campaign_wall_s": round(wall, 3),
                "campaign_wall_runs_s": [round(w, 3) for w in walls],
                "sim_time_s": round(report.sim_time, 3),
                "wall_per_sim_s": round(per_sim, 6),
                "core_s_per_sim_s": round(per_core, 6),
                "serial_wall_per_sim_s": round(serial_per_sim, 6),
                "speedup_vs_serial": round(speedup, 3),
                "target_s": TARGET,
                "meets_target": wall <= TARGET,
                "failures": report.failures,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
