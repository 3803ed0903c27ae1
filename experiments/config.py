"""Campaign configs: TOML files read into frozen, typed dataclasses.

A config has four sections (``[trial]`` is the only one that changes results besides the seed)::

    [campaign]            # what to run and which figure/table it reproduces
    name = "paper_fig3"
    reproduces = "Figure 3 (fig:sim_data): 145 simulation trials"
    trials = 145          # number of trials, in [1, 1000000]
    seed = 0              # campaign seed; trial k uses SeedSequence([seed, k])

    [trial]               # any field of stl_cbf.maze.trial.TrialParameters (defaults: the paper's)
    duration = 60.0

    [plot]                # Figure 3 drawing options
    [animation]           # animate options

    [hardware_like]       # optional: run every trial under the shim's hardware-like mode
    latency_steps = 1     # any parameter of rps_shim.hardware_like.HardwareLikeParams

Unknown sections or keys, wrong types and impossible values raise :class:`ConfigError` naming the
key and the allowed values. ``--set section.key=value`` overrides (``value`` is parsed as TOML, so
``--set trial.duration=5`` is a float-compatible integer and ``--set plot.formats='["png"]'`` a
list; a bare word such as ``cvxopt`` is taken as a string).

The ``[trial]`` keys are not listed here: they are read off :class:`TrialParameters` (field names,
type hints), and TrialParameters' own validation decides what values are possible; its error is
re-raised naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: tomli is the same parser (requirements.txt installs it there)
    import tomli as tomllib

from stl_cbf.maze.parameters import MAX_DURATION

CONFIG_DIR = Path(__file__).resolve().parent / "configs"

#: TrialParameters fields the runner sets itself, with the reason shown when a config sets them.
RUNNER_OWNED_TRIAL_FIELDS: dict[str, str] = {
    "env_seed": "each trial's environment seed is derived from [campaign] seed and the trial index",
    "show_figure": "campaigns always run headless",
    "sim_in_real_time": "campaigns always run as fast as the machine allows",
}


#: Upper bounds on [trial] keys: ``key -> (largest value, why)``. TrialParameters checks the rest.
TRIAL_LIMITS: dict[str, tuple[float, str]] = {
    "duration": (MAX_DURATION, "the Robotarium's longest experiment, 15 minutes"),
    "horizon": (60.0, "the expert plans at most 60 s ahead (the paper: 10 s)"),
    "basing_time": (MAX_DURATION, "the longest duration"),
    "expert_period": (60.0, "at most one expert query per 60 s (the paper: 0.25 s)"),
    "tube_window": (60.0, "the longest horizon"),
    "draw_every": (1_000_000, "a million steps"),
}
MAX_TRIAL_TIMEOUT = 7 * 24 * 3600.0  # [s]
DEFAULT_TIMEOUT_BASE = 300.0  # [s] imports, initialization phase, a slow machine
DEFAULT_TIMEOUT_PER_SIM_SECOND = 5.0  # [s wall / s simulated]


class ConfigError(ValueError):
    """A config file or ``--set`` override that cannot be used; the message names key and fix."""


def _field(default: Any, doc: str, allowed: str | None = None, check=None) -> Any:
    """A dataclass field with its documentation, allowed-range text and value check."""
    kwargs: dict[str, Any] = {"metadata": {"doc": doc, "allowed": allowed, "check": check}}
    if isinstance(default, list | dict):
        raise TypeError("mutable default")
    if default is dataclasses.MISSING:
        return dataclasses.field(**kwargs)
    return dataclasses.field(default=default, **kwargs)


_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclasses.dataclass(frozen=True)
class CampaignConfig:
    """``[campaign]``: which trials to run and what they reproduce."""

    name: str = _field(
        dataclasses.MISSING,
        "campaign name; default output directory campaigns/<name>",
        "letters, digits, '_', '.', '-' (not starting with a symbol)",
        lambda v: bool(_NAME_RE.match(v)),
    )
    reproduces: str = _field(
        dataclasses.MISSING,
        "the figure or table of the paper (or README) this campaign reproduces",
        "a non-empty string",
        lambda v: bool(v.strip()),
    )
    trials: int = _field(
        dataclasses.MISSING,
        "number of trials",
        "an integer in [1, 1000000]",
        lambda v: 1 <= v <= 1_000_000,
    )
    seed: int = _field(
        0,
        "campaign seed; trial k is seeded with numpy SeedSequence([seed, k])",
        "an integer in [0, 2**63 - 1]",
        lambda v: 0 <= v < 2**63,
    )
    description: str = _field("", "free text")
    scenario: str = _field(
        "maze",
        "what a trial runs: the paper's maze, or the patrol (docs/patrol.md; its [trial] keys "
        "are the fields of stl_cbf.patrol.parameters.PatrolParameters)",
        '"maze" or "patrol"',
        lambda v: v in ("maze", "patrol"),
    )
    trial_timeout: float = _field(
        0.0,
        "wall-clock limit of one trial [s]: a trial running longer (hung, stopped) is recorded as "
        "failed and the campaign goes on; 0 = 300 s + 5 s per simulated second of [trial] "
        "duration (measured: 0.02-0.1 s per simulated second on a loaded 2-core machine)",
        f"0 or a number in [1, {MAX_TRIAL_TIMEOUT:.0f}] (one week)",
        lambda v: v == 0 or (math.isfinite(v) and 1 <= v <= MAX_TRIAL_TIMEOUT),
    )

    def timeout_for(self, trial: TrialConfig) -> float:
        """The wall-clock limit of one trial [s]: ``trial_timeout`` or the default of its duration.

        Args:
            trial: The ``[trial]`` section (its ``duration``, defaults filled in).
        """
        if self.trial_timeout:
            return float(self.trial_timeout)
        duration = float(trial.resolved()["duration"])
        return DEFAULT_TIMEOUT_BASE + DEFAULT_TIMEOUT_PER_SIM_SECOND * duration


@dataclasses.dataclass(frozen=True)
class PlotConfig:
    """``[plot]``: options of ``python -m experiments plot`` (Figure 3)."""

    zoom: float = _field(
        0.02,
        "upper limit of the two magnified panels (rho and h), as in the paper",
        "a finite number > 0",
        lambda v: math.isfinite(v) and v > 0,
    )
    formats: tuple[str, ...] = _field(
        ("png", "pdf"),
        "file formats written",
        'a non-empty list of "png", "pdf", "svg"',
        lambda v: len(v) > 0 and set(v) <= {"png", "pdf", "svg"},
    )
    dpi: int = _field(
        150, "resolution of raster formats", "an integer in [50, 600]", lambda v: 50 <= v <= 600
    )
    max_trials: int = _field(
        0,
        "draw at most this many simulation trials (0 = all)",
        "an integer >= 0",
        lambda v: v >= 0,
    )


@dataclasses.dataclass(frozen=True)
class AnimationConfig:
    """``[animation]``: options of ``python -m experiments animate``."""

    fps: int = _field(
        15, "frames per second of the movie", "an integer in [1, 60]", lambda v: 1 <= v <= 60
    )
    stride: int = _field(
        4, "simulation steps per frame", "an integer in [1, 1000]", lambda v: 1 <= v <= 1000
    )
    format: str = _field(
        "gif",
        "movie format; mp4 needs ffmpeg on PATH ('auto' = mp4 if ffmpeg exists, else gif)",
        '"gif", "mp4" or "auto"',
        lambda v: v in ("gif", "mp4", "auto"),
    )
    dpi: int = _field(
        80, "resolution of the frames", "an integer in [30, 300]", lambda v: 30 <= v <= 300
    )


@dataclasses.dataclass(frozen=True)
class TrialConfig:
    """``[trial]``: keyword overrides of TrialParameters (everything else keeps the paper's values).

    Attributes:
        overrides: ``(field, value)`` pairs, sorted by field name, as given in the config.
    """

    overrides: tuple[tuple[str, Any], ...] = ()

    def parameters(self, env_seed: int):
        """The TrialParameters of one trial: the overrides, ``env_seed``, headless, not real time.

        Args:
            env_seed: The trial's environment seed (see :func:`experiments.runner.trial_seeds`).

        Returns:
            A validated ``stl_cbf.maze.trial.TrialParameters``.
        """
        from stl_cbf.maze.trial import TrialParameters

        names = {f.name for f in dataclasses.fields(TrialParameters)}
        forced = {"env_seed": env_seed, "show_figure": False, "sim_in_real_time": False}
        kwargs = dict(self.overrides)
        kwargs.update({k: v for k, v in forced.items() if k in names})
        return TrialParameters(**kwargs)

    def resolved(self) -> dict[str, Any]:
        """Every TrialParameters field with its value (defaults filled in) except ``env_seed``."""
        params = self.parameters(env_seed=0)
        out = {}
        for f in dataclasses.fields(params):
            if f.name == "env_seed":
                continue
            out[f.name] = _plain(getattr(params, f.name))
        return out


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """A whole config file, validated.

    Attributes:
        campaign: ``[campaign]``.
        trial: ``[trial]``.
        plot: ``[plot]``.
        animation: ``[animation]``.
        source: The file it was read from.
        overrides: The ``--set`` strings applied, in order.
        hardware_like: ``[hardware_like]``: every parameter of the shim's hardware-like mode
            (defaults filled in), sorted by name; None: no such section, the ideal shim.
    """

    campaign: CampaignConfig
    trial: TrialConfig
    plot: PlotConfig = PlotConfig()
    animation: AnimationConfig = AnimationConfig()
    source: str = "<string>"
    overrides: tuple[str, ...] = ()
    hardware_like: tuple[tuple[str, Any], ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of the resolved config (trial section with all defaults)."""
        out = {
            "campaign": dataclasses.asdict(self.campaign),
            "trial": self.trial.resolved(),
            "trial_overrides": {k: _plain(v) for k, v in self.trial.overrides},
            "plot": _plain(dataclasses.asdict(self.plot)),
            "animation": dataclasses.asdict(self.animation),
            "source": self.source,
            "overrides": list(self.overrides),
        }
        return _with_hardware_like(out, self.hardware_like)

    def results_key(self) -> dict[str, Any]:
        """What determines every trial's result: the campaign seed and the resolved trial section.

        Two configs with the same key produce identical trial k for every k, so a campaign may be
        resumed or grown (more ``trials``) under a config with the same key.
        """
        key = {"seed": self.campaign.seed, "trial": self.trial.resolved()}
        return _with_hardware_like(key, self.hardware_like)


_SECTIONS: dict[str, type] = {
    "campaign": CampaignConfig,
    "plot": PlotConfig,
    "animation": AnimationConfig,
}
_ALL_SECTIONS = ("campaign", "trial", "plot", "animation", "hardware_like")


def _with_hardware_like(out: dict[str, Any], section: tuple | None) -> dict[str, Any]:
    """``out`` plus ``"hardware_like": {...}`` when the section is there (absent: unchanged, so
    configs without it keep their results key and config.json)."""
    if section is not None:
        out["hardware_like"] = dict(section)
    return out


def _key_label(where: str, key: str, origins: Mapping[str, str]) -> str:
    """How an error names ``key`` of the section ``where``: the ``--set`` override that gave it
    (``origins[key]``), else the file's section and key."""
    return f"--set {origins[key]}" if key in origins else f"{where} {key}"


def _validate_hardware_like(
    raw: Mapping[str, Any], where: str, origins: Mapping[str, str] = {}
) -> tuple[tuple[str, Any], ...]:
    """``[hardware_like]``: every parameter of ``rps_shim.hardware_like.HardwareLikeParams``
    (defaults filled in), sorted by name; its validation re-raised naming the bad key alone
    (and the ``--set`` override when one gave it: ``origins``, key to ``section.key``).

    Raises:
        ConfigError: for an unknown key, a wrong type or an impossible value.
    """
    from rps_shim.hardware_like import HardwareLikeParams

    names = [f.name for f in dataclasses.fields(HardwareLikeParams)]
    for key in raw:
        if key not in names:
            raise ConfigError(
                f"{_key_label(where, key, origins)}: unknown key {key!r}; allowed keys "
                "(parameters of the hardware-like "
                f"mode, docs/hardware_like.md): {', '.join(names)}"
            )
    try:
        params = HardwareLikeParams.from_mapping(raw)
    except (TypeError, ValueError) as exc:
        for key in sorted(raw, key=lambda k: (k not in origins, k)):  # the bad key, alone
            try:
                HardwareLikeParams.from_mapping({key: raw[key]})
            except (TypeError, ValueError) as alone:
                label = _key_label(where, key, origins)
                raise ConfigError(f"{label} = {raw[key]!r}: {alone}") from exc
        given = ", ".join(f"{k} = {v!r}" for k, v in sorted(raw.items()))  # keys that clash
        raise ConfigError(f"{where} ({given}): {exc}") from exc
    return tuple(sorted(params.as_dict().items()))


def _plain(value: Any) -> Any:
    """Tuples to lists, numpy scalars to Python, enums to their value (for JSON)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain(dataclasses.asdict(value))
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        return value.item()
    import enum

    if isinstance(value, enum.Enum):
        return _plain(value.value)
    return value


def _type_name(hint: Any) -> str:
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "true or false"
    if hint is str:
        return "a string"
    return str(hint).replace("typing.", "")


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """Check ``value`` (as TOML parsed it) against the type hint ``hint``; return it converted.

    Raises:
        ConfigError: naming ``where`` and the expected type.
    """
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)

    def fail(expected: str) -> typing.NoReturn:
        raise ConfigError(
            f"{where} = {value!r}: wrong type {type(value).__name__}; expected {expected}"
        )

    if hint is Any or hint is object:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            fail("true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail("an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            fail("a number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            fail("a string")
        return value
    if origin is typing.Literal:
        if value not in args or any(type(value) is not type(a) for a in args if a == value):
            raise ConfigError(f"{where} = {value!r}: must be one of {', '.join(map(repr, args))}")
        return value
    if origin in (typing.Union, types.UnionType):
        non_none = [a for a in args if a is not type(None)]
        errors = []
        for alternative in non_none:
            try:
                return _coerce(value, alternative, where)
            except ConfigError as exc:
                errors.append(str(exc))
        fail(" or ".join(_type_name(a) for a in non_none))
    if origin in (tuple, list, Sequence, typing.Sequence) or hint in (tuple, list):
        if not isinstance(value, list | tuple):
            fail(f"a list ({_type_name(hint)})")
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                fail(f"a list of {len(args)} items ({_type_name(hint)})")
            return tuple(
                _coerce(v, a, f"{where}[{i}]")
                for i, (v, a) in enumerate(zip(value, args, strict=True))
            )
        item = args[0] if args else Any
        return tuple(_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value))
    if isinstance(hint, type):
        import enum

        if issubclass(hint, enum.Enum):
            try:
                return hint(value)
            except ValueError:
                allowed = ", ".join(repr(m.value) for m in hint)
                raise ConfigError(f"{where} = {value!r}: must be one of {allowed}") from None
        if not isinstance(value, hint):
            fail(_type_name(hint))
    return value


def _validate_section(
    cls: type, raw: Mapping[str, Any], where: str, origins: Mapping[str, str] = {}
):
    """Build the section dataclass ``cls`` from a TOML table, checking keys, types and ranges;
    errors name the ``--set`` override of a key that one gave (``origins``: key to section.key)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for key in raw:
        if key not in fields:
            raise ConfigError(
                f"{_key_label(where, key, origins) if key in origins else where}: unknown key "
                f"{key!r}; allowed keys: {', '.join(sorted(fields))}"
            )
    kwargs = {}
    for name, f in fields.items():
        if name not in raw:
            if f.default is dataclasses.MISSING:
                allowed = f.metadata.get("allowed") or _type_name(hints[name])
                raise ConfigError(f"{where}: missing key {name!r} ({f.metadata['doc']}; {allowed})")
            continue
        key = _key_label(where, name, origins)
        value = _coerce(raw[name], hints[name], key)
        check = f.metadata.get("check")
        if check is not None and not check(value):
            raise ConfigError(f"{key} = {raw[name]!r}: must be {f.metadata['allowed']}")
        kwargs[name] = value
    return cls(**kwargs)


def trial_field_hints() -> dict[str, Any]:
    """``{field: type hint}`` of every TrialParameters field a config may set."""
    from stl_cbf.maze.trial import TrialParameters

    try:
        hints = typing.get_type_hints(TrialParameters)
    except Exception:  # unresolvable annotation: fall back to the type of the default
        hints = {}
    out = {}
    for f in dataclasses.fields(TrialParameters):
        if f.name in RUNNER_OWNED_TRIAL_FIELDS or not f.init:
            continue
        hint = hints.get(f.name)
        if hint is None:
            default = f.default if f.default is not dataclasses.MISSING else None
            hint = type(default) if default is not None else Any
        out[f.name] = hint
    return out


def _validate_trial(
    raw: Mapping[str, Any], where: str, origins: Mapping[str, str] = {}
) -> TrialConfig:
    hints = trial_field_hints()
    overrides = {}
    for key, value in raw.items():
        at = _key_label(where, key, origins) if key in origins else where
        if key in RUNNER_OWNED_TRIAL_FIELDS:
            raise ConfigError(
                f"{at}: key {key!r} cannot be set in a campaign config: "
                f"{RUNNER_OWNED_TRIAL_FIELDS[key]}"
            )
        if key not in hints:
            raise ConfigError(
                f"{at}: unknown key {key!r}; allowed keys (fields of TrialParameters): "
                f"{', '.join(sorted(hints))}"
            )
        label = _key_label(where, key, origins)
        overrides[key] = _coerce(value, hints[key], label)
        limit = TRIAL_LIMITS.get(key)
        number = overrides[key]
        if limit is not None and isinstance(number, int | float) and number > limit[0]:
            raise ConfigError(
                f"{label} = {value!r}: larger than its limit {limit[0]:g} ({limit[1]}); "
                f"use {key} <= {limit[0]:g}"
            )
    trial = TrialConfig(tuple(sorted(overrides.items())))
    try:
        trial.parameters(env_seed=0)
    except (ValueError, TypeError) as exc:
        given = ", ".join(f"{k} = {v!r}" for k, v in sorted(overrides.items())) or "defaults"
        raise ConfigError(f"{where} ({given}): {exc}") from exc
    return trial


def parse_override(text: str) -> tuple[str, str, Any]:
    """Parse one ``section.key=value`` override; ``value`` is TOML (bare words are strings).

    Returns:
        ``(section, key, value)``.

    Raises:
        ConfigError: If the text is not of that form or the section is unknown.
    """
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected section.key=value, e.g. campaign.trials=10")
    dotted, value_text = text.split("=", 1)
    parts = dotted.strip().split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"--set {text!r}: expected section.key=value, e.g. campaign.trials=10")
    section, key = parts
    if section not in _ALL_SECTIONS:
        raise ConfigError(
            f"--set {text!r}: unknown section {section!r}; sections: {', '.join(_ALL_SECTIONS)}"
        )
    value_text = value_text.strip()
    try:
        value = tomllib.loads(f"v = {value_text}")["v"]
    except tomllib.TOMLDecodeError:
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*", value_text):
            value = value_text  # bare word: a string
        else:
            raise ConfigError(
                f"--set {text!r}: value {value_text!r} is not TOML "
                '(numbers 1.5, booleans true, strings "x", lists [1, 2])'
            ) from None
    return section, key, value


