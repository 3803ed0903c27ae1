"""The patrol scenario in the campaign runner: its [trial] section, trial, records, table, figures.

A config with ``scenario = "patrol"`` in ``[campaign]`` (``experiments/configs/patrol.toml``) runs
``stl_cbf.patrol.trial.run_patrol_trial`` -- patrol.py's loop -- headless in the shim, one seeded
instance per trial (instance seed = the trial's env seed). Its ``[trial]`` keys are the fields
of ``PatrolParameters`` (except ``instance_seed``, ``show_figure``, ``sim_in_real_time``: the
runner's). Everything else -- folders, resume, quarantine, workers, timeouts -- is the runner's.

Summary criteria (per trial): spec satisfied (rho of each robot's executed trajectory >= 0, all
robots), h >= 0 on every post-step state (every robot), no Robotarium event (collision, boundary,
actuator), and all three. Figures: ``python -m experiments.patrol_campaign figures DIR
[--trial K]`` draws each trial's regions, discs, demonstrations with their tubes, and paths.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from experiments.stats import clopper_pearson_upper
from experiments.storage import atomic_write_json, atomic_write_text

SCENARIO = "patrol"
#: PatrolParameters fields the runner sets (not allowed in [trial]).
RUNNER_OWNED = ("instance_seed", "show_figure", "sim_in_real_time")
#: The pseudo-key of the trial overrides that tells a worker which scenario a task runs.
SCENARIO_KEY = "scenario"


def _fields() -> dict[str, Any]:
    from stl_cbf.patrol.parameters import PatrolParameters

    return {
        f.name: f.default
        for f in dataclasses.fields(PatrolParameters)
        if f.name not in RUNNER_OWNED
    }


def resolved_parameters(params) -> dict[str, Any]:
    """What a patrol trial's result depends on besides its seed (``results_key``'s trial part)."""
    out = {k: v for k, v in params.to_dict().items() if k not in ("instance_seed",)}
    out[SCENARIO_KEY] = SCENARIO
    out["duration"] = params.duration
    return out


@dataclasses.dataclass(frozen=True)
class PatrolTrialConfig:
    """``[trial]`` of a patrol campaign: overrides of ``PatrolParameters``.

    Attributes:
        overrides: ``(field, value)`` pairs, sorted, plus ``("scenario", "patrol")``.
    """

    overrides: tuple[tuple[str, Any], ...] = ((SCENARIO_KEY, SCENARIO),)

    def parameters(self, env_seed: int):
        """The PatrolParameters of one trial: instance seed = env seed, headless, not real time."""
        from stl_cbf.patrol.parameters import PatrolParameters

        kwargs = {k: v for k, v in self.overrides if k != SCENARIO_KEY}
        return PatrolParameters(
            **kwargs, instance_seed=int(env_seed), show_figure=False, sim_in_real_time=False
        )

    def resolved(self) -> dict[str, Any]:
        """Every field with its value (defaults filled in), the scenario and the duration."""
        return resolved_parameters(self.parameters(env_seed=0))


def validate_trial(
    raw: dict[str, Any], where: str, origins: Mapping[str, str] = {}
) -> PatrolTrialConfig:
    """``[trial]`` of a patrol config, checked (one-line ``ConfigError`` naming the key, and the
    ``--set`` override when one gave it: ``origins``, key to ``trial.key``)."""
    from experiments.config import ConfigError

    def at(key: str) -> str:
        return f"--set {origins[key]}" if key in origins else where

    fields = _fields()
    overrides = {}
    for key, value in raw.items():
        if key in RUNNER_OWNED:
            raise ConfigError(f"{at(key)}: key {key!r} is set by the runner, not by a config")
        if key not in fields:
            raise ConfigError(
                f"{at(key)}: unknown key {key!r}; allowed keys (fields of PatrolParameters): "
                f"{', '.join(sorted(fields))}"
            )
        overrides[key] = tuple(value) if isinstance(value, list) else value
    trial = PatrolTrialConfig((*sorted(overrides.items()), (SCENARIO_KEY, SCENARIO)))
    try:
        trial.parameters(env_seed=0)
    except (ValueError, TypeError) as exc:
        # the keys the message names that a --set override gave
        named = [k for k in sorted(origins) if re.search(rf"\b{re.escape(k)}\b", str(exc))]
        given = "".join(f", --set {origins[k]} = {raw[k]!r}" for k in named if k in raw)
        raise ConfigError(f"{where}{given}: {exc}") from None
    return trial


def is_patrol_task(task) -> bool:
    """Whether a ``TrialTask`` is a patrol trial (its overrides carry the scenario)."""
    return dict(task.overrides).get(SCENARIO_KEY) == SCENARIO


def trial_function(task):
    """A callable running the task's patrol trial in the shim and returning its record."""
    import rps_shim.robotarium
    from stl_cbf.patrol.trial import run_patrol_trial

    params = PatrolTrialConfig(task.overrides).parameters(env_seed=task.env_seed)

    def run():
        record = run_patrol_trial(params, rps_shim.robotarium)
        record.metadata["env_seed"] = int(task.env_seed)
        record.metadata["params"] = resolved_parameters(params)
        return record

    return run


