"""The sim-to-real gap, measured in the shim, and what the compensations close of it.

``python -m experiments.hardware_like_sweep --trials 40 --workers 2 --out campaigns/hw_sweep``
runs trials of the paper campaign (``paper_fig3``'s ``[trial]`` section: ``duration = 60``,
``skip_initialization = true``; trial k's seeds ``experiments.runner.trial_seeds(seed, k)``,
campaign seed ``--seed``, default 12: never used for development) through the campaign's own
``experiments.worker.execute_trial``: once in the ideal shim and, for every level of a grid over
pose noise and latency (the other hardware-like parameters at their documented defaults, e.g.
the first-order lag τ = 0.1 s), once per compensation variant of
``experiments.robust_margin.VARIANTS``: ``plain`` (the controller as in paper_fig3), ``margin``
(``TrialParameters.robust_margin``), ``predictor`` (``latency_predictor``), ``both``, ``reach``
(the predictor with ``reachable_hold``, docs/hardware_like.md Eq. (H1)-(H7)), ``clear`` (reach
with ``clearance_tubes``, Eq. (C1)-(C3)), ``clearplan`` (clear with ``clearance_planner``,
Eq. (C4)), ``slow`` (clear with ``slow_creep``, Eq. (S2)), ``slowplan`` (slow with
``clearance_planner``), ``turn`` (slow with ``turning_hold``, Eq. (T1)) and ``turnplan`` (turn with
``clearance_planner``). Each trial
carries its level as a ``[hardware_like]`` section would (``TrialTask.hardware_like``), so its
noise comes from its own ``sim_seed``, and the variant as ``[trial]`` overrides
(``compensation_overrides``: the level's latency and lag as the actuation model, the noise's
99.7 % bounds as the margin's bounds, Eq. (H6)'s ``hold_radius`` for ``reach``, and as
``clearance_radius`` for ``clear``).

For each run: the fraction of trials with h ≥ 0 at every step, OA > 0 at every step, no
Robotarium event and the goal reached (``experiments.summary.trial_metrics``), with the exact
one-sided 95 % Clopper–Pearson lower bound on each success probability; the lowest h; the held
steps at which the (robust) sampled-data step found no admissible command. Drawn as one figure.
h and OA are what the controller computed from the measured poses; the Robotarium events are
judged on the true poses.

Written to ``--out``: ``records/<run>/trial_XXXX.npz`` (a rerun reuses a record only if it was
made with the same parameters and section; each folder is a source for ``python -m experiments
compare-runs``), ``sweep.json`` (the table), ``sweep.md`` and ``hardware_like_sweep.{png,pdf}``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import sys
from pathlib import Path
from typing import Any

#: Pose noise levels: σ of x and y [m]; the heading's σ is 10 rad/m times it (1 mm ↔ 0.01 rad).
NOISE_LEVELS = (0.0, 0.001, 0.003)
#: Latency levels [whole 0.033 s steps].
LATENCY_LEVELS = (0, 1, 2)
#: (summary criterion, panel title) drawn.
PANELS = (
    ("h_ok", "h ≥ 0 at every step"),
    ("oa_ok", "OA > 0 at every step"),
    ("no_events", "no Robotarium event"),
    ("goal_reached", "goal reached"),
)
TRIAL_OVERRIDES = (("duration", 60.0), ("skip_initialization", True))  # as paper_fig3
#: The swept parameters and the option that sets their levels (``--hw`` of them is refused: it
#: would override every level and keep the levels' names).
SWEPT = {"position_noise": "--noise", "heading_noise": "--noise", "latency_steps": "--latency"}
REPORT_SEED = 12  # campaign seed of the reported sweep: never used for development
DEVELOPMENT_SEED = 1  # campaign seed the compensations were developed and checked on


def levels(
    noise=NOISE_LEVELS, latency=LATENCY_LEVELS, fixed: dict[str, Any] | None = None
) -> list[tuple[str, dict[str, Any] | None]]:
    """``(name, hardware-like overrides or None for the ideal shim)`` of every level; ``fixed``:
    overrides of the other parameters, the same at every level (e.g. ``time_constant``).

    Raises:
        ValueError: when ``fixed`` sets a swept parameter (naming it and the option to use).
    """
    swept = sorted(set(fixed or {}) & set(SWEPT))
    if swept:
        raise ValueError(
            f"--hw {swept[0]}={(fixed or {})[swept[0]]!r}: {swept[0]} is swept; set its levels "
            f"with {SWEPT[swept[0]]} instead"
        )
    out: list[tuple[str, dict[str, Any] | None]] = [("ideal", None)]
    for sigma in noise:
        for steps in latency:
            level = {"position_noise": sigma, "heading_noise": 10.0 * sigma, "latency_steps": steps}
            out.append((f"noise{sigma * 1000:g}mm_latency{steps}", {**level, **(fixed or {})}))
    return out


def runs(
    noise=NOISE_LEVELS,
    latency=LATENCY_LEVELS,
    fixed: dict[str, Any] | None = None,
    variants=None,
) -> list[dict[str, Any]]:
    """Every run of the sweep: ``{"name", "level", "variant", "hardware_like", "overrides"}``
    (the ideal shim once, with the plain controller; then every level × variant).

    Raises:
        ValueError: for an unknown variant or a bad hardware-like value (naming it).
    """
    from experiments.robust_margin import VARIANTS, compensation_overrides
    from rps_shim.hardware_like import HardwareLikeParams

    variants = tuple(VARIANTS) if variants is None else tuple(variants)
    for variant in variants:
        if variant not in VARIANTS:
            raise ValueError(f"--variants {variant!r}: must be among {', '.join(VARIANTS)}")
    out = []
    for name, level in levels(noise, latency, fixed):
        params = None if level is None else HardwareLikeParams.from_mapping(level)
        for variant in ("plain",) if level is None else variants:
            out.append(
                {
                    "name": name if level is None else f"{name}_{variant}",
                    "level": name,
                    "variant": variant,
                    "hardware_like": None if params is None else params.as_dict(),
                    "overrides": compensation_overrides(params, variant),
                }
            )
    return out


def task(run: dict[str, Any], seed: int, index: int):
    """The ``TrialTask`` of trial ``index`` of one run (campaign seed ``seed``)."""
    from experiments.runner import trial_seeds
    from experiments.worker import TrialTask

    env_seed, sim_seed = trial_seeds(seed, index)
    hw = run["hardware_like"]
    return TrialTask(
        index,
        env_seed,
        sim_seed,
        tuple(sorted({**dict(TRIAL_OVERRIDES), **run["overrides"]}.items())),
        hardware_like=None if hw is None else tuple(sorted(hw.items())),
    )


def _run_one(run_task):
    from experiments.worker import execute_trial

    return execute_trial(run_task)


def _matches(record, run_task) -> bool:
    """Whether a saved record was made by this task (parameters, section, seeds)."""
    from experiments.config import TrialConfig

    want = TrialConfig(run_task.overrides).parameters(env_seed=run_task.env_seed).to_dict()
    meta = record.metadata
    hw = None if run_task.hardware_like is None else dict(run_task.hardware_like)
    return meta.get("params") == want and meta.get("hardware_like") == hw


def run_sweep(
    out: Path,
    trials: int,
    workers: int = 1,
    noise=NOISE_LEVELS,
    latency=LATENCY_LEVELS,
    fixed: dict[str, Any] | None = None,
    variants=None,
    seed: int = REPORT_SEED,
) -> dict[str, Any]:
    """Run (or finish) every run's trials and write the table and the figure.

    Returns:
        ``{"trials", "campaign_seed", "runs": [{"name", "level", "variant", "hardware_like",
        "overrides", "rows": {criterion: {...}}, "min_h", "infeasible_steps"}]}``.
    """
    from experiments.storage import atomic_write_bytes, atomic_write_json, atomic_write_text
    from experiments.summary import TrialMetrics, summarize, trial_metrics
    from stl_cbf.maze.record import TrialRecord

    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"--trials {trials!r}: must be an int >= 1")
    if not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"--seed {seed!r}: must be an int >= 0")
    plan = runs(noise, latency, fixed, variants)
    out = Path(out)
    todo = []
    for run in plan:
        (out / "records" / run["name"]).mkdir(parents=True, exist_ok=True)
    for k in range(trials):  # trial-major: a sweep cut short holds the first trials of every run
        for run in plan:
            t = task(run, seed, k)
            path = _path(out / "records" / run["name"], k)
            if not (path.exists() and _matches(TrialRecord.load(path), t)):
                todo.append((run["name"], t))
    failures: dict[tuple[str, int], str] = {}
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_run_one, t): (name, t.index) for name, t in todo}
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            name, k = futures[future]
            outcome = future.result()
            if outcome.ok:
                atomic_write_bytes(_path(out / "records" / name, k), outcome.npz)
            else:
                failures[(name, k)] = f"{outcome.error['type']}: {outcome.error['message']}"
            if done % 100 == 0 or done == len(todo):
                print(f"  {done}/{len(todo)} trials", file=sys.stderr)
    table: dict[str, Any] = {"trials": trials, "campaign_seed": seed, "runs": []}
    for run in plan:
        metrics, min_h, infeasible = [], math.inf, 0
        for k in range(trials):
            if (run["name"], k) in failures:
                metrics.append(TrialMetrics(index=k, ran=False, error=failures[(run["name"], k)]))
                continue
            record = TrialRecord.load(_path(out / "records" / run["name"], k))
            metrics.append(trial_metrics(record, k))
            h = record.h[~_nan(record.h)]
            min_h = min(min_h, float(h.min())) if h.size else min_h
            infeasible += int(record.metadata["counts"].get("sampled_data_infeasible", 0))
        summary = summarize(metrics)
        rows = {row["key"]: row for row in summary.rows}
        table["runs"].append(
            {
                **run,
                "errored": summary.errored,
                "rows": {key: rows[key] for key, _ in PANELS},
                "min_h": min_h if math.isfinite(min_h) else None,
                "infeasible_steps": infeasible,
            }
        )
    atomic_write_json(out / "sweep.json", table)
    atomic_write_text(out / "sweep.md", markdown(table))
    figure(table, out / "hardware_like_sweep")
    return table


def _nan(values):
    import numpy as np

    return np.isnan(values)


def _path(folder: Path, k: int) -> Path:
    return folder / f"trial_{k:04d}.npz"


def _lower(row: dict[str, Any]) -> float:
    """95 % lower bound on the success probability: 1 − the upper bound on P(failure)."""
    return 1.0 - row["upper_bound"]


def markdown(table: dict[str, Any]) -> str:
    """The table: per run, per criterion satisfied/N (fraction; 95 % lower bound), lowest h and
    the held steps without an admissible command."""
    lines = [
        f"{table['trials']} trials per run (paper_fig3's [trial], campaign seed "
        f"{table['campaign_seed']}); each cell: satisfied/N (95% Clopper–Pearson lower bound on "
        "the success probability); min h over all steps; steps where the (robust) sampled-data "
        "step had no admissible command.",
        "",
        "| run | " + " | ".join(title for _, title in PANELS) + " | min h | no command |",
        "|---|" + "---:|" * (len(PANELS) + 2),
    ]
    for run in table["runs"]:
        cells = []
        for key, _ in PANELS:
            row = run["rows"][key]
            cells.append(f"{row['satisfied']}/{row['trials']} (≥ {_lower(row):.2f})")
        min_h = "–" if run["min_h"] is None else f"{run['min_h']:.1e}"
        cells += [min_h, str(run["infeasible_steps"])]
        lines.append(f"| {run['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(table: dict[str, Any], stem: Path) -> list[Path]:
    """One figure, one panel per criterion: the fraction per level (x: noise σ / latency), a
    line per compensation variant, the 95 % lower bounds as error bars, the ideal shim dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ideal = next(r for r in table["runs"] if r["hardware_like"] is None)
    level_names = list(dict.fromkeys(r["level"] for r in table["runs"] if r["hardware_like"]))
    variants = list(dict.fromkeys(r["variant"] for r in table["runs"] if r["hardware_like"]))
    by = {(r["level"], r["variant"]): r for r in table["runs"]}
    labels = []
    for name in level_names:
        hw = next(r["hardware_like"] for r in table["runs"] if r["level"] == name)
        labels.append(f"{hw['position_noise'] * 1000:g} mm\n{hw['latency_steps']} st")
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6), sharey=True)
    for ax, (key, title) in zip(axes, PANELS, strict=True):
        ax.axhline(ideal["rows"][key]["fraction"], color="k", ls="--", lw=1, label="ideal shim")
        for i, variant in enumerate(variants):
            xs, ys, lows = [], [], []
            for j, name in enumerate(level_names):
                row = by[(name, variant)]["rows"][key]
                xs.append(j + 0.12 * (i - (len(variants) - 1) / 2))  # side by side
                ys.append(row["fraction"])
                lows.append(max(0.0, row["fraction"] - _lower(row)))
            ax.errorbar(xs, ys, yerr=[lows, [0.0] * len(ys)], marker="o", ms=4, capsize=2,
                        lw=1, label=variant)  # fmt: skip
        ax.set_title(title)
        ax.set_xticks(range(len(level_names)), labels, fontsize=7)
        ax.set_xlabel("pose noise σ / latency [steps]", fontsize=8)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"fraction of {table['trials']} trials")
    axes[0].legend(fontsize=7, loc="lower left")
    hw0 = next(r["hardware_like"] for r in table["runs"] if r["hardware_like"])
    fig.suptitle(
        f"paper_fig3's trials (campaign seed {table['campaign_seed']}) under the hardware-like "
        f"mode ({fixed_description(hw0)}; error bars: 95% lower bounds)",
        fontsize=9,
    )
    fig.tight_layout()
    written = []
    for fmt in ("png", "pdf"):
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=150)
        written.append(path)
    plt.close(fig)
    return written


