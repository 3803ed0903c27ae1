"""The campaign summary table, computed from the saved trial records only.

Per trial (``TrialMetrics``), from its TrialRecord:

* rho_ok: rho(s, 0) >= 0 at every expert query, Eq. (28). An infeasible
  expert (no path to a goal) holds at x0 with rho = 0 (stl_cbf/maze/expert.py), which counts as
  rho >= 0; a NaN rho would count as not ok;
* h_ok: h(x(t), t) >= 0 at every post-step state under the tube in force, Eq.
  (29): each step's ``h_post`` (the state it reached, under the tube that
  commanded it, also the last step before a query replaces the tube), every row's h, the outgoing
  tube's h at each query that replaced it, and the final state's (``TrialRecord.post_step_h``;
  h is NaN while the ego holds without a tube);
* oa_ok: OA(x(t), t) > 0 at every recorded state, every post-step state (``oa_post``) and the
  final one included, Eq. (25);
* goal_reached: the trial's own flag (final goal reached before ``duration``);
* final_path_ok: P(x) <= 0.2 m at the final state (half a cell side, Section V); for a record
  without ``final_state`` (hand-built), at its last row, or if it stopped at its final goal with
  ``goal_tolerance <= 0.2`` m;
* Robotarium events: the collision, boundary and actuator counts the Robotarium object kept.

Per campaign it also counts the expert queries and those whose expert held (the expert's rho = 0:
the controller's ``hold_queries``; h = 0 there unless ``reachable_hold`` replaced the hold tube),
and, for trials run with the guarantee stage (docs/guarantee.md), its counts (:data:`STAGE_COUNTS`).

A trial that raised counts as a failure of every criterion. For each criterion the table gives the
exact one-sided 95% Clopper–Pearson upper bound on the probability that a new trial fails it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.compare import result_digest
from experiments.stats import clopper_pearson_upper
from experiments.storage import atomic_write_json, atomic_write_text

#: The guarantee stage's counts in a record's metadata (stl_cbf.maze.controller.GUARANTEE_COUNTS).
STAGE_COUNTS = (
    "held_step_ok",
    "held_step_projected",
    "held_step_empty",
    "candidate_new",
    "candidate_retimed",
    "candidate_held",
    "candidate_none",
    "policy_fallback",
    "obstacle_steps_cut",
)
FINAL_PATH_TOLERANCE = 0.2  # [m] half the side of a goal cell (Section V, "Figure Analysis")
CONFIDENCE = 0.95


@dataclasses.dataclass(frozen=True)
class TrialMetrics:
    """The per-trial quantities of the summary (see the module docstring)."""

    index: int
    ran: bool
    steps: int = 0
    sim_time: float = 0.0  # [s]
    queries: int = 0
    hold_queries: int = 0  # queries whose expert held at x0 (rho = 0)
    rho_ok: bool = False
    h_ok: bool = False
    oa_ok: bool = False
    goal_reached: bool = False
    final_path_ok: bool = False
    collisions: int = 0
    boundary: int = 0
    actuator: int = 0
    min_rho: float = math.nan
    min_h: float = math.nan
    min_oa: float = math.nan  # [m]
    final_path_distance: float = math.nan  # [m]
    digest: str = ""  # experiments.compare.result_digest: equal <=> bit-identical results
    error: str = ""
    stage: tuple[int, ...] = ()  # the STAGE_COUNTS of the guarantee stage (empty: not recorded)

    @property
    def events(self) -> int:
        """Robotarium events of any kind (unknown counts, -1, excluded)."""
        return sum(max(0, n) for n in (self.collisions, self.boundary, self.actuator))


def _nanmin(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else math.nan


def _error_counts(metadata: dict[str, Any]) -> dict[str, int]:
    """The Robotarium's counts from the record metadata (several spellings accepted)."""
    for key in ("robotarium", "robotarium_errors", "errors", "events"):
        value = metadata.get(key)
        if isinstance(value, dict):
            return {
                name: int(value.get(name, -1)) for name in ("collisions", "boundary", "actuator")
            }
    return {name: int(metadata.get(name, -1)) for name in ("collisions", "boundary", "actuator")}


def _stage_counts(metadata: dict[str, Any]) -> tuple[int, ...]:
    """The guarantee stage's counts of one trial, () if the record has none."""
    counts = metadata.get("counts", {})
    if not all(name in counts for name in STAGE_COUNTS):
        return ()
    return tuple(int(counts[name]) for name in STAGE_COUNTS)


