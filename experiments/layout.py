"""The campaign folder: where every file of a campaign lives, and which trial files are sound.

One :class:`CampaignLayout` names every path; the runner, the summary, the plots and the
animations all derive their paths from it::

    campaign.json          format version + what determines results (seed, resolved [trial])
    config.json            the resolved config of the latest session (all defaults filled in)
    versions.json          Python, platform, package versions, git commit of the code
    seeds.json             campaign seed and, per trial, the env seed and simulator seed
    sessions.json          one entry per run session (workers, backend, wall time, trials run)
    trials/trial_00000.npz one TrialRecord per finished trial (TrialRecord.save_npz format)
    trials/trial_00007.failed.json   a trial that raised or timed out: error, message, traceback
    quarantine/            trial files found unreadable or of another experiment, moved aside
                           (never deleted) with a ``.why.json`` note each; the trial is rerun
    summary.json / summary.csv / summary.md   the summary table (see experiments.summary)
    figures/fig3.png       ``plot``; figures/trial_3.png ``still``; animations/trial_3.gif

A trial counts as finished iff its ``.npz`` (or ``.failed.json``) exists *and* passes
:meth:`CampaignLayout.check_record` (or :meth:`~CampaignLayout.check_failure`): the file reads
completely (every array, CRC-checked), it is the record of this trial (its env seed) and of this
experiment (its parameters equal the config's ``[trial]`` section, defaults filled in).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import shlex
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

TRIALS_DIR = "trials"
QUARANTINE_DIR = "quarantine"
#: Record-parameter fields that differ between trials by design (not part of the experiment).
PER_TRIAL_FIELDS = ("env_seed",)


def trial_seeds(campaign_seed: int, index: int) -> tuple[int, int]:
    """The two seeds of trial ``index``: (environment seed, simulator seed).

    Both come from ``np.random.SeedSequence([campaign_seed, index]).generate_state(2)`` (uint32),
    so they depend on nothing but the campaign seed and the index.

    Args:
        campaign_seed: ``[campaign] seed`` (>= 0).
        index: Trial index k (>= 0).

    Returns:
        ``(env_seed, sim_seed)``, each in [0, 2**32).
    """
    if campaign_seed < 0 or index < 0:
        raise ValueError(
            f"seeds need campaign_seed >= 0 and index >= 0, got {campaign_seed}, {index}"
        )
    state = np.random.SeedSequence([int(campaign_seed), int(index)]).generate_state(2, np.uint32)
    return int(state[0]), int(state[1])


def trial_name(index: int) -> str:
    """``7`` -> ``"trial_00007"`` (file stem of trial 7)."""
    return f"trial_{index:05d}"


@dataclasses.dataclass(frozen=True)
class Expectation:
    """What every record of one experiment must hold.

    Attributes:
        seed: ``[campaign] seed`` (trial k's env seed is ``trial_seeds(seed, k)[0]``).
        trial: The resolved ``[trial]`` section (``ExperimentConfig.results_key()["trial"]``).
    """

    seed: int
    trial: Mapping[str, Any]
    hardware_like: Mapping[str, Any] | None = None  # [hardware_like] (None: the ideal shim)

    @classmethod
    def from_results_key(cls, key: Mapping[str, Any]) -> Expectation:
        """From ``ExperimentConfig.results_key()`` (or the one saved in ``campaign.json``)."""
        hardware = json.loads(json.dumps(key.get("hardware_like")))
        return cls(int(key["seed"]), json.loads(json.dumps(key["trial"])), hardware)


@dataclasses.dataclass(frozen=True)
class BadTrialFile:
    """A trial file that does not pass its check.

    Attributes:
        index: Trial index k.
        path: The file.
        reason: What is wrong, in one line.
    """

    index: int
    path: Path
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


class TrialFilesError(RuntimeError):
    """Trial files of a campaign that cannot be read or belong elsewhere (exit status 1)."""

    exit_status = 1


class NotACampaignError(FileNotFoundError):
    """A path given as a campaign folder that is none (missing, a file, no campaign in it): a
    usage error (exit status 2)."""

    exit_status = 2


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """``["duration: 2.0 -> 3.0", ...]``: the leaves where two JSON-like values differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += _differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix.rstrip('.')}: {old!r} -> {new!r}"]


