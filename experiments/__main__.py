"""Command line: ``python -m experiments COMMAND`` (run, ablation, plot, table, animate, still,
configs, keys, compare-runs).

Examples (from the repository root)::

    python -m experiments run paper_fig3                  # 145 trials, every core
    python -m experiments run quick --workers 2 --out /tmp/q --set trial.duration=5
    python -m experiments run stress --dask tcp://scheduler:8786
    python -m experiments ablation --trials 145 --seed 12   # experiments/ablation.py
    python -m experiments plot campaigns/paper_fig3 --hardware testbed_records/
    python -m experiments table campaigns/paper_fig3
    python -m experiments animate campaigns/paper_fig3 --trial 3
    python -m experiments still campaigns/paper_fig3 --trial 3 --out docs/figures/trial.png

Exit codes: 0 success; 1 a runtime failure (some trials failed, nothing to draw, a bad trial
file, disk full, a folder that cannot be written, a lost or unreachable Dask scheduler); 2 a usage
or config error (also a campaign folder that does not exist); 130 interrupted (rerun the same
command to resume). Every error is one line on stderr saying what was wrong, the value and what
to do; ``--traceback`` (or the environment
variable ``STL_CBF_TRACEBACK=1``) prints the full trace as well.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
import traceback
from pathlib import Path

TRACEBACK_VARIABLE = "STL_CBF_TRACEBACK"


def _common() -> argparse.ArgumentParser:
    """Options every command takes (before or after the command name)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--traceback",
        action="store_true",
        default=argparse.SUPPRESS,
        help=f"on an error, print the full trace too (or set {TRACEBACK_VARIABLE}=1)",
    )
    return common


def _parser() -> argparse.ArgumentParser:
    common = _common()
    parser = argparse.ArgumentParser(
        prog="python -m experiments",
        description="Campaigns of maze trials (Section V): run, plot Figure 3, tables, animations.",
        parents=[common],
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add = sub.add_parser

    def add_parser(name, **kwargs):
        return _add(name, parents=[common], **kwargs)

    sub.add_parser = add_parser  # every command takes the common options

    run = sub.add_parser("run", help="run (or resume) a campaign of trials from a TOML config")
    run.add_argument("config", help="a TOML path or a shipped config name (listed by: configs)")
    run.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: every core; 1 = in this process)",
    )
    run.add_argument(
        "--out", type=Path, default=None, help="campaign directory (default campaigns/<name>)"
    )
    run.add_argument(
        "--dask",
        metavar="ADDRESS",
        default=None,
        help="run on a Dask distributed scheduler, e.g. tcp://host:8786 (a host alone: port 8786) "
        "(workers need this repository on their path; any --nthreads)",
    )
    run.add_argument(
        "--dask-timeout",
        type=float,
        default=20.0,
        metavar="SECONDS",
        help="how long to wait for the Dask scheduler to answer (default 20)",
    )
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a config value (TOML syntax), repeatable",
    )
    run.add_argument("--retry-failed", action="store_true", help="also rerun trials that raised")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-table", action="store_true", help="do not print the summary table")

    ablation = sub.add_parser(
        "ablation", help="paper_literal, ours, and ours with each addition off, on one seed"
    )
    ablation.add_argument("--trials", type=int, default=None, help="trials per variant (145)")
    ablation.add_argument("--seed", type=int, default=None, help="campaign seed (default 12)")
    ablation.add_argument(
        "--out", type=Path, default=None, help="folder (default campaigns/ablation_seed<S>)"
    )
    ablation.add_argument("--workers", type=int, default=None, help="local worker processes")
    ablation.add_argument(
        "--variant", dest="only", action="append", default=None, help="run only this variant"
    )
    ablation.add_argument("--no-progress", action="store_true", help="no progress bars")

    plot = sub.add_parser("plot", help="draw Figure 3 from a campaign's saved records")
    plot.add_argument("campaign", type=Path, help="campaign directory")
    plot.add_argument(
        "--hardware",
        type=Path,
        default=None,
        help="folder of hardware .npy records (main.py on the testbed), drawn black",
    )
    plot.add_argument(
        "--out", type=Path, default=None, help="output stem (default <campaign>/figures/fig3)"
    )
    plot.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="plot.KEY=VALUE",
        help="override a [plot] value, e.g. plot.formats='[\"png\"]'",
    )

    table = sub.add_parser("table", help="print (and save) the summary table of a campaign")
    table.add_argument("campaign", type=Path, help="campaign directory")
    table.add_argument("--format", choices=("markdown", "csv", "json"), default="markdown")

    for name, help_ in (
        ("animate", "movie of one trial (GIF, or MP4 with ffmpeg)"),
        ("still", "one picture of a trial: maze, obstacles, tube, ego path"),
    ):
        cmd = sub.add_parser(name, help=help_)
        cmd.add_argument("campaign", type=Path, help="campaign directory (or a record file)")
        cmd.add_argument("--trial", type=int, default=0, help="trial index K (default 0)")
        cmd.add_argument("--out", type=Path, default=None, help="output file")
        cmd.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="animation.KEY=VALUE",
            help="override an [animation] value",
        )
        if name == "still":
            cmd.add_argument(
                "--time",
                type=float,
                default=None,
                help="experiment time [s] of the snapshot (default: the end)",
            )

    from experiments.compare_runs import add_parser as add_compare_runs

    add_compare_runs(sub)  # compare-runs: experiments/compare_runs.py
    sub.add_parser("configs", help="list the shipped configs and what each reproduces")
    sub.add_parser("keys", help="list every config key with its default and allowed values")
    return parser