def is_patrol_record(path: Path | str) -> bool:
    """Whether a trial file is a patrol record (an .npz with the patrol fields)."""
    path = Path(path)
    if path.suffix != ".npz":
        return False
    try:
        with np.load(path, allow_pickle=False) as data:
            return "replan" in data.files and "reference" in data.files
    except Exception:  # unreadable: the maze loader reports it
        return False


def load_record(path: Path | str):
    """A patrol trial record (``PatrolRecord.load``); maze records are the maze's to read."""
    from stl_cbf.patrol.record import PatrolRecord

    return PatrolRecord.load(path)


def is_patrol_campaign(campaign_dir: Path | str) -> bool:
    """Whether a campaign folder's config.json says ``scenario = "patrol"``."""
    config = Path(campaign_dir) / "config.json"
    try:
        saved = json.loads(config.read_text("utf-8"))
    except (OSError, ValueError):
        return False
    return saved.get("campaign", {}).get("scenario") == SCENARIO


# --- summary ---------------------------------------------------------------------------------

CRITERIA = (
    ("spec_ok", "spec satisfied: rho of every robot's executed trajectory >= 0"),
    ("h_ok", "h >= 0 on every post-step state (every robot)"),
    ("no_events", "no Robotarium event (collision, boundary, actuator)"),
    ("all_ok", "all of the above"),
)


