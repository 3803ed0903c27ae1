"""The counterexample campaign's tables (docs/guarantee.md §4.3) from its campaign folders.

``python -m experiments.guarantee_report [--campaigns DIR] [--write docs/guarantee.md]`` reads
``DIR/guarantee-on-<speed>`` (the stage on) and ``DIR/guarantee-off-<speed>`` (the stage off, the
comparison) for the four obstacle speeds of docs/guarantee.md §4.2, prints the criteria table and
the stage counts table, and with ``--write`` replaces the block between ``<!-- BEGIN campaign -->``
and ``<!-- END campaign -->`` of the given page. A speed whose folders are missing is a row of
zeros; a missing stage-off folder leaves the comparison columns at 0 trials.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments.stats import clopper_pearson_upper
from experiments.summary import TrialMetrics, collect_metrics, summarize

#: (obstacle speed as in the folder names, campaign seed): docs/guarantee.md §4.2
SPEEDS = (("0.05", 14000), ("0.1", 14001), ("0.15", 14002), ("0.2", 14003))
BEGIN, END = "<!-- BEGIN campaign -->", "<!-- END campaign -->"

CRITERIA_HEADER = (
    "| obstacle speed [m/s] | campaign seed | trials (stage on) | h < 0 | OA ≤ 0 "
    "| 95 % upper bound on P(violation) | worst h | worst OA [m] "
    "| trials with a Robotarium event | goal reached, on | trials (stage off) "
    "| goal reached, off | goal on − off on the same trials |\n"
    "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)
STAGE_HEADER = (
    "| obstacle speed [m/s] | held steps OK / projected / empty "
    "| tubes new / re-timed / held / none | turn-then-track steps | obstacle steps cut "
    "| off: trials with h < 0 / OA ≤ 0 / event |\n"
    "|---|---|---|---:|---:|---|"
)


def _load(folder: Path) -> dict[int, TrialMetrics]:
    if not folder.is_dir():
        return {}
    return {m.index: m for m in collect_metrics(folder)}


def _event(m: TrialMetrics) -> bool:
    return m.ran and (m.collisions > 0 or m.boundary > 0 or m.actuator > 0)


def _counts(metrics: Sequence[TrialMetrics]) -> tuple[int, int, int]:
    """Trials with h < 0, with OA <= 0 (a trial that did not run counts as both), with an event."""
    h = sum(not (m.ran and m.h_ok) for m in metrics)
    oa = sum(not (m.ran and m.oa_ok) for m in metrics)
    return h, oa, sum(_event(m) for m in metrics)


def _rows(label: str, seed: str, on: dict, off: dict, stage: dict) -> tuple[str, str]:
    ons, offs = list(on.values()), list(off.values())
    common = sorted(set(on) & set(off))
    n, n_off, c = len(ons), len(offs), len(common)
    h, oa, events = _counts(ons)
    violations = sum(not (m.ran and m.h_ok and m.oa_ok) for m in ons)
    bound = clopper_pearson_upper(violations, n, 0.95) if n else math.nan
    ran = [m for m in ons if m.ran]
    worst_h = min((m.min_h for m in ran if math.isfinite(m.min_h)), default=math.nan)
    worst_oa = min((m.min_oa for m in ran), default=math.nan)
    goal, goal_off = sum(m.goal_reached for m in ons), sum(m.goal_reached for m in offs)
    delta = sum(on[k].goal_reached for k in common) - sum(off[k].goal_reached for k in common)
    criteria = (
        f"| {label} | {seed} | {n} | {h} | {oa} | {bound:.2e} | {worst_h:.3g} | {worst_oa:.4f} "
        f"| {events} | {goal}/{n} ({100 * goal / max(n, 1):.2f} %) | {n_off} "
        f"| {goal_off}/{n_off} ({100 * goal_off / max(n_off, 1):.2f} %) "
        f"| {delta:+d} of {c} ({100 * delta / max(c, 1):+.2f} pp) |"
    )

    def joined(*keys: str) -> str:
        return " / ".join(str(stage.get(key, 0)) for key in keys)

    off_h, off_oa, off_events = _counts(offs)
    counts = (
        f"| {label} | {joined('held_step_ok', 'held_step_projected', 'held_step_empty')} "
        f"| {joined('candidate_new', 'candidate_retimed', 'candidate_held', 'candidate_none')} "
        f"| {stage.get('policy_fallback', 0)} | {stage.get('obstacle_steps_cut', 0)} "
        f"| {off_h} / {off_oa} / {off_events} |"
    )
    return criteria, counts


def report(campaigns: Path) -> str:
    """The two Markdown tables of docs/guarantee.md §4.3 from the folders under ``campaigns``."""
    criteria, counts = [CRITERIA_HEADER], [STAGE_HEADER]
    all_on: dict = {}
    all_off: dict = {}
    total: dict[str, int] = {}
    for speed, seed in SPEEDS:
        on = _load(campaigns / f"guarantee-on-{speed}")
        off = _load(campaigns / f"guarantee-off-{speed}")
        stage = summarize(list(on.values())).stage if on else {}
        for key, value in stage.items():
            total[key] = total.get(key, 0) + value
        row, count = _rows(speed, str(seed), on, off, stage)
        criteria.append(row)
        counts.append(count)
        all_on.update({(speed, k): m for k, m in on.items()})
        all_off.update({(speed, k): m for k, m in off.items()})
    seeds = f"{SPEEDS[0][1]}–{SPEEDS[-1][1]}"
    row, count = _rows("pooled", seeds, all_on, all_off, total)
    criteria.append(row)
    counts.append(count)
    return (
        "\n".join(criteria)
        + "\n\nStage counts (stage on) and the stage-off campaigns' criteria:\n\n"
        + "\n".join(counts)
        + "\n"
    )


def write_block(page: Path, text: str) -> None:
    """Replace the campaign block of ``page`` (between BEGIN and END) by ``text``."""
    source = page.read_text(encoding="utf-8")
    if BEGIN not in source or END not in source:
        raise ValueError(f"{page}: no {BEGIN} ... {END} block to replace; add the two markers")
    head, rest = source.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    page.write_text(f"{head}{BEGIN}\n{text}{END}{tail}", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.guarantee_report")
    parser.add_argument("--campaigns", type=Path, default=Path("campaigns"), help="folder")
    parser.add_argument("--write", type=Path, help="page whose campaign block to replace")
    args = parser.parse_args(argv)
    if not args.campaigns.is_dir():
        parser.error(
            f"--campaigns {args.campaigns}: no such folder; give the folder holding "
            "guarantee-on-<speed> (docs/guarantee.md §4.2)"
        )
    text = report(args.campaigns)
    print(text, end="")
    if args.write is not None:
        write_block(args.write, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