def _saved_section(campaign: Path, section: str, overrides: list[str]):
    """The [plot]/[animation] section saved with a campaign, with --set overrides applied."""
    from experiments import config as cfg
    from experiments.layout import CampaignLayout

    saved = {}
    path = CampaignLayout(campaign).config_file
    if campaign.is_dir() and path.exists():
        saved = dict(json.loads(path.read_text("utf-8")).get(section, {}))
    for text in overrides:
        sec, key, value = cfg.parse_override(text)
        if sec != section:
            raise cfg.ConfigError(f"--set {text!r}: only [{section}] keys can be set here")
        saved[key] = value
    cls = cfg._SECTIONS[section]
    return cfg._validate_section(cls, saved, f"[{section}]")


def _cmd_run(args) -> int:
    from experiments.config import load_config
    from experiments.runner import run_campaign

    config = load_config(args.config, args.overrides)
    try:
        report = run_campaign(
            config,
            out=args.out,
            workers=args.workers,
            dask=args.dask,
            dask_timeout=args.dask_timeout,
            retry_failed=args.retry_failed,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        print("\ninterrupted: rerun the same command to resume", file=sys.stderr)
        return 130
    from experiments.summary import write_summary

    if not args.no_table:
        print(write_summary(report.path).markdown())
    simulated = (  # nothing simulated (all done, or no trial planned): no ratio, never NaN
        f"{report.sim_time:.0f} s simulated "
        f"({report.wall_time / report.sim_time:.4f} s wall per simulated s)"
        if report.sim_time
        else "nothing simulated"
    )
    print(
        f"{report.path}: {report.ran} trials run ({report.skipped} already done) with "
        f"{report.backend}"
        + (f" x{report.workers}" if report.workers > 1 else "")
        + f" in {report.wall_time:.1f} s wall, {simulated}; failed trials: {report.failures}",
        file=sys.stderr,
    )
    return 1 if report.failures else 0


def _cmd_ablation(args) -> int:
    from experiments import ablation

    seed = ablation.REPORT_SEED if args.seed is None else args.seed
    trials = ablation.DEFAULT_TRIALS if args.trials is None else args.trials
    try:
        results = ablation.run_ablation(
            seed,
            trials,
            args.out,
            workers=args.workers,
            progress=not args.no_progress,
            only=args.only,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(ablation.markdown(results, seed), end="")
    return 0


def _cmd_plot(args) -> int:
    from experiments.layout import CampaignLayout
    from experiments.plotting import plot_campaign

    CampaignLayout(args.campaign).require_sound()
    options = _saved_section(args.campaign, "plot", args.overrides)
    from experiments.patrol_campaign import is_patrol_campaign, plot_campaign_trials

    patrol = is_patrol_campaign(args.campaign)  # one figure per trial (docs/patrol.md)
    if patrol and args.hardware is not None:
        from experiments.config import ConfigError

        raise ConfigError(
            f"--hardware {args.hardware}: patrol campaigns are not supported by plot "
            "--hardware (it overlays maze testbed runs); drop --hardware"
        )
    written = (plot_campaign_trials if patrol else plot_campaign)(
        args.campaign,
        hardware=args.hardware,
        out=args.out,
        zoom=options.zoom,
        formats=options.formats,
        dpi=options.dpi,
        max_trials=options.max_trials,
    )
    for path in written:
        print(path)
    if args.hardware is not None and not patrol:
        # the figure draws the returned runs; their criteria side by side are compare-runs'
        # (docs/deploy.md "What comes back")
        import shlex

        print(
            "criteria side by side: python -m experiments compare-runs --sim "
            f"{shlex.quote(str(args.campaign))} --returned {shlex.quote(str(args.hardware))}"
        )
    return 0


def _cmd_table(args) -> int:
    from experiments.layout import CampaignLayout
    from experiments.summary import collect_metrics, summarize, write_summary

    layout = CampaignLayout(args.campaign)
    layout.require_sound()
    try:
        summary = write_summary(layout.path)
    except OSError as exc:  # a read-only folder or a full disk: the table is still printed
        trials = layout.expected_trials()
        summary = summarize(collect_metrics(layout.path, trials), expected=trials)
        print(
            f"warning: the summary files were not saved ({_os_error(exc)}); printing only",
            file=sys.stderr,
        )
    if args.format == "markdown":
        print(summary.markdown(), end="")
    elif args.format == "csv":
        print(summary.csv(), end="")
    else:
        print(
            json.dumps({k: v for k, v in summary.to_dict().items() if k != "per_trial"}, indent=2)
        )
    return 0


def _cmd_animate(args, still: bool) -> int:
    from experiments.animation import animate_trial, still_picture
    from experiments.config import ConfigError
    from experiments.layout import CampaignLayout
    from experiments.patrol_campaign import is_patrol_campaign

    if is_patrol_campaign(args.campaign):  # patrol records have their own figure command
        raise ConfigError(
            f"{args.campaign} is a patrol campaign; {args.command} draws maze campaigns only: "
            f"draw a patrol trial with python -m experiments.patrol_campaign figures "
            f"{args.campaign} --trial {args.trial}"
        )
    if not args.campaign.is_file():
        layout = CampaignLayout(args.campaign)
        layout.require_sound(only=args.trial)
        trials = layout.expected_trials()
        if args.trial < 0 or (trials is not None and args.trial >= trials):
            from experiments.config import ConfigError

            valid = f"0..{trials - 1}" if trials else "0 or more"
            raise ConfigError(
                f"--trial {args.trial}: {args.campaign} has trials {valid}; give one of them"
            )
    options = _saved_section(args.campaign, "animation", args.overrides)
    if still:
        path = still_picture(
            args.campaign, args.trial, out=args.out, time=args.time, dpi=options.dpi * 2
        )
    else:
        path = animate_trial(args.campaign, args.trial, out=args.out, options=options)
    print(path)
    return 0


def _cmd_configs() -> int:
    from experiments.config import CONFIG_DIR, load_config

    for path in sorted(CONFIG_DIR.glob("*.toml")):
        config = load_config(path)
        print(
            f"{path.stem:<12} {config.campaign.trials:>6} trials  "
            f"reproduces: {config.campaign.reproduces}"
        )
    return 0


def _os_error(exc: OSError) -> str:
    """One line for an OSError: the file, what happened and what to do."""
    where = f"{exc.filename}: " if exc.filename else ""
    what = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        return f"{where}{what} (disk full): free space there or choose another --out"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"{where}{what} (a read-only folder?): make it writable or choose another --out"
    return f"{where}{what}"


def describe_error(exc: BaseException) -> tuple[int, str]:
    """``(exit status, one-line message)`` of an error a command raised.

    Exit status 2 for usage and config errors, 1 for runtime failures (see the module docstring).
    """
    from experiments.config import ConfigError
    from experiments.layout import NotACampaignError, TrialFilesError
    from experiments.runner import CampaignError

    if isinstance(exc, ConfigError):
        return 2, str(exc)
    if isinstance(exc, CampaignError):
        return exc.exit_status, str(exc)
    if isinstance(exc, NotACampaignError):
        return exc.exit_status, str(exc)  # a usage error, like a missing --hardware folder
    if isinstance(exc, TrialFilesError) or (isinstance(exc, OSError) and exc.errno is None):
        return 1, str(exc)  # our own message (e.g. "not a campaign folder")
    if isinstance(exc, OSError):
        saved = "; the files saved before are intact (rerun the same command to resume)"
        return 1, _os_error(exc) + saved
    text = " ".join(str(exc).split())
    text = text if len(text) <= 300 else text[:297] + "..."
    return 1, (
        f"unexpected {type(exc).__name__}: {text}; rerun with --traceback (or "
        f"{TRACEBACK_VARIABLE}=1) for the full trace"
    )


_COMMANDS = {
    "run": _cmd_run,
    "ablation": _cmd_ablation,
    "plot": _cmd_plot,
    "table": _cmd_table,
    "animate": lambda args: _cmd_animate(args, still=False),
    "still": lambda args: _cmd_animate(args, still=True),
    "configs": lambda args: _cmd_configs(),
    "keys": lambda args: _cmd_keys(),
    "compare-runs": lambda args: _cmd_compare_runs(args),
}


def _cmd_compare_runs(args: argparse.Namespace) -> int:
    from experiments.compare_runs import run as compare_runs

    return compare_runs(args)


def _cmd_keys() -> int:
    from experiments.config import describe_keys

    print(describe_keys())
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit code (see the module docstring)."""
    args = _parser().parse_args(argv)
    full_trace = getattr(args, "traceback", False) or os.environ.get(
        TRACEBACK_VARIABLE, ""
    ).strip() not in ("", "0")
    try:
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("\ninterrupted: rerun the same command to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # every error ends as one line (and the trace on request)
        status, message = describe_error(exc)
        if full_trace:
            traceback.print_exc()
        print(f"error: {message}", file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
