"""Figure 3 of the paper (fig:sim_data), drawn from saved trial records only (never re-simulating).

Six panels, laid out as in the paper (3 rows x 2 columns)::

    rho(s,0) at every expert query        h(x(t),t) over time
    rho(s,0), zoom on [0, 0.02]           h(x(t),t), zoom on [0, 0.02]
    OA(x(t),t) over time                  P(x(t)) over time

Simulation trials in red, hardware trials (the .npy records main.py writes on the testbed, read
with ``TrialRecord.load``) in black. Written as PNG and PDF (line collections rasterized in the PDF
to keep it small), with the Agg backend: no display needed.

This module imports only numpy, matplotlib and ``stl_cbf.maze.record``; neither the simulator nor
the trial loop.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from experiments.storage import atomic_write_with

SIM_COLOR = "tab:red"
HARDWARE_COLOR = "black"


def load_records(
    directory: Path | str, patterns: Sequence[str] = ("*.npz", "*.npy"), limit: int = 0
):
    """Every TrialRecord in ``directory`` (sorted by file name), at most ``limit`` (0 = all)."""
    from stl_cbf.maze.record import TrialRecord

    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"{directory}: not a directory of trial records")
    paths = sorted({p for pattern in patterns for p in directory.glob(pattern)})
    paths = [p for p in paths if not p.name.startswith(".")]
    if limit:
        paths = paths[:limit]
    return [TrialRecord.load(p) for p in paths]


def campaign_records(campaign_dir: Path | str, limit: int = 0):
    """The finished simulation records of a campaign directory (``trials/*.npz``)."""
    from experiments.layout import CampaignLayout

    trials_dir = CampaignLayout(campaign_dir).trials_dir
    return load_records(trials_dir, patterns=("trial_*.npz",), limit=limit)


def _runs(t: np.ndarray, y: np.ndarray) -> list[np.ndarray]:
    """(M, 2) polylines of the finite stretches of y(t) (NaN breaks a line)."""
    finite = np.isfinite(y) & np.isfinite(t)
    if not finite.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], finite.astype(np.int8), [0]))))
    return [np.column_stack((t[a:b], y[a:b])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _lines(ax, records, field: str, color: str, width: float, alpha: float) -> None:
    from matplotlib.collections import LineCollection

    segments = []
    for record in records:
        segments += _runs(np.asarray(record.t, float), np.asarray(getattr(record, field), float))
    if segments:
        ax.add_collection(
            LineCollection(segments, colors=color, linewidths=width, alpha=alpha, rasterized=True)
        )


def _points(ax, records, color: str, size: float, alpha: float) -> None:
    ts, rhos = [], []
    for record in records:
        query = np.asarray(record.query, bool)
        ts.append(np.asarray(record.t, float)[query])
        rhos.append(np.asarray(record.rho, float)[query])
    if ts:
        t, rho = np.concatenate(ts), np.concatenate(rhos)
        ax.scatter(t, rho, s=size, c=color, alpha=alpha, linewidths=0, rasterized=True)


def query_counts(records) -> tuple[int, int]:
    """(expert queries, of which held: the expert's rho(s, 0) = 0), the summary's definition.

    The held count is the controller's ``counts["hold_queries"]`` (the expert's rho = 0, so
    h = 0 while the ego stays put); the recorded rho is not used for it where the count exists
    because ``reachable_hold`` records its own hold tube's rho > 0 at such a query. A record
    without counts falls back to its recorded rho == 0.
    """
    queries = held = 0
    for record in records:
        rho = np.asarray(record.rho, float)[np.asarray(record.query, bool)]
        queries += rho.size
        counts = record.metadata.get("counts", {}) if isinstance(record.metadata, dict) else {}
        held += int(counts["hold_queries"]) if "hold_queries" in counts else int(np.sum(rho == 0))
    return queries, held


def _t_max(groups) -> float:
    ends = [float(r.t[-1]) for records in groups for r in records if len(r)]
    return max(ends) if ends else 1.0


def figure3(sim_records, hardware_records=(), zoom: float = 0.02, title: str | None = None):
    """Draw the six panels of Figure 3.

    Args:
        sim_records: TrialRecords of the simulation trials (red).
        hardware_records: TrialRecords of hardware trials (black), drawn on top.
        zoom: Upper limit of the two magnified panels (the paper: 0.02).
        title: Figure title (default: the trial counts); the simulation trials' query counts
            (how many held: the expert's rho = 0, :func:`query_counts`) are appended.

    Returns:
        The matplotlib Figure (not shown; the caller saves it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    sim_records, hardware_records = list(sim_records), list(hardware_records)
    fig, axes = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True, layout="constrained")
    (ax_rho, ax_h), (ax_rho_zoom, ax_h_zoom), (ax_oa, ax_p) = axes
    groups = [
        (sim_records, SIM_COLOR, 0.35, 0.6, 4.0),
        (hardware_records, HARDWARE_COLOR, 0.8, 0.9, 5.0),
    ]
    for records, color, alpha, width, size in groups:
        if not records:
            continue
        for ax in (ax_rho, ax_rho_zoom):
            _points(ax, records, color, size, alpha)
        for ax in (ax_h, ax_h_zoom):
            _lines(ax, records, "h", color, width, alpha)
        _lines(ax_oa, records, "oa", color, width, alpha)
        _lines(ax_p, records, "path_distance", color, width, alpha)

    t_max = _t_max([sim_records, hardware_records])
    for ax in axes.flat:
        ax.set_xlim(0.0, t_max)
        ax.grid(True, linewidth=0.3, alpha=0.5)
    for ax in (ax_rho, ax_h, ax_oa):
        ax.autoscale(axis="y")
        ax.axhline(0.0, color="0.3", linewidth=0.8, linestyle="--")
    for ax in (ax_rho_zoom, ax_h_zoom):
        ax.set_ylim(-0.05 * zoom, zoom)
        ax.axhline(0.0, color="0.3", linewidth=0.8, linestyle="--")
    ax_p.axhline(0.2, color="0.3", linewidth=0.8, linestyle=":")
    ax_p.set_ylim(bottom=0.0)
    ax_rho.set_ylabel(r"$\rho_\psi(s,0)$")
    ax_rho_zoom.set_ylabel(r"$\rho_\psi(s,0)$ (zoom)")
    ax_h.set_ylabel(r"$h^s_\psi(x(t),t)$")
    ax_h_zoom.set_ylabel(r"$h^s_\psi(x(t),t)$ (zoom)")
    ax_oa.set_ylabel(r"$OA(x(t),t)$ [m]")
    ax_p.set_ylabel(r"$P_\odot(x(t))$ [m]")
    ax_rho.set_title("expert robustness at every query")
    ax_h.set_title("barrier function")
    ax_oa.set_title("obstacle avoidance")
    ax_p.set_title("path distance to the goal")
    for ax in (ax_oa, ax_p):
        ax.set_xlabel("time [s]")
    for ax in (ax_rho, ax_h, ax_oa):
        ax.relim()
        ax.autoscale_view(scalex=False)
    handles = [Line2D([], [], color=SIM_COLOR, label=f"simulation ({_trials(sim_records)})")]
    if hardware_records:
        handles.append(
            Line2D([], [], color=HARDWARE_COLOR, label=f"hardware ({_trials(hardware_records)})")
        )
    # below the panels: above them it ran into a long title
    fig.legend(handles=handles, loc="outside lower center", ncols=2, frameon=False)
    queries, held = query_counts(sim_records)
    fig.suptitle(
        (
            title
            or f"Figure 3: {_trials(sim_records, 'simulation')}"
            + (f", {_trials(hardware_records, 'hardware')}" if hardware_records else "")
        )
        + f"; {queries} expert queries, {held} held (the expert's rho = 0)",
        x=0.01,
        ha="left",
    )
    return fig


def _trials(records: list, kind: str = "") -> str:
    """``"1 hardware trial"``, ``"4 hardware trials"``: a count of trials, singular for one."""
    words = " ".join(w for w in (kind, "trial" if len(records) == 1 else "trials") if w)
    return f"{len(records)} {words}"


def save_figure(
    fig, stem: Path | str, formats: Sequence[str] = ("png", "pdf"), dpi: int = 150
) -> list[Path]:
    """Save ``fig`` as ``stem.<format>`` for every format, each file written atomically."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        atomic_write_with(path, lambda handle, fmt=fmt: fig.savefig(handle, format=fmt, dpi=dpi))
        written.append(path)
    return written


def plot_campaign(
    campaign_dir: Path | str,
    hardware: Path | str | None = None,
    out: Path | str | None = None,
    zoom: float = 0.02,
    formats: Sequence[str] = ("png", "pdf"),
    dpi: int = 150,
    max_trials: int = 0,
) -> list[Path]:
    """Draw Figure 3 of a campaign directory (plus optional hardware records) and save it.

    Args:
        campaign_dir: A directory written by ``python -m experiments run``.
        hardware: A folder of hardware .npy records (main.py on the testbed), drawn in black.
        out: Output stem (default ``<campaign_dir>/figures/fig3``).
        zoom: Upper limit of the magnified panels.
        formats: File formats.
        dpi: Raster resolution.
        max_trials: Draw at most this many simulation trials (0 = all).

    Returns:
        The files written.

    Raises:
        FileNotFoundError: If the campaign has no finished trial record.
        HardwareRecordError: If ``hardware`` is not a folder of sound records (the file named).
    """
    import matplotlib

    from experiments.hardware_records import load_hardware_records

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    campaign_dir = Path(campaign_dir)
    sim = campaign_records(campaign_dir, limit=max_trials)
    if not sim:
        raise FileNotFoundError(
            f"{campaign_dir}: no finished trial records (trials/trial_*.npz); run "
            "`python -m experiments run CONFIG --out DIR` first"
        )
    # every hardware file content-checked first: a bad one is named (HardwareRecordError)
    hw = load_hardware_records(hardware) if hardware is not None else []
    name = campaign_dir.name
    from experiments.layout import CampaignLayout

    config_path = CampaignLayout(campaign_dir).config_file
    if config_path.exists():
        name = json.loads(config_path.read_text("utf-8"))["campaign"]["name"]
    title = f"{name}: {_trials(sim, 'simulation')} (red)" + (
        f", {_trials(hw, 'hardware')} (black)" if hw else ""
    )
    fig = figure3(sim, hw, zoom=zoom, title=title)
    try:
        stem = Path(out) if out is not None else CampaignLayout(campaign_dir).figure_stem()
        if stem.suffix in (".png", ".pdf", ".svg"):
            stem = stem.with_suffix("")
        return save_figure(fig, stem, formats=formats, dpi=dpi)
    finally:
        plt.close(fig)
