"""Side-by-side criteria of simulated, hardware-like and returned (testbed) runs.

``python -m experiments compare-runs --sim DIR --hardware-like DIR --returned DIR`` (any of the
three, at least one) prints one table: per criterion of the campaign summary
(:data:`experiments.summary.CRITERIA`: ρ ≥ 0, h ≥ 0, OA > 0, goal reached, final path distance,
no Robotarium event, all), for each source the trials that satisfy it, and the exact one-sided 95%
Clopper–Pearson upper bound on the probability that a new trial fails it
(:func:`experiments.stats.clopper_pearson_upper`).

A source is either a campaign directory (``trials/trial_*.npz`` written by ``python -m experiments
run``; failed trials count as failures of every criterion) or a folder of trial records (``*.npy``
as main.py writes them, on the testbed or under ``python -m rps_shim run main.py --hardware-like``,
or ``*.npz``). Every criterion is computed from the record by
:func:`experiments.summary.trial_metrics`, the same function the campaign table uses.

What the columns mean differs in one respect: h and OA are what the controller computed from the
poses it was given. In a hardware-like run those are the *measured* (noisy) poses; the collision
and boundary counts (``no Robotarium event``) are judged on the true poses.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.summary import CONFIDENCE, CRITERIA, summarize, trial_metrics

#: (command-line option, column heading) of the three kinds of runs, in table order.
SOURCES: tuple[tuple[str, str], ...] = (
    ("sim", "simulated"),
    ("hardware_like", "hardware-like"),
    ("returned", "returned (testbed)"),
)


def load_source(path: Path | str):
    """The per-trial metrics of one source folder (campaign directory or folder of records).

    Raises:
        FileNotFoundError: if ``path`` is not a folder, or holds no trial record.
    """
    from experiments.summary import collect_metrics

    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: not a folder of trial records or a campaign directory")
    if (path / "trials").is_dir():
        metrics = collect_metrics(path)
    else:
        from experiments.plotting import load_records

        metrics = [trial_metrics(rec, k) for k, rec in enumerate(load_records(path))]
    if not metrics:
        raise FileNotFoundError(
            f"{path}: no trial records (*.npy from main.py, *.npz, or a campaign's trials/)"
        )
    return metrics


def compare(sources: dict[str, Path | str]) -> dict[str, Any]:
    """The comparison of the given sources (keys from :data:`SOURCES`).

    Returns:
        ``{"columns": [{"key", "heading", "path", "trials", "errored"}], "rows": [{"key",
        "criterion", "<source key>": {"satisfied", "trials", "failures", "fraction",
        "upper_bound"}}], "confidence": 0.95}``.

    Raises:
        ValueError: for an unknown source key or no source at all.
    """
    known = dict(SOURCES)
    unknown = sorted(set(sources) - set(known))
    if unknown:
        raise ValueError(f"unknown run kinds {unknown}; known: {', '.join(known)}")
    if not sources:
        raise ValueError("give at least one of --sim, --hardware-like, --returned")
    columns, summaries = [], {}
    for key, heading in SOURCES:
        if key not in sources:
            continue
        summary = summarize(load_source(sources[key]))
        summaries[key] = summary
        columns.append(
            {
                "key": key,
                "heading": heading,
                "path": str(sources[key]),
                "trials": summary.trials,
                "errored": summary.errored,
            }
        )
    rows = []
    for index, (criterion, label) in enumerate(CRITERIA):
        row: dict[str, Any] = {"key": criterion, "criterion": label}
        for key, summary in summaries.items():
            cell = summary.rows[index]
            row[key] = {k: cell[k] for k in ("satisfied", "trials", "failures", "fraction")}
            row[key]["upper_bound"] = cell["upper_bound"]
        rows.append(row)
    return {"columns": columns, "rows": rows, "confidence": CONFIDENCE}


def _cell(cell: dict[str, Any]) -> str:
    bound = cell["upper_bound"]
    bound_text = "n/a" if math.isnan(bound) else f"{bound:.3f}"
    return f"{cell['satisfied']}/{cell['trials']} ({cell['fraction']:.3f}; ≤ {bound_text})"


def markdown(table: dict[str, Any]) -> str:
    """The comparison as a GitHub Markdown table."""
    columns = table["columns"]
    confidence = round(100 * table["confidence"])
    lines = [
        f"Each cell: trials satisfying the criterion / trials (fraction; {confidence}% "
        "Clopper–Pearson upper bound on P(a new trial fails it)).",
        "",
        "| criterion | " + " | ".join(c["heading"] for c in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for row in table["rows"]:
        lines.append(
            f"| {row['criterion']} | " + " | ".join(_cell(row[c["key"]]) for c in columns) + " |"
        )
    lines.append("")
    for c in columns:
        failed = f", {c['errored']} raised (counted as failures)" if c["errored"] else ""
        lines.append(f"- {c['heading']}: {c['trials']} trials from {c['path']}{failed}")
    return "\n".join(lines) + "\n"


def csv_text(table: dict[str, Any]) -> str:
    """The comparison as CSV: one row per (criterion, source)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["criterion", "runs", "trials", "satisfied", "fraction", "upper_bound_95"])
    for row in table["rows"]:
        for c in table["columns"]:
            cell = row[c["key"]]
            writer.writerow(
                [row["criterion"], c["key"], cell["trials"], cell["satisfied"],
                 f"{cell['fraction']:.6f}", f"{cell['upper_bound']:.6f}"]
            )  # fmt: skip
    return buffer.getvalue()


def add_parser(sub: Any) -> None:
    """The ``compare-runs`` subcommand on ``python -m experiments``'s subparsers."""
    p = sub.add_parser(
        "compare-runs",
        help="side-by-side criteria of simulated, hardware-like and returned (testbed) runs",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("--sim", type=Path, help="campaign directory or folder of simulated records")
    p.add_argument(
        "--hardware-like",
        type=Path,
        help="campaign directory or folder of records of hardware-like runs (rps_shim)",
    )
    p.add_argument("--returned", type=Path, help="folder of the .npy records the testbed returned")
    p.add_argument("--format", choices=("markdown", "csv", "json"), default="markdown")
    p.add_argument("--out", type=Path, help="also write the table to this file")


def run(args: argparse.Namespace) -> int:
    """Print (and optionally save) the comparison; 2 if no source was given."""
    sources = {
        key: getattr(args, key) for key, _ in SOURCES if getattr(args, key, None) is not None
    }
    from experiments.patrol_campaign import is_patrol_campaign

    for key, path in sources.items():
        if is_patrol_campaign(path):
            print(
                f"error: compare-runs: --{key.replace('_', '-')} {path} is a patrol campaign; "
                "patrol campaigns are not supported by compare-runs (it compares maze records)",
                file=sys.stderr,
            )
            return 2
    try:
        table = compare(sources)
    except ValueError as exc:
        print(f"error: compare-runs: {exc}", file=sys.stderr)
        return 2
    text = {
        "markdown": markdown,
        "csv": csv_text,
        "json": lambda t: json.dumps(t, indent=2) + "\n",
    }[args.format](table)
    print(text, end="")
    if args.out is not None:
        from experiments.storage import atomic_write_text

        atomic_write_text(args.out, text)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.compare_runs ...`` (the same as the ``compare-runs`` subcommand)."""
    parser = argparse.ArgumentParser(prog="python -m experiments")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["compare-runs", *(sys.argv[1:] if argv is None else argv)])
    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
