"""The ablation: the paper's method, ours, and ours with each addition off alone, on one seed.

``python -m experiments ablation [--trials N] [--seed S] [--out DIR] [--workers W]`` runs, on the
same campaign seed (so the same mazes E and simulator seeds in every variant):

* ``paper_literal``: the paper's method alone (every switch of
  ``stl_cbf.maze.parameters.ADDITIONS`` off; experiments/configs/paper_literal.toml);
* ``ours``: every addition on except the guarantee stage (experiments/configs/paper_fig3.toml);
* ``ours - <switch>``: ours with that one addition off, for each such switch;
* ``ours + guarantee``: ours with the three switches of ``parameters.GUARANTEE`` on (the settings
  of experiments/configs/guarantee.toml, at the config's obstacle speed);
* ``ours + guarantee - <switch>``: that with one of the three off.

Each variant is a normal resumable campaign in ``DIR/<variant>``; the table is computed from the
saved records (experiments/summary.py: h >= 0 on every post-step state) and written to
``DIR/ablation.md`` and ``DIR/ablation.csv``. Per variant and criterion it gives the count of
trials that satisfy it and the exact one-sided 95% Clopper–Pearson upper bound on the probability
that a new trial fails it; and the worst h and worst OA over all trials.

Seeds: the additions were developed and tuned on :data:`DEVELOPMENT_SEEDS`; the default
:data:`REPORT_SEED` was never used for tuning. A development seed may be given, and the table then
says so.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import sys
from pathlib import Path
from typing import Any

#: Campaign seeds every addition was tuned on: 0 (paper_fig3; its trials' environment seeds),
#: 1 (stress) and 7 (quick); ``benchmarks/paper_campaign_check.py`` also used environment
#: seeds 0-144 directly.
DEVELOPMENT_SEEDS = (0, 1, 7)
#: The campaign seed the README's ablation table reports (never used for tuning).
REPORT_SEED = 12
DEFAULT_TRIALS = 145

#: (row key, column label) of the counted criteria, from experiments.summary.CRITERIA.
COUNTED = (
    ("rho_ok", "rho >= 0"),
    ("h_ok", "h >= 0"),
    ("oa_ok", "OA > 0"),
    ("no_events", "no Robotarium event"),
    ("goal_reached", "goal reached"),
)


def variants() -> list[tuple[str, str, list[str]]]:
    """(name, config, --set overrides) of every variant, in table order."""
    from stl_cbf.maze.parameters import ADDITIONS, GUARANTEE, OFF_BY_DEFAULT

    out = [("paper_literal", "paper_literal", []), ("ours", "paper_fig3", [])]
    on = [name for name in ADDITIONS if name not in OFF_BY_DEFAULT]  # "ours" runs without them
    out += [(f"ours - {name}", "paper_fig3", [f"trial.{name}=false"]) for name in on]
    stage = [f"trial.{name}=true" for name in GUARANTEE]
    out.append(("ours + guarantee", "paper_fig3", stage))
    for name in GUARANTEE:
        off = [s for s in stage if s != f"trial.{name}=true"]
        out.append((f"ours + guarantee - {name}", "paper_fig3", off))
    return out


@dataclasses.dataclass(frozen=True)
class VariantResult:
    """One row of the table.

    Attributes:
        name: The variant.
        trials: Trials summarized.
        counts: Criterion key -> (satisfied, 95% upper bound on P(failure)).
        worst_h: Smallest h over every post-step state of every trial.
        worst_oa: Smallest OA [m] over every recorded state of every trial.
        collision_boundary: Trials with a collision or boundary event (rejections).
        actuator: Trials with an actuator event (a warning on the Robotarium).
        queries: Expert queries, and of those how many held (rho = 0).
    """

    name: str
    trials: int
    counts: dict[str, tuple[int, float]]
    worst_h: float
    worst_oa: float
    collision_boundary: int
    actuator: int
    queries: tuple[int, int]


def run_variant(
    name: str, config_name: str, overrides: list[str], seed: int, trials: int, out: Path, **kw: Any
) -> VariantResult:
    """Run (or resume) one variant's campaign and summarize it."""
    from experiments.config import load_config
    from experiments.runner import run_campaign
    from experiments.summary import collect_metrics, summarize

    slug = name.replace(" + ", "_with_").replace(" - ", "_without_").replace(" ", "_")
    config = load_config(
        config_name,
        [f"campaign.seed={seed}", f"campaign.trials={trials}", *overrides],
    )
    path = out / slug
    run_campaign(config, out=path, **kw)
    summary = summarize(collect_metrics(path, trials), expected=trials)
    rows = {row["key"]: row for row in summary.rows}
    ran = [m for m in summary.metrics if m.ran]
    finite = [m for m in ran if math.isfinite(m.min_h)]
    return VariantResult(
        name=name,
        trials=summary.trials,
        counts={key: (rows[key]["satisfied"], rows[key]["upper_bound"]) for key, _ in COUNTED},
        worst_h=min((m.min_h for m in finite), default=math.nan),
        worst_oa=min((m.min_oa for m in ran), default=math.nan),
        collision_boundary=sum((m.collisions > 0 or m.boundary > 0) for m in ran),
        actuator=sum(m.actuator > 0 for m in ran),
        queries=summary.queries,
    )