def trial_metrics(record, index: int) -> TrialMetrics:
    """Summary quantities of one trial record.

    Args:
        record: A ``stl_cbf.maze.record.TrialRecord``.
        index: Its trial index.
    """
    query = np.asarray(record.query, dtype=bool)
    rho_q = np.asarray(record.rho, dtype=float)[query]
    h = record.post_step_h()
    oa = record.post_step_oa()
    h_in_force = h[np.isfinite(h)]
    t = np.asarray(record.t, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    meta = record.metadata
    counts = _error_counts(meta)
    goal_reached = bool(meta.get("goal_reached", False))
    final = meta.get("final_state")
    if final is not None:
        final_path = float(final["path_distance"])
        stopped_at_goal = False
    else:  # the last row; a trial that stopped at its goal ended within goal_tolerance
        path = np.asarray(record.path_distance, dtype=float)
        final_path = float(path[-1]) if path.size else math.nan
        tolerance = meta.get("params", {}).get("goal_tolerance", math.inf)
        stopped_at_goal = goal_reached and tolerance <= FINAL_PATH_TOLERANCE
    return TrialMetrics(
        index=index,
        ran=True,
        steps=int(t.size),
        sim_time=float(t[-1] + dt) if t.size else 0.0,
        queries=int(query.sum()),
        hold_queries=int(meta.get("counts", {}).get("hold_queries", 0)),
        stage=_stage_counts(meta),
        rho_ok=bool(rho_q.size > 0 and np.all(rho_q >= 0.0)),  # NaN >= 0 is False
        h_ok=bool(np.all(h_in_force >= 0.0)),
        oa_ok=bool(oa.size > 0 and np.all(oa > 0.0)),  # NaN > 0 is False
        goal_reached=goal_reached,
        final_path_ok=bool(final_path <= FINAL_PATH_TOLERANCE or stopped_at_goal),
        collisions=counts["collisions"],
        boundary=counts["boundary"],
        actuator=counts["actuator"],
        min_rho=_nanmin(rho_q),
        min_h=_nanmin(h_in_force),
        min_oa=_nanmin(oa),
        final_path_distance=final_path,
        digest=result_digest(record),
    )


#: (attribute, row label) of the criteria of the table, in order.
CRITERIA: tuple[tuple[str, str], ...] = (
    ("rho_ok", "rho(s,0) >= 0 at every expert query"),
    ("h_ok", "h(x(t),t) >= 0 at every step"),
    ("oa_ok", "OA(x(t),t) > 0 at every step"),
    ("goal_reached", "goal reached in time"),
    ("final_path_ok", f"final path distance <= {FINAL_PATH_TOLERANCE} m"),
    ("no_events", "no Robotarium event (collision, boundary, actuator)"),
    ("all_ok", "all of the above"),
)


def _passes(m: TrialMetrics, criterion: str) -> bool:
    if not m.ran:
        return False
    if criterion == "no_events":
        return m.events == 0 and min(m.collisions, m.boundary, m.actuator) >= 0
    if criterion == "all_ok":
        return all(_passes(m, c) for c, _ in CRITERIA if c != "all_ok")
    return bool(getattr(m, criterion))


@dataclasses.dataclass(frozen=True)
class CampaignSummary:
    """The summary of a campaign directory.

    Attributes:
        trials: Trials counted (finished, including failed ones).
        expected: Trials the config asks for.
        errored: Trials that raised.
        rows: One dict per criterion: label, satisfied, failures, fraction, upper bound.
        events: Totals of Robotarium events over all trials.
        metrics: Per-trial metrics, sorted by index.
    """

    @property
    def stage(self) -> dict[str, int]:
        """The guarantee stage's counts summed over the trials that ran ({} if none has them)."""
        rows = [m.stage for m in self.metrics if m.ran and m.stage]
        return (
            {name: sum(r[i] for r in rows) for i, name in enumerate(STAGE_COUNTS)} if rows else {}
        )

    @property
    def queries(self) -> tuple[int, int]:
        """(expert queries, of which held: the expert's rho = 0) over all trials that ran."""
        ran = [m for m in self.metrics if m.ran]
        return sum(m.queries for m in ran), sum(m.hold_queries for m in ran)

    trials: int
    expected: int
    errored: int
    rows: tuple[dict[str, Any], ...]
    events: dict[str, int]
    metrics: tuple[TrialMetrics, ...]

    def markdown(self) -> str:
        """The table as GitHub Markdown."""
        lines = [
            f"Trials: {self.trials} finished of {self.expected}"
            + (
                f" ({self.errored} raised an exception, counted as failures)"
                if self.errored
                else ""
            ),
            "",
            "| criterion | satisfied | fraction | failures | 95% upper bound on P(failure) |",
            "|---|---:|---:|---:|---:|",
        ]
        for row in self.rows:
            lines.append(
                f"| {row['criterion']} | {row['satisfied']}/{row['trials']} | "
                f"{row['fraction']:.3f} | {row['failures']} | {row['upper_bound']:.4f} |"
            )
        ev = self.events
        queries, held = self.queries
        lines += [
            "",
            f"Expert queries: {queries}, of which {held} held (the expert's rho = 0).",
            "",
            "| Robotarium events | collisions | boundary | actuator |",
            "|---|---:|---:|---:|",
            f"| total over all trials | {ev['collisions']} | {ev['boundary']} | {ev['actuator']} |",
            f"| trials with at least one | {ev['trials_collisions']} | {ev['trials_boundary']} | "
            f"{ev['trials_actuator']} |",
        ]
        st = self.stage
        if any(st.values()):
            lines += [
                "",
                f"Guarantee stage: held steps {st['held_step_ok']} OK, "
                f"{st['held_step_projected']} projected, {st['held_step_empty']} empty; tubes "
                f"{st['candidate_new']} new, {st['candidate_retimed']} re-timed, "
                f"{st['candidate_held']} held, {st['candidate_none']} none; "
                f"{st['policy_fallback']} turn-then-track steps; "
                f"{st['obstacle_steps_cut']} obstacle steps cut.",
            ]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        """The criteria table as CSV (plus the three event totals as rows)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(
            ["criterion", "trials", "satisfied", "fraction", "failures", "upper_bound_95"]
        )
        for row in self.rows:
            writer.writerow(
                [
                    row["criterion"],
                    row["trials"],
                    row["satisfied"],
                    f"{row['fraction']:.6f}",
                    row["failures"],
                    f"{row['upper_bound']:.6f}",
                ]
            )
        for name in ("collisions", "boundary", "actuator"):
            writer.writerow(
                [f"robotarium {name} (total events)", self.trials, self.events[name], "", "", ""]
            )
        return buffer.getvalue()

    @property
    def digest(self) -> str:
        """SHA-256 over the trials' indices and result digests (failed trials: their error)."""
        import hashlib

        text = "\n".join(f"{m.index}:{m.digest or m.error}" for m in self.metrics)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (per-trial metrics included)."""
        return {
            "digest": self.digest,
            "trials": self.trials,
            "queries": self.queries[0],
            "hold_queries": self.queries[1],
            "expected": self.expected,
            "errored": self.errored,
            "rows": list(self.rows),
            "events": self.events,
            "stage": self.stage,
            "per_trial": [dataclasses.asdict(m) for m in self.metrics],
        }


def summarize(metrics: Sequence[TrialMetrics], expected: int | None = None) -> CampaignSummary:
    """Build the summary table from per-trial metrics."""
    metrics = tuple(sorted(metrics, key=lambda m: m.index))
    n = len(metrics)
    rows = []
    for criterion, label in CRITERIA:
        satisfied = sum(_passes(m, criterion) for m in metrics)
        failures = n - satisfied
        rows.append(
            {
                "key": criterion,
                "criterion": label,
                "trials": n,
                "satisfied": satisfied,
                "failures": failures,
                "fraction": satisfied / n if n else math.nan,
                "upper_bound": clopper_pearson_upper(failures, n, CONFIDENCE) if n else math.nan,
            }
        )
    ran = [m for m in metrics if m.ran]
    events = {
        name: sum(max(0, getattr(m, name)) for m in ran)
        for name in ("collisions", "boundary", "actuator")
    }
    for name in ("collisions", "boundary", "actuator"):
        events[f"trials_{name}"] = sum(getattr(m, name) > 0 for m in ran)
    return CampaignSummary(
        trials=n,
        expected=n if expected is None else expected,
        errored=sum(not m.ran for m in metrics),
        rows=tuple(rows),
        events=events,
        metrics=metrics,
    )


def collect_metrics(campaign_dir: Path | str, trials: int | None = None) -> list[TrialMetrics]:
    """Per-trial metrics of every finished trial in a campaign directory (records only)."""
    from experiments.layout import CampaignLayout
    from stl_cbf.maze.record import TrialRecord

    layout = CampaignLayout(campaign_dir)
    indices = layout.finished_indices()
    if trials is not None:
        indices = [k for k in indices if k < trials]
    out = []
    for k in indices:
        record_path = layout.record_path(k)
        if record_path.exists():
            out.append(trial_metrics(TrialRecord.load(record_path), k))
        else:
            failure = json.loads(layout.failure_path(k).read_text("utf-8"))
            error = failure.get("error") or {}
            out.append(
                TrialMetrics(
                    index=k, ran=False, error=f"{error.get('type')}: {error.get('message')}"
                )
            )
    return out


def write_summary(campaign_dir: Path | str, trials: int | None = None) -> CampaignSummary:
    """Compute the summary of a campaign directory and save summary.{json,csv,md} atomically."""
    from experiments.layout import CampaignLayout
    from experiments.patrol_campaign import is_patrol_campaign
    from experiments.patrol_campaign import write_summary as patrol_summary

    if is_patrol_campaign(campaign_dir):  # its own criteria (docs/patrol.md)
        return patrol_summary(campaign_dir, trials)
    layout = CampaignLayout(campaign_dir)
    if trials is None:
        trials = layout.expected_trials()
    summary = summarize(collect_metrics(layout.path, trials), expected=trials)
    atomic_write_json(layout.summary_file("json"), summary.to_dict())
    atomic_write_text(layout.summary_file("csv"), summary.csv())
    atomic_write_text(layout.summary_file("md"), summary.markdown())
    return summary