def fixed_description(hw: dict[str, Any]) -> str:
    """The non-swept parameters of one level's ``hardware_like`` dict, as a figure says them:
    the lag τ always, then every other one that differs from its documented default."""
    from rps_shim.hardware_like import HardwareLikeParams

    default = HardwareLikeParams().as_dict()
    changed = [
        f"{key} = {value:g}" if isinstance(value, float) else f"{key} = {value}"
        for key, value in sorted(hw.items())
        if key not in SWEPT and key != "time_constant" and value != default.get(key)
    ]
    lag = f"lag τ = {hw['time_constant']:g} s"
    return ", ".join([lag, *changed]) + ", other parameters at their defaults"


def main(argv: list[str] | None = None) -> int:
    """Command line (module docstring)."""
    from experiments.robust_margin import VARIANTS

    parser = argparse.ArgumentParser(prog="python -m experiments.hardware_like_sweep")
    parser.add_argument("--trials", type=int, default=40, help="trials per run (default 40)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--seed", type=int, default=REPORT_SEED,
                        help=f"campaign seed (default {REPORT_SEED}; development: "
                        f"{DEVELOPMENT_SEED})")  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("campaigns/hardware_like_sweep"))
    parser.add_argument("--noise", type=float, nargs="+", default=list(NOISE_LEVELS),
                        help="position-noise levels σ [m]")  # fmt: skip
    parser.add_argument("--latency", type=int, nargs="+", default=list(LATENCY_LEVELS),
                        help="latency levels [steps]")  # fmt: skip
    parser.add_argument(
        "--variants",
        nargs="+",
        default=list(VARIANTS),
        help=f"compensation variants (default all: {' '.join(VARIANTS)})",
    )
    parser.add_argument("--hw", action="append", default=[], metavar="KEY=VALUE",
                        help="another hardware-like parameter, the same at every level "
                        "(e.g. --hw time_constant=0)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.workers < 1:
        print(f"error: --workers {args.workers}: must be >= 1", file=sys.stderr)
        return 2
    if any(not (math.isfinite(s) and s >= 0) for s in args.noise):
        print(f"error: --noise {args.noise}: each level must be finite and >= 0", file=sys.stderr)
        return 2
    from rps_shim.hardware_like import MAX_LATENCY_STEPS, parse_assignment

    if any(not 0 <= steps <= MAX_LATENCY_STEPS for steps in args.latency):
        print(f"error: --latency {args.latency}: each level must be in [0, {MAX_LATENCY_STEPS}] "
              "steps of 0.033 s", file=sys.stderr)  # fmt: skip
        return 2

    try:
        fixed = dict(parse_assignment(a) for a in args.hw)
        table = run_sweep(args.out, args.trials, args.workers, tuple(args.noise),
                          tuple(args.latency), fixed, tuple(args.variants),
                          args.seed)  # fmt: skip
    except (TypeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(markdown(table), end="")
    print(json.dumps({"out": str(args.out), "runs": len(table["runs"])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