def markdown(results: list[VariantResult], seed: int) -> str:
    """The table as Markdown (counts as satisfied/N with the 95% upper bound on P(failure))."""
    dev = " (a development seed: tuned on)" if seed in DEVELOPMENT_SEEDS else ""
    n = results[0].trials if results else 0
    head = " | ".join(label for _, label in COUNTED)
    lines = [
        f"Ablation on campaign seed {seed}{dev}, {n} trials per variant; each count is "
        "satisfied/N (exact one-sided 95% Clopper–Pearson upper bound on P(failure)).",
        "",
        f"| variant | {head} | worst h | worst OA [m] | trials with collision/boundary | "
        "trials with actuator event | queries (held) |",
        "|---" + "|---:" * (len(COUNTED) + 5) + "|",
    ]
    for r in results:
        cells = [f"{r.counts[k][0]}/{r.trials} ({r.counts[k][1]:.3f})" for k, _ in COUNTED]
        lines.append(
            f"| {r.name} | "
            + " | ".join(cells)
            + f" | {r.worst_h:.2e} | {r.worst_oa:.4f} | {r.collision_boundary} | {r.actuator} | "
            f"{r.queries[0]} ({r.queries[1]}) |"
        )
    return "\n".join(lines) + "\n"


def to_csv(results: list[VariantResult], seed: int) -> str:
    """The table as CSV, one row per variant."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = ["variant", "seed", "trials"]
    for key, _ in COUNTED:
        header += [f"{key}_satisfied", f"{key}_upper_bound_95"]
    header += ["worst_h", "worst_oa", "trials_collision_boundary", "trials_actuator"]
    writer.writerow([*header, "queries", "hold_queries"])
    for r in results:
        row: list[Any] = [r.name, seed, r.trials]
        for key, _ in COUNTED:
            row += [r.counts[key][0], f"{r.counts[key][1]:.6f}"]
        row += [f"{r.worst_h:.6e}", f"{r.worst_oa:.6f}", r.collision_boundary, r.actuator]
        writer.writerow([*row, r.queries[0], r.queries[1]])
    return buffer.getvalue()


def run_ablation(
    seed: int = REPORT_SEED,
    trials: int = DEFAULT_TRIALS,
    out: Path | str | None = None,
    workers: int | None = None,
    progress: bool = True,
    only: list[str] | None = None,
) -> list[VariantResult]:
    """Run every variant (or those named in ``only``), write ablation.{md,csv}, return the rows.

    Raises:
        ValueError: For a negative seed, fewer than one trial, or an unknown variant name.
    """
    from experiments.storage import atomic_write_text

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"--seed {seed!r}: give an integer >= 0, e.g. --seed {REPORT_SEED}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"--trials {trials!r}: give an integer >= 1, e.g. --trials 20")
    todo = variants()
    if only:
        names = {name for name, _, _ in todo}
        unknown = sorted(set(only) - names)
        if unknown:
            raise ValueError(f"variants {unknown} unknown; variants: {sorted(names)}")
        todo = [v for v in todo if v[0] in only]
    out = Path(out) if out is not None else Path("campaigns") / f"ablation_seed{seed}"
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for name, config, overrides in todo:
        if progress:
            print(f"ablation: {name}", file=sys.stderr)
        results.append(
            run_variant(
                name, config, overrides, seed, trials, out, workers=workers, progress=progress
            )
        )
    atomic_write_text(out / "ablation.md", markdown(results, seed))
    atomic_write_text(out / "ablation.csv", to_csv(results, seed))
    return results