@dataclasses.dataclass(frozen=True)
class PatrolSummary:
    """The patrol table of a campaign.

    Attributes:
        expected: Trials of the config.
        per_trial: Per finished trial: ``index``, ``ran``, the verdicts, ``error``.
    """

    expected: int
    per_trial: tuple[dict[str, Any], ...]

    @property
    def trials(self) -> int:
        """Finished trials (records or failure reports)."""
        return len(self.per_trial)

    @property
    def errored(self) -> int:
        """Trials that raised (counted as failures)."""
        return sum(not m["ran"] for m in self.per_trial)

    def count(self, criterion: str) -> int:
        """Trials meeting a criterion (a trial that raised meets none)."""
        ok = 0
        for m in self.per_trial:
            if not m["ran"]:
                continue
            if criterion == "all_ok":
                ok += all(m[c] for c, _ in CRITERIA[:-1])
            else:
                ok += bool(m[criterion])
        return ok

    def rows(self) -> list[dict[str, Any]]:
        """One row per criterion: satisfied, fraction, failures, 95% upper bound on P(failure)."""
        n = self.trials
        out = []
        for key, label in CRITERIA:
            ok = self.count(key)
            out.append(
                {
                    "criterion": label,
                    "satisfied": ok,
                    "trials": n,
                    "fraction": ok / n if n else float("nan"),
                    "failures": n - ok,
                    "upper_bound": clopper_pearson_upper(n - ok, n) if n else float("nan"),
                }
            )
        return out

    def markdown(self) -> str:
        """The table as GitHub Markdown, plus the margins and counts."""
        lines = [
            f"Trials: {self.trials} finished of {self.expected}"
            + (f" ({self.errored} raised, counted as failures)" if self.errored else ""),
            "",
            "| criterion | satisfied | fraction | failures | 95% upper bound on P(failure) |",
            "|---|---:|---:|---:|---:|",
        ]
        for row in self.rows():
            lines.append(
                f"| {row['criterion']} | {row['satisfied']}/{row['trials']} | "
                f"{row['fraction']:.3f} | {row['failures']} | {row['upper_bound']:.4f} |"
            )
        ran = [m for m in self.per_trial if m["ran"]]
        if ran:

            def worst(key: str) -> float:
                return min(m[key] for m in ran)

            events = {
                k: sum(max(0, m[k]) for m in ran) for k in ("collisions", "boundary", "actuator")
            }
            lines += [
                "",
                f"Worst over the trials: rho of an executed trajectory {worst('min_rho'):.4f} m, "
                f"h {worst('min_h'):.2e}, distance between two robots "
                f"{worst('min_distance'):.3f} m. "
                f"Re-plans: {sum(m['replans'] for m in ran)} in "
                f"{sum(m['replans'] > 0 for m in ran)} trials. Robotarium events: "
                f"{events['collisions']} collision, {events['boundary']} boundary, "
                f"{events['actuator']} actuator steps.",
            ]
        errors = [f"trial {m['index']}: {m['error']}" for m in self.per_trial if not m["ran"]]
        if errors:
            lines += ["", "Trials that raised:", *[f"- {e}" for e in errors[:10]]]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        """The per-criterion rows as CSV."""
        keys = ("criterion", "satisfied", "trials", "fraction", "failures", "upper_bound")
        lines = [",".join(keys)]
        for row in self.rows():
            lines.append(",".join(f'"{row[k]}"' if k == "criterion" else str(row[k]) for k in keys))
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the rows and the per-trial verdicts."""
        return {"expected": self.expected, "rows": self.rows(), "per_trial": list(self.per_trial)}


def collect(campaign_dir: Path | str, trials: int | None = None) -> PatrolSummary:
    """The patrol summary of a campaign folder (records and failure reports)."""
    from experiments.layout import CampaignLayout
    from stl_cbf.patrol.record import PatrolRecord

    layout = CampaignLayout(campaign_dir)
    if trials is None:
        trials = layout.expected_trials()
    per_trial = []
    for k in layout.finished_indices():
        if trials is not None and k >= trials:
            continue
        if layout.record_path(k).exists():
            verdicts = PatrolRecord.load(layout.record_path(k)).verdicts()
            per_trial.append({"index": k, "ran": True, "error": "", **verdicts})
        else:
            failure = json.loads(layout.failure_path(k).read_text("utf-8"))
            error = failure.get("error") or {}
            per_trial.append(
                {"index": k, "ran": False, "error": f"{error.get('type')}: {error.get('message')}"}
            )
    return PatrolSummary(expected=trials or len(per_trial), per_trial=tuple(per_trial))


def write_summary(campaign_dir: Path | str, trials: int | None = None) -> PatrolSummary:
    """Compute the patrol summary and save summary.{json,csv,md} atomically."""
    from experiments.layout import CampaignLayout

    layout = CampaignLayout(campaign_dir)
    summary = collect(campaign_dir, trials)
    atomic_write_json(layout.summary_file("json"), summary.to_dict())
    atomic_write_text(layout.summary_file("csv"), summary.csv())
    atomic_write_text(layout.summary_file("md"), summary.markdown())
    return summary


# --- figures ---------------------------------------------------------------------------------


def plot_trial(record, out: Path | str, dpi: int = 110, tube_every: float = 2.0) -> Path:
    """One trial's figure: arena, discs, regions, each robot's tube and path.

    Each robot (its colour): its regions A_i (light) and B_i (dark), its demonstration's centre
    line s_i(t) (dashed), its tube as discs of radius rho_i around s_i(t) every ``tube_every``
    seconds, and its executed path (solid; start: square, end: dot).

    Args:
        record: A ``PatrolRecord``.
        out: Image path (the format from its suffix).
        dpi: Resolution.
        tube_every: Seconds between drawn tube discs.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from stl_cbf.patrol.drawing import COLOURS, circle, draw_instance
    from stl_cbf.patrol.instance import Disc, PatrolInstance
    from stl_cbf.patrol.parameters import ARENA

    instance = PatrolInstance.from_dict(record.metadata["instance"])
    fig, ax = plt.subplots(figsize=(8.25, 5.4))
    ax.plot(
        [ARENA[0], ARENA[1], ARENA[1], ARENA[0], ARENA[0]],
        [ARENA[2], ARENA[2], ARENA[3], ARENA[3], ARENA[2]],
        "k-",
        lw=1.5,
    )
    draw_instance(ax, instance)
    step = max(1, round(tube_every / float(record.t[1] - record.t[0]))) if len(record) > 1 else 1
    for i in range(record.n_robots):
        colour = COLOURS[i % len(COLOURS)]
        ref = record.reference[:, :, i]
        ax.plot(ref[:, 0], ref[:, 1], "--", color=colour, lw=0.8)
        for k in range(0, len(record), step):
            disc = Disc(float(ref[k, 0]), float(ref[k, 1]), float(record.rho[k, i]))
            ax.plot(*circle(disc, 32), color=colour, lw=0.5, alpha=0.6)
        path = np.vstack([record.poses[:, :2, i], np.asarray(record.metadata["final_pose"])[:2, i]])
        ax.plot(path[:, 0], path[:, 1], "-", color=colour, lw=1.6)
        ax.plot(*path[0], "s", color=colour, ms=6)
        ax.plot(*path[-1], "o", color=colour, ms=6)
    v = record.verdicts()
    rho = record.metadata["executed_rho"]
    ax.set_title(
        f"seed {record.metadata.get('env_seed', '?')}: spec satisfied by "
        f"{sum(r >= 0 for r in rho)}/{len(rho)} robots (min rho {v['min_rho']:.3f} m), "
        f"min h {v['min_h']:.1e}, min distance {v['min_distance']:.2f} m, {v['replans']} re-plans",
        fontsize=9,
    )
    ax.set_aspect("equal")
    ax.set_xlim(ARENA[0] - 0.05, ARENA[1] + 0.05)
    ax.set_ylim(ARENA[2] - 0.05, ARENA[3] + 0.05)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def plot_campaign_trials(
    campaign: Path | str, out: Path | str | None = None, dpi: int = 110, **_: Any
) -> list[Path]:
    """``python -m experiments plot DIR`` on a patrol campaign: one figure per finished trial.

    Args:
        campaign: The campaign folder.
        out: Folder of the figures (default ``DIR/figures``).
        dpi: Resolution.
        **_: The maze plot's other options (``hardware``, ``zoom``, ``formats``, ...): unused.
    """
    from experiments.layout import CampaignLayout
    from stl_cbf.patrol.record import PatrolRecord

    layout = CampaignLayout(campaign)
    folder = Path(out) if out is not None else layout.figures_dir
    written = []
    for k in layout.finished_indices():
        if layout.record_path(k).exists():
            record = PatrolRecord.load(layout.record_path(k))
            written.append(plot_trial(record, folder / f"patrol_trial_{k:05d}.png", dpi))
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.patrol_campaign figures DIR [--trial K] [--out FOLDER]``."""
    parser = argparse.ArgumentParser(prog="python -m experiments.patrol_campaign")
    sub = parser.add_subparsers(dest="command", required=True)
    fig = sub.add_parser("figures", help="one figure per trial of a patrol campaign")
    fig.add_argument("campaign", type=Path)
    fig.add_argument("--trial", type=int, default=None, help="only this trial")
    fig.add_argument("--out", type=Path, default=None, help="folder (default DIR/figures)")
    fig.add_argument("--dpi", type=int, default=110, help="resolution, in [50, 600]")
    args = parser.parse_args(argv)
    if not 50 <= args.dpi <= 600:  # the range of plot.dpi (experiments.config.PlotConfig)
        print(f"error: --dpi {args.dpi}: give an integer in [50, 600]", file=sys.stderr)
        return 2
    from experiments.layout import CampaignLayout
    from stl_cbf.patrol.record import PatrolRecord

    layout = CampaignLayout(args.campaign)
    if not is_patrol_campaign(layout.path):
        print(f"error: {layout.path} is not a patrol campaign folder", file=sys.stderr)
        return 2
    indices = [args.trial] if args.trial is not None else layout.finished_indices()
    folder = args.out or layout.figures_dir
    for k in indices:
        path = layout.record_path(k)
        if not path.exists():
            print(f"error: trial {k} has no record in {layout.path}", file=sys.stderr)
            return 2
        print(plot_trial(PatrolRecord.load(path), folder / f"patrol_trial_{k:05d}.png", args.dpi))
    return 0


if __name__ == "__main__":
    sys.exit(main())