def config_from_dict(
    raw: Mapping[str, Any], source: str = "<string>", overrides: Sequence[str] = ()
) -> ExperimentConfig:
    """Validate a parsed TOML document (plus ``--set`` overrides) into an ExperimentConfig.

    Args:
        raw: The TOML document as a dict of tables.
        source: Name used in error messages.
        overrides: ``section.key=value`` strings applied on top, in order.

    Raises:
        ConfigError: For any unknown section/key, wrong type or impossible value.
    """
    doc: dict[str, dict[str, Any]] = {}
    for section, table in raw.items():
        if section not in _ALL_SECTIONS:
            raise ConfigError(
                f"{source}: unknown section [{section}]; sections: {', '.join(_ALL_SECTIONS)}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: {section} must be a table [{section}], got {table!r}")
        doc[section] = dict(table)
    origins: dict[str, dict[str, str]] = {}  # section -> key -> "section.key", for messages
    for text in overrides:
        section, key, value = parse_override(text)
        doc.setdefault(section, {})[key] = value
        origins.setdefault(section, {})[key] = f"{section}.{key}"
    if "campaign" not in doc:
        raise ConfigError(f"{source}: missing section [campaign] (name, reproduces, trials, seed)")
    sections = {
        name: _validate_section(
            cls, doc.get(name, {}), f"{source}: [{name}]", origins.get(name, {})
        )
        for name, cls in _SECTIONS.items()
    }
    trial = _scenario_trial(
        sections["campaign"].scenario, doc.get("trial", {}), source, origins.get("trial", {})
    )
    hardware_like = None
    if "hardware_like" in doc:
        hardware_like = _validate_hardware_like(
            doc["hardware_like"], f"{source}: [hardware_like]", origins.get("hardware_like", {})
        )
    return ExperimentConfig(
        trial=trial,
        source=source,
        overrides=tuple(overrides),
        hardware_like=hardware_like,
        **sections,
    )


