"""A patrol instance: start poses, regions, keep-out discs and each robot's text STL spec.

Robot i's predicates, by name (the spec text uses them):

- ``in_A``, ``in_B``: signed distance into its disc regions A_i, B_i (``BallDistance``, > 0 inside);
- ``keep_out``: the union of the keep-out discs (an ``Or`` of ``BallDistance``: > 0 inside one);
- ``arena``: signed distance into the arena shrunk by ``arena_margin`` (``BoxDistance``).

The default spec is ``F[a,b](in_A) & F[c,d](in_B) & G[0,d](!keep_out & arena)`` (visit A_i
within [a, b] s, then B_i within [c, d] s, always out of the discs and inside the arena), parsed
by ``stl_cbf.parse``; an instance file may give any other text over these names. Signals are
(T, 3): p_x, p_y, theta; every predicate reads p_x, p_y only, so L = 1 for Q = diag(1, 1, 0).

Instances come from a TOML table (:meth:`PatrolInstance.from_dict`) or from a seed
(:func:`generate`): one ``numpy.random.default_rng(seed)``, bit-identical for the same seed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from stl_cbf import BallDistance, BoxDistance, Formula, Or, ScenarioError, SpecificationError, parse
from stl_cbf.patrol.parameters import (
    ARENA,
    MAX_HORIZON,
    MAX_ROBOTS,
    TIME_STEP,
    PatrolParameters,
    _real,
)

MAX_HEADING = 2.0 * math.pi  # [rad] a start heading beyond this is refused (give it wrapped)
MAX_RADIUS = 1.0  # [m] a disc radius beyond this is refused: half the arena's height


@dataclasses.dataclass(frozen=True)
class Disc:
    """A disc region: centre (x, y) [m] and radius [m]."""

    x: float
    y: float
    radius: float

    @property
    def center(self) -> np.ndarray:
        """(2,) centre."""
        return np.array([self.x, self.y])

    def distance(self, p: Any) -> float:
        """Signed distance from p (2,) to the disc's boundary, > 0 outside [m]."""
        return math.hypot(float(p[0]) - self.x, float(p[1]) - self.y) - self.radius


@dataclasses.dataclass(frozen=True)
class RobotTask:
    """One robot's task.

    Attributes:
        start: (x, y, theta) requested start pose [m, m, rad].
        region_a: A_i.
        region_b: B_i.
        window_a: [a, b] s: when the planner's demonstration visits A_i.
        window_b: [c, d] s: when it visits B_i (d: the horizon of the experiment).
        spec_text: Its STL spec over ``in_A, in_B, keep_out, arena`` (module docstring).
    """

    start: tuple[float, float, float]
    region_a: Disc
    region_b: Disc
    window_a: tuple[float, float]
    window_b: tuple[float, float]
    spec_text: str