class CampaignLayout:
    """Every path of one campaign folder, and the checks of its trial files.

    Args:
        path: The campaign folder (``--out``; need not exist yet).
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"CampaignLayout({str(self.path)!r})"

    # --- paths -------------------------------------------------------------------------------

    @property
    def trials_dir(self) -> Path:
        """``trials/``: one file per finished trial."""
        return self.path / TRIALS_DIR

    @property
    def quarantine_dir(self) -> Path:
        """``quarantine/``: bad trial files moved aside."""
        return self.path / QUARANTINE_DIR

    @property
    def campaign_file(self) -> Path:
        """``campaign.json``: format and results key, written once."""
        return self.path / "campaign.json"

    @property
    def config_file(self) -> Path:
        """``config.json``: the resolved config of the latest session."""
        return self.path / "config.json"

    @property
    def versions_file(self) -> Path:
        """``versions.json``."""
        return self.path / "versions.json"

    @property
    def seeds_file(self) -> Path:
        """``seeds.json``."""
        return self.path / "seeds.json"

    @property
    def sessions_file(self) -> Path:
        """``sessions.json``."""
        return self.path / "sessions.json"

    def summary_file(self, fmt: str) -> Path:
        """``summary.json`` / ``summary.csv`` / ``summary.md``."""
        if fmt not in ("json", "csv", "md"):
            raise ValueError(f"summary format {fmt!r}: use 'json', 'csv' or 'md'")
        return self.path / f"summary.{fmt}"

    @property
    def figures_dir(self) -> Path:
        """``figures/``."""
        return self.path / "figures"

    def figure_stem(self) -> Path:
        """``figures/fig3`` (``plot`` adds ``.png``, ``.pdf``)."""
        return self.figures_dir / "fig3"

    def still_path(self, index: int) -> Path:
        """``figures/trial_3.png``."""
        return self.figures_dir / f"trial_{index}.png"

    def animation_path(self, index: int, fmt: str) -> Path:
        """``animations/trial_3.gif``."""
        return self.path / "animations" / f"trial_{index}.{fmt}"

    def record_path(self, index: int) -> Path:
        """``trials/trial_00007.npz``."""
        return self.trials_dir / f"{trial_name(index)}.npz"

    def failure_path(self, index: int) -> Path:
        """``trials/trial_00007.failed.json``."""
        return self.trials_dir / f"{trial_name(index)}.failed.json"

    # --- what is there -----------------------------------------------------------------------

    def status(self, index: int) -> str:
        """``"done"``, ``"failed"`` or ``"todo"`` from the files alone (no content check)."""
        if self.record_path(index).exists():
            return "done"
        if self.failure_path(index).exists():
            return "failed"
        return "todo"

    def finished_indices(self) -> list[int]:
        """Indices with a record or a failure report, sorted."""
        indices = set()
        if not self.trials_dir.is_dir():
            return []
        for path in self.trials_dir.glob("trial_*"):
            stem = path.name.split(".", 1)[0]
            if path.name.endswith((".npz", ".failed.json")) and stem[6:].isdigit():
                indices.add(int(stem[6:]))
        return sorted(indices)

    def record_paths(self) -> list[Path]:
        """Every ``trials/trial_*.npz``, sorted by index."""
        return [p for k in self.finished_indices() if (p := self.record_path(k)).exists()]

    def saved_results_key(self) -> dict[str, Any] | None:
        """The results key in ``campaign.json`` (None without one)."""
        if not self.campaign_file.exists():
            return None
        return json.loads(self.campaign_file.read_text(encoding="utf-8")).get("results_key")

    def rerun_command(self) -> str:
        """The ``run`` command that resumes this campaign: its config (a shipped one by name) and
        ``--set`` overrides as ``config.json`` saved them, ``CONFIG`` where that is unknown."""
        try:
            saved = json.loads(self.config_file.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            saved = {}
        saved = saved if isinstance(saved, dict) else {}
        source, config = saved.get("source"), "CONFIG"
        if isinstance(source, str) and source.endswith(".toml"):
            shipped = Path(__file__).with_name("configs") / Path(source).name
            same = shipped.is_file() and Path(source).resolve() == shipped.resolve()
            config = Path(source).stem if same else shlex.quote(source)
        sets = [o for o in saved.get("overrides", []) if isinstance(o, str)]
        tail = "".join(f" --set {shlex.quote(o)}" for o in sets)
        return f"python -m experiments run {config} --out {shlex.quote(str(self.path))}{tail}"

    def expected_trials(self) -> int | None:
        """``[campaign] trials`` of the latest session (``config.json``), or None."""
        if not self.config_file.exists():
            return None
        return int(json.loads(self.config_file.read_text("utf-8"))["campaign"]["trials"])

    # --- checks ------------------------------------------------------------------------------

    def check_record(self, index: int, expect: Expectation | None = None) -> str | None:
        """Why trial ``index``'s record is not sound, or None if it is.

        Reads every array (a truncated or corrupted .npz fails its zip CRC here), then checks
        that the record is trial ``index``'s (env seed) and of the experiment ``expect``
        (parameters; ``env_seed`` excepted).
        """
        from experiments.patrol_campaign import is_patrol_record, load_record
        from stl_cbf.maze.record import TrialRecord

        path = self.record_path(index)
        try:  # reads every array in full: zip CRCs checked
            record = load_record(path) if is_patrol_record(path) else TrialRecord.load(path)
        except Exception as exc:  # any reader error means the same: not a usable record
            return f"unreadable ({type(exc).__name__}: {str(exc)[:200]})"
        if expect is None:
            return None
        meta = record.metadata
        env_seed = trial_seeds(expect.seed, index)[0]
        if meta.get("env_seed") != env_seed:
            return (
                f"holds env seed {meta.get('env_seed')!r}, trial {index} of campaign seed "
                f"{expect.seed} has {env_seed}"
            )
        params = {k: v for k, v in (meta.get("params") or {}).items() if k not in PER_TRIAL_FIELDS}
        differences = _differences(params, dict(expect.trial))
        if differences:
            return "made with other trial parameters (" + "; ".join(differences[:3]) + ")"
        hardware = _differences(meta.get("hardware_like"), expect.hardware_like)
        if hardware:
            return "made with another [hardware_like] section (" + "; ".join(hardware[:3]) + ")"
        return None

    def check_failure(self, index: int, expect: Expectation | None = None) -> str | None:
        """Why trial ``index``'s failure report is not sound, or None if it is."""
        path = self.failure_path(index)
        try:
            report = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(report, dict) or report.get("index") != index:
                return f"is not the failure report of trial {index}"
        except (OSError, ValueError) as exc:
            return f"unreadable ({type(exc).__name__}: {str(exc)[:200]})"
        if expect is not None:
            env_seed = trial_seeds(expect.seed, index)[0]
            if report.get("env_seed") != env_seed:
                return f"holds env seed {report.get('env_seed')!r}, trial {index} has {env_seed}"
            saved = report.get("trial")
            if saved is not None and _differences(saved, dict(expect.trial)):
                diffs = _differences(saved, dict(expect.trial))
                return "made with other trial parameters (" + "; ".join(diffs[:3]) + ")"
        return None

    def bad_files(
        self, expect: Expectation | None = None, below: int | None = None
    ) -> list[BadTrialFile]:
        """Every trial file (of index < ``below``) that fails its check, in index order."""
        bad = []
        for k in self.finished_indices():
            if below is not None and k >= below:
                continue
            if self.record_path(k).exists():
                why = self.check_record(k, expect)
                if why:
                    bad.append(BadTrialFile(k, self.record_path(k), why))
            if self.failure_path(k).exists():
                why = self.check_failure(k, expect)
                if why:
                    bad.append(BadTrialFile(k, self.failure_path(k), why))
        return bad

    def quarantine(self, bad: BadTrialFile) -> Path:
        """Move a bad trial file into ``quarantine/`` (never deleted), with a ``.why.json`` note.

        Returns:
            Where the file is now (``quarantine/trial_00002.npz``, or ``...-1.npz`` if taken).
        """
        from experiments.storage import atomic_write_json

        self.quarantine_dir.mkdir(exist_ok=True)
        name = bad.path.name
        stem, dot, suffix = name.partition(".")
        target = self.quarantine_dir / name
        n = 0
        while target.exists():
            n += 1
            target = self.quarantine_dir / f"{stem}-{n}{dot}{suffix}"
        os.replace(bad.path, target)
        atomic_write_json(
            target.with_name(target.name + ".why.json"),
            {
                "index": bad.index,
                "was": str(bad.path),
                "reason": bad.reason,
                "moved": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            },
        )
        return target

    def require_sound(self, only: int | None = None) -> None:
        """Raise :class:`TrialFilesError` naming every bad trial file (``only``: that trial's).

        The experiment is the one in ``campaign.json`` (without one, files are only read).
        """
        if not self.path.is_dir():
            what = "a file" if self.path.exists() else "no such directory"
            raise NotACampaignError(
                f"{self.path}: not a campaign folder ({what}); pass the folder "
                "`python -m experiments run` wrote (default campaigns/<name>)"
            )
        if not (self.campaign_file.is_file() or self.trials_dir.is_dir()):
            raise NotACampaignError(
                f"{self.path}: not a campaign folder (no {self.campaign_file.name} and no "
                f"{TRIALS_DIR}/); pass the folder `python -m experiments run` wrote "
                "(default campaigns/<name>)"
            )
        key = self.saved_results_key()
        expect = Expectation.from_results_key(key) if key else None
        bad = self.bad_files(expect)
        if only is not None:
            bad = [b for b in bad if b.index == only]
        if bad:
            listed = "; ".join(str(b.path.relative_to(self.path)) + " " + b.reason for b in bad[:3])
            more = f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
            raise TrialFilesError(
                f"{self.path}: {len(bad)} bad trial file(s): {listed}{more}; rerun the campaign "
                f"({self.rerun_command()}) to move them to "
                f"{QUARANTINE_DIR}/ and redo those trials"
            )