def _scenario_trial(
    scenario: str, raw: Mapping[str, Any], source: str, origins: Mapping[str, str] = {}
):
    """``[trial]`` validated for the campaign's scenario (maze: TrialParameters' fields)."""
    if scenario == "patrol":
        from experiments.patrol_campaign import validate_trial

        return validate_trial(dict(raw), f"{source}: [trial]", origins)
    return _validate_trial(raw, f"{source}: [trial]", origins)


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A TOML path, or the bare name of a shipped config (``quick`` -> configs/quick.toml)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = CONFIG_DIR / f"{path.name.removesuffix('.toml')}.toml"
    if path.parent == Path(".") and shipped.is_file():
        return shipped
    available = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.toml")))
    raise ConfigError(f"config {str(name_or_path)!r} not found; shipped configs: {available}")


def load_config(name_or_path: str | Path, overrides: Sequence[str] = ()) -> ExperimentConfig:
    """Read and validate a TOML config file (a path or a shipped config's name).

    Args:
        name_or_path: ``experiments/configs/quick.toml``, any TOML path, or just ``quick``.
        overrides: ``section.key=value`` strings (the CLI's ``--set``).

    Raises:
        ConfigError: If the file is missing, is not TOML, or does not validate.
    """
    path = resolve_config_path(name_or_path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ConfigError(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); TOML files "
            "must be UTF-8: save the file as UTF-8"
        ) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    return config_from_dict(raw, source=str(path), overrides=overrides)