@dataclasses.dataclass(frozen=True)
class PatrolInstance:
    """Robots, keep-out discs and the arena box of one patrol experiment.

    Attributes:
        robots: One task per robot.
        keep_out: The keep-out discs (shared by every robot).
        arena_margin: The ``arena`` predicate's box is the arena shrunk by this [m].
    """

    robots: tuple[RobotTask, ...]
    keep_out: tuple[Disc, ...]
    arena_margin: float

    @property
    def n_robots(self) -> int:
        """N."""
        return len(self.robots)

    def arena_box(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the ``arena`` predicate [m]."""
        m = self.arena_margin
        return (ARENA[0] + m, ARENA[1] - m, ARENA[2] + m, ARENA[3] - m)

    def predicates(self, i: int) -> dict[str, Formula]:
        """Robot i's named predicates (module docstring), for ``stl_cbf.parse``."""
        task = self.robots[i]
        x0, x1, y0, y1 = self.arena_box()
        names: dict[str, Formula] = {
            "in_A": BallDistance(task.region_a.center, task.region_a.radius, dims=(0, 1)),
            "in_B": BallDistance(task.region_b.center, task.region_b.radius, dims=(0, 1)),
            "arena": BoxDistance([x0, y0], [x1, y1], dims=(0, 1)),
        }
        discs = [
            BallDistance(d.center, d.radius, dims=(0, 1), name=f"disc{k}")
            for k, d in enumerate(self.keep_out)
        ]
        if discs:
            names["keep_out"] = discs[0] if len(discs) == 1 else Or(*discs)
        return names

    def spec(self, i: int) -> Formula:
        """Robot i's spec, parsed from its text.

        Raises:
            ScenarioError: The text does not parse (the message names the robot, the column
                and the known predicate names).
        """
        try:
            return parse(self.robots[i].spec_text, self.predicates(i))
        except SpecificationError as exc:
            first = str(exc).splitlines()[0]
            raise ScenarioError(
                f"robot {i}: spec {self.robots[i].spec_text!r} does not parse: {first}"
            ) from None

    def specs(self) -> list[Formula]:
        """Every robot's spec (parsed once each)."""
        return [self.spec(i) for i in range(self.n_robots)]

    @functools.cached_property
    def horizon_samples(self) -> int:
        """Samples (at ``TIME_STEP``) of the longest spec horizon: every demonstration's length.

        Every robot's demonstration covers the whole trial, so robots with shorter horizons
        than another's rest at B_i for the rest of it.
        """
        return max(spec.horizon_samples(TIME_STEP) for spec in self.specs())

    def initial_poses(self) -> np.ndarray:
        """(3, N) requested start poses."""
        return np.array([task.start for task in self.robots], dtype=float).T

    def to_dict(self) -> dict[str, Any]:
        """The TOML/JSON form read by :meth:`from_dict`."""
        return {
            "arena_margin": self.arena_margin,
            "keep_out": [[d.x, d.y, d.radius] for d in self.keep_out],
            "robots": [
                {
                    "start": list(t.start),
                    "A": [t.region_a.x, t.region_a.y, t.region_a.radius],
                    "B": [t.region_b.x, t.region_b.y, t.region_b.radius],
                    "window_A": list(t.window_a),
                    "window_B": list(t.window_b),
                    "spec": t.spec_text,
                }
                for t in self.robots
            ],
        }

    @classmethod
    def from_dict(cls, raw: Any, where: str = "instance") -> PatrolInstance:
        """Read an instance from its TOML form (every value checked; errors are one line).

        ``arena_margin = 0.12``, ``keep_out = [[x, y, r], ...]``, and one ``[[robots]]`` table
        per robot with ``start = [x, y, theta]``, ``A = [x, y, r]``, ``B = [x, y, r]``,
        ``window_A = [a, b]``, ``window_B = [c, d]`` and optionally ``spec = "F[0,20](in_A) &
        ..."`` (default: :func:`default_spec` of the windows; docs/patrol.md has a whole file).

        Raises:
            ScenarioError: A missing or unknown key, a value of the wrong type or out of the
                arena, or a spec that does not parse.
        """
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: expected a table, got {type(raw).__name__}")
        unknown = set(raw) - {"arena_margin", "keep_out", "robots"}
        if unknown:
            raise ScenarioError(
                f"{where}: unknown key(s) {sorted(unknown)}; keys: arena_margin, keep_out, robots"
            )
        margin = raw.get("arena_margin", PatrolParameters.arena_margin)
        if not (_real(margin) and 0 <= margin < 0.9):
            raise ScenarioError(f"{where}: arena_margin = {margin!r}: give a number in [0, 0.9)")
        discs = raw.get("keep_out", [])
        if not isinstance(discs, list):
            raise ScenarioError(f"{where}: keep_out must be a list of [x, y, r], got {discs!r}")
        keep_out = tuple(_disc(d, f"{where}: keep_out[{k}]") for k, d in enumerate(discs))
        robots = raw.get("robots")
        if not isinstance(robots, list) or not 1 <= len(robots) <= MAX_ROBOTS:
            got = (
                f"{len(robots)}"
                if isinstance(robots, list)
                else "none"
                if robots is None
                else f"robots = {robots!r}, not a list of tables"
            )
            raise ScenarioError(f"{where}: give 1 to {MAX_ROBOTS} [[robots]] tables, got {got}")
        tasks = []
        for i, table in enumerate(robots):
            at = f"{where}: robots[{i}]"
            keys = {"start", "A", "B", "window_A", "window_B"}
            if not isinstance(table, dict):
                raise ScenarioError(
                    f"{at}: expected a table with the keys start, A, B, window_A, window_B and "
                    f"optionally spec; got {table!r}"
                )
            missing = sorted(keys - set(table))
            unknown = sorted(set(table) - keys - {"spec"})
            if missing or unknown:
                named = "; ".join(
                    f"{what} key(s) {', '.join(names)}"
                    for what, names in (("missing", missing), ("unknown", unknown))
                    if names
                )
                raise ScenarioError(
                    f"{at}: {named}; the keys are start, A, B, window_A, window_B and "
                    "optionally spec"
                )
            windows = [_window(table[k], f"{at}: {k}") for k in ("window_A", "window_B")]
            if windows[0][1] > windows[1][1]:
                raise ScenarioError(
                    f"{at}: window_A = {list(windows[0])} ends after window_B = "
                    f"{list(windows[1])}: the planner visits A_i, then B_i, and window_B's end "
                    "is the robot's horizon; give window_A ending no later than window_B"
                )
            start = table["start"]
            if not (isinstance(start, list) and len(start) == 3 and all(map(_real, start))):
                raise ScenarioError(f"{at}: start = {start!r}: give [x, y, theta]")
            if not (abs(start[0]) < ARENA[1] and abs(start[1]) < ARENA[3]):
                raise ScenarioError(f"{at}: start {start[:2]} is outside the arena {ARENA}")
            if not abs(start[2]) <= MAX_HEADING:
                raise ScenarioError(
                    f"{at}: start heading {start[2]!r} rad is outside [-2 pi, 2 pi]: give the "
                    "heading wrapped, e.g. in [-pi, pi]"
                )
            spec = table.get("spec", default_spec(*windows, bool(keep_out)))
            if not isinstance(spec, str) or not spec.strip():
                raise ScenarioError(f"{at}: spec must be a non-empty string, got {spec!r}")
            tasks.append(
                RobotTask(
                    start=tuple(float(v) for v in start),
                    region_a=_disc(table["A"], f"{at}: A"),
                    region_b=_disc(table["B"], f"{at}: B"),
                    window_a=windows[0],
                    window_b=windows[1],
                    spec_text=spec,
                )
            )
        instance = cls(tuple(tasks), keep_out, float(margin))
        instance.check(where)
        return instance

    def check(self, where: str = "instance") -> None:
        """Refuse what no trial can run: bad specs, starts in discs or too close together.

        Raises:
            ScenarioError: A spec that does not parse or whose horizon exceeds
                ``MAX_HORIZON`` or is shorter than its window_B's end (the planner's
                demonstration visits B_i in window_B, so the spec must last that long);
                a start or the centre of a region A or B outside the ``arena`` box (the
                arena shrunk by ``arena_margin``), or inside a keep-out
                disc; two starts closer than
                ``PatrolParameters.separation`` (the Robotarium's initialization drives the
                robots there through its own inter-robot barrier, which never lets them
                arrive: it would run for ever).
        """
        for i, spec in enumerate(self.specs()):  # every spec must parse (names the robot)
            if spec.horizon > MAX_HORIZON:
                raise ScenarioError(
                    f"{where}: robots[{i}]: spec {self.robots[i].spec_text!r} has horizon "
                    f"{spec.horizon:g} s, longer than the {MAX_HORIZON:g} s a trial may last; "
                    "shorten its time intervals"
                )
            end = self.robots[i].window_b[1]
            if spec.horizon < end:
                raise ScenarioError(
                    f"{where}: robots[{i}]: spec {self.robots[i].spec_text!r} has horizon "
                    f"{spec.horizon:g} s, shorter than its window_B = "
                    f"{list(self.robots[i].window_b)} (the planner visits A_i in window_A and "
                    "B_i in window_B, within the spec's horizon); give windows inside the "
                    "spec's time intervals"
                )
        x0, x1, y0, y1 = self.arena_box()
        box = f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
        for i, task in enumerate(self.robots):
            points = (
                ("start", list(task.start[:2])),
                ("A", [task.region_a.x, task.region_a.y, task.region_a.radius]),
                ("B", [task.region_b.x, task.region_b.y, task.region_b.radius]),
            )
            for name, value in points:
                if not (x0 < value[0] < x1 and y0 < value[1] < y1):
                    raise ScenarioError(
                        f"{where}: robots[{i}]: {name} {value} is outside the arena box {box} "
                        f"(the arena shrunk by arena_margin = {self.arena_margin:g}); move it "
                        "inside or lower arena_margin"
                    )
        for i, task in enumerate(self.robots):
            for k, disc in enumerate(self.keep_out):
                if disc.distance(task.start) <= 0:
                    raise ScenarioError(
                        f"{where}: robots[{i}]: start {list(task.start[:2])} is inside keep-out "
                        f"disc {k} {[disc.x, disc.y, disc.radius]}; move the start or the disc"
                    )
        for i, task in enumerate(self.robots):
            for name, region in (("A", task.region_a), ("B", task.region_b)):
                for k, disc in enumerate(self.keep_out):
                    if disc.distance((region.x, region.y)) <= 0:
                        raise ScenarioError(
                            f"{where}: robots[{i}]: {name} {[region.x, region.y, region.radius]} "
                            f"has its centre inside keep-out disc {k} "
                            f"{[disc.x, disc.y, disc.radius]} (the planner aims at the centre); "
                            "move the region or the disc"
                        )
        separation = PatrolParameters.separation
        for i in range(self.n_robots):
            for j in range(i + 1, self.n_robots):
                a, b = self.robots[i].start, self.robots[j].start
                d = math.hypot(a[0] - b[0], a[1] - b[1])
                if d < separation:
                    # 6 digits, or all if those would print it as the separation itself
                    shown = f"{d:.6g}" if float(f"{d:.6g}") < separation else repr(d)
                    raise ScenarioError(
                        f"{where}: robots[{i}] and robots[{j}] start {shown} m apart, closer "
                        f"than the robots' separation {separation} m; move their starts apart"
                    )


def default_spec(window_a: tuple[float, float], window_b: tuple[float, float], discs: bool) -> str:
    """The spec text of the module docstring for these windows [s]."""
    (a, b), (c, d) = window_a, window_b
    always = "!keep_out & arena" if discs else "arena"
    return f"F[{a:g},{b:g}](in_A) & F[{c:g},{d:g}](in_B) & G[0,{d:g}]({always})"


def generate(params: PatrolParameters, attempt: int = 0) -> PatrolInstance:
    """A random instance of ``params.n_robots`` robots and ``params.n_discs`` discs.

    Points are drawn uniformly from the arena shrunk by ``arena_margin + clearance`` m and
    rejected until every start, region centre and disc keeps its distance: discs apart by their
    radii + 2 clearance + 0.1 m, points from discs by radius + region radius + clearance; starts
    of different robots ``start_spacing`` apart (the Robotarium's initialization phase stalls
    when they are much closer, docs/patrol.md); starts and B centres (where robots rest) of two
    robots ``separation`` + 0.05 m apart, an A centre ``separation`` from another robot's start
    or B centre, the A centres of two robots 0.2 m; the
    start, A_i and B_i of one robot 0.6 m; start -> A_i and A_i -> B_i at most ``max_leg``
    (slack in the windows to wait for the other robots). A point that finds no place in 1000
    draws starts the robots' points again. Headings are uniform in [-pi, pi).

    Args:
        params: n_robots, n_discs, disc_radius, region_radius, arena_margin, clearance, windows.
        attempt: Which draw of this seed (the trial retries with attempt + 1 when the planner
            finds no demonstration for a draw): ``default_rng([instance_seed, attempt])``.

    Raises:
        ScenarioError: If 40000 draws cannot place everything (too many robots or discs).
    """
    rng = np.random.default_rng([params.instance_seed, attempt])
    inner = params.arena_margin + params.clearance
    lo = np.array([ARENA[0] + inner, ARENA[2] + inner])
    hi = np.array([ARENA[1] - inner, ARENA[3] - inner])
    discs: list[Disc] = []
    for _ in range(2000):
        if len(discs) == params.n_discs:
            break
        c = rng.uniform(lo, hi)
        r = float(rng.uniform(*params.disc_radius))
        gap = 2 * params.clearance + 0.1
        if all(math.hypot(*(c - d.center)) > r + d.radius + gap for d in discs):
            discs.append(Disc(float(c[0]), float(c[1]), r))
    points: list[tuple[int, np.ndarray]] = []  # (robot, point): 3 per robot, start, A, B
    rest = params.separation + 0.05  # starts and B's: two robots may rest on them at once
    tries = 0  # draws for the current point: a point that finds no place restarts the robots
    for _ in range(40000):
        if len(points) == 3 * params.n_robots:
            break
        tries += 1
        if tries > 1000:
            points, tries = [], 0
        p = rng.uniform(lo, hi)
        robot, kind = divmod(len(points), 3)  # kind 0: start, 1: A, 2: B
        clear = params.region_radius + params.clearance
        if any(d.distance(p) < clear for d in discs):
            continue
        if kind and math.hypot(*(p - points[-1][1])) > params.max_leg:
            continue  # start -> A_i and A_i -> B_i at most max_leg: time to wait for others
        ok = True
        for k, (other, q) in enumerate(points):
            if other == robot:
                need = 0.6
            elif kind == 0 and k % 3 == 0:
                need = params.start_spacing
            elif kind != 1 and k % 3 != 1:  # two places where robots rest
                need = rest
            elif kind != 1 or k % 3 != 1:  # one robot rests, the other passes
                need = params.separation
            else:
                need = 0.2
            if math.hypot(*(p - q)) < need:
                ok = False
                break
        if ok:
            points.append((robot, p))
            tries = 0
    if len(discs) < params.n_discs or len(points) < 3 * params.n_robots:
        raise ScenarioError(
            f"instance seed {params.instance_seed}: cannot place {params.n_robots} robots and "
            f"{params.n_discs} discs in the arena; use fewer robots or discs"
        )
    spec = default_spec(params.window_a, params.window_b, bool(discs))
    rr = params.region_radius
    tasks = []
    for i in range(params.n_robots):
        s, a, b = (points[3 * i + k][1] for k in range(3))
        heading = float(rng.uniform(-math.pi, math.pi))
        tasks.append(
            RobotTask(
                start=(float(s[0]), float(s[1]), heading),
                region_a=Disc(float(a[0]), float(a[1]), rr),
                region_b=Disc(float(b[0]), float(b[1]), rr),
                window_a=params.window_a,
                window_b=params.window_b,
                spec_text=spec,
            )
        )
    return PatrolInstance(tuple(tasks), tuple(discs), params.arena_margin)


def _disc(value: Any, where: str) -> Disc:
    if not (isinstance(value, list) and len(value) == 3 and all(map(_real, value))):
        raise ScenarioError(f"{where} = {value!r}: give [x, y, radius] in metres")
    x, y, r = (float(v) for v in value)
    if not 0 < r <= MAX_RADIUS or abs(x) > ARENA[1] or abs(y) > ARENA[3]:
        raise ScenarioError(
            f"{where} = {value!r}: radius must be in (0, {MAX_RADIUS:g}] m and the centre in "
            "the arena"
        )
    return Disc(x, y, r)


def _window(value: Any, where: str) -> tuple[float, float]:
    if not (
        isinstance(value, list)
        and len(value) == 2
        and all(map(_real, value))
        and 0 <= value[0] <= value[1] <= MAX_HORIZON
    ):
        raise ScenarioError(
            f"{where} = {value!r}: give [start, end] in seconds, "
            f"0 <= start <= end <= {MAX_HORIZON:g} (the longest trial)"
        )
    return (float(value[0]), float(value[1]))