def describe_keys() -> str:
    """Human-readable list of every key with its default and allowed values (``--help-config``)."""
    lines = []
    for name, cls in _SECTIONS.items():
        lines.append(f"[{name}]")
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            default = "required" if f.default is dataclasses.MISSING else f"default {f.default!r}"
            allowed = f.metadata.get("allowed") or _type_name(hints[f.name])
            lines.append(f"  {f.name}: {f.metadata['doc']} ({allowed}; {default})")
    lines.append("[trial]")
    try:
        from stl_cbf.maze.trial import TrialParameters

        defaults = TrialParameters.__dataclass_fields__
        for key, hint in trial_field_hints().items():
            default = defaults[key].default
            lines.append(f"  {key}: {_type_name(hint)} (default {default!r})")
    except ImportError as exc:  # pragma: no cover - only before the trial module exists
        lines.append(f"  (TrialParameters not importable: {exc})")
    from experiments.patrol_campaign import _fields as patrol_fields

    lines.append(
        '[trial] with scenario = "patrol" (docs/patrol.md; the fields of PatrolParameters)'
    )
    for key, default in patrol_fields().items():
        lines.append(f"  {key}: default {default!r}")
    from rps_shim.hardware_like import HardwareLikeParams

    lines.append("[hardware_like] (optional; absent: the ideal shim; docs/hardware_like.md)")
    for f in dataclasses.fields(HardwareLikeParams):
        lines.append(f"  {f.name}: default {f.default!r}")
    return "\n".join(lines)
