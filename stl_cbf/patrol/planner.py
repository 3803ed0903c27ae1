"""One demonstration per robot: grid paths, timing, and delays that keep the robots apart.

A demonstration s is a (T, 3) signal (p_x, p_y, heading) sampled every dt = 0.033 s (the
Robotarium's step, so the executed trajectory is judged on the same grid), built in three steps:

1. **Path** (:class:`GridPlanner`): A* on an 8-connected grid of ``grid`` m cells, free where a
   cell centre is at least ``clearance`` outside every keep-out disc and inside the ``arena``
   box, then shortened: a waypoint is dropped whenever the straight segment that replaces it
   keeps the clearance (exact point-to-segment distance). Start -> centre of A_i -> centre of
   B_i, so rho(s, 0) is about min(region radius, clearance).
2. **Timing** (:func:`timed_signal`): constant speed ``plan_speed`` on each segment; before each
   segment the demonstration waits |heading change| / ``turn_rate`` (the unicycle turns in place
   while s rests, its heading column already the next segment's); it waits at A_i's centre until
   ``a`` (the window's start; plus a delay of step 3) and at B_i's centre for ever (the tube
   holds its last sample).
3. **Coordination** (:func:`plan_all`): with ``coordination = "spacetime"`` (the default)
   prioritized space-time planning, ``stl_cbf.patrol.spacetime`` (a path timed sample by sample
   against the robots planned before it); with ``"grid"`` walks on the space-time grid,
   ``stl_cbf.patrol.gridtime``. With ``"delays"``: robots are planned in index
   order; robot j gets the first (start delay, dwell at A) pair, by total delay, whose
   demonstration has rho(s, 0) >= ``min_rho`` and keeps ``separation`` m from every
   demonstration planned before it at every sample. If none does, the positions where the
   earlier robots rest (starts and B centres) are added as obstacles and the delays tried
   again; if none does then either, ``strict=False`` takes the demonstration that comes
   closest (the barriers and re-planning act at run time).

Re-planning (:func:`replan`) keeps the executed samples as the new demonstration's past and plans
the future from the robot's current position, so the new tube is centred on the robot now.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Sequence

import numpy as np

from stl_cbf import Formula, ScenarioError, Signal
from stl_cbf.patrol.instance import Disc, PatrolInstance, default_spec
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters


class PlanningError(ScenarioError):
    """No demonstration satisfies a robot's spec (rho >= min_rho) and keeps the others apart."""


@dataclasses.dataclass(frozen=True)
class Demonstration:
    """A robot's expert signal.

    Attributes:
        values: (T, 3) samples p_x, p_y, heading at times k * dt.
        dt: Sample period [s].
        rho: rho(s, 0) of the robot's spec [m].
        delays: (start delay, dwell at A) [s] the planner chose.
        gap: Smallest distance to the demonstrations it was planned against [m] (inf: none).
    """

    values: np.ndarray
    dt: float
    rho: float
    delays: tuple[float, float]
    gap: float = math.inf

    @property
    def signal(self) -> Signal:
        """The values as a ``stl_cbf.Signal``."""
        return Signal(self.values, dt=self.dt)


class GridPlanner:
    """Shortest grid paths around inflated discs (module docstring, step 1).

    Args:
        instance: Keep-out discs and arena box.
        params: ``grid`` and ``clearance``.
        extra: More discs to avoid (resting robots), with the same clearance.
    """

    def __init__(
        self, instance: PatrolInstance, params: PatrolParameters, extra: Sequence[Disc] = ()
    ) -> None:
        self.clearance = params.clearance
        x0, x1, y0, y1 = instance.arena_box()
        c = self.clearance
        self.lo = np.array([x0 + c, y0 + c])
        self.hi = np.array([x1 - c, y1 - c])
        self.g = params.grid
        self.discs = tuple(instance.keep_out) + tuple(extra)
        self.shape = tuple(int(n) for n in np.floor((self.hi - self.lo) / self.g) + 1)
        xs = self.lo[0] + self.g * np.arange(self.shape[0])
        ys = self.lo[1] + self.g * np.arange(self.shape[1])
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        free = np.ones(self.shape, dtype=bool)
        for d in self.discs:
            free &= np.hypot(gx - d.x, gy - d.y) >= d.radius + c
        self.free = free
        self.xs, self.ys = xs, ys

    def segment_clear(self, p: np.ndarray, q: np.ndarray, slack: float = 1e-9) -> bool:
        """Whether the segment p-q keeps the clearance from every disc and stays in the box."""
        for point in (p, q):
            if np.any(point < self.lo - slack) or np.any(point > self.hi + slack):
                return False
        d = q - p
        dd = float(d @ d)
        for disc in self.discs:
            w = disc.center - p
            s = 0.0 if dd == 0 else min(1.0, max(0.0, float(w @ d) / dd))
            if np.hypot(*(p + s * d - disc.center)) < disc.radius + self.clearance - slack:
                return False
        return True

    def nearest_cell(self, p: np.ndarray) -> tuple[int, int]:
        """The nearest free cell to p (ScenarioError if the grid has none)."""
        idx = np.argwhere(self.free)
        if idx.size == 0:
            raise PlanningError("the planner's grid has no free cell: fewer or smaller discs")
        centres = np.c_[self.xs[idx[:, 0]], self.ys[idx[:, 1]]]
        k = int(np.argmin(np.hypot(*(centres - p).T)))
        return int(idx[k, 0]), int(idx[k, 1])

    def path(self, p: np.ndarray, q: np.ndarray) -> list[np.ndarray]:
        """Waypoints from p to q (both included), shortened (module docstring).

        Raises:
            PlanningError: If q cannot be reached on the grid.
        """
        p, q = np.asarray(p, float), np.asarray(q, float)
        if self.segment_clear(p, q):
            return [p, q]
        start, goal = self.nearest_cell(p), self.nearest_cell(q)
        cells = self._astar(start, goal)
        if cells is None:
            raise PlanningError(
                f"no path from ({p[0]:.2f}, {p[1]:.2f}) to ({q[0]:.2f}, {q[1]:.2f}) keeps "
                f"{self.clearance} m from the discs and the arena box"
            )
        points = [p] + [np.array([self.xs[i], self.ys[j]]) for i, j in cells] + [q]
        out = [points[0]]
        k = 0
        while k < len(points) - 1:  # greedy shortcut: the farthest point still in sight
            j = len(points) - 1
            while j > k + 1 and not self.segment_clear(points[k], points[j]):
                j -= 1
            out.append(points[j])
            k = j
        # a start or goal just outside the free cells (a robot left 2 cm off by the Robotarium's
        # initialization) is joined to the path directly, not through a detour to its cell
        if len(out) > 2 and np.hypot(*(out[1] - out[0])) < self.g:
            del out[1]
        if len(out) > 2 and np.hypot(*(out[-1] - out[-2])) < self.g:
            del out[-2]
        return out

    def _astar(self, start: tuple[int, int], goal: tuple[int, int]) -> list | None:
        nx, ny = self.shape
        free = self.free
        steps = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
        best = {start: 0.0}
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(0.0, start)]
        while heap:
            _, cell = heapq.heappop(heap)
            if cell == goal:
                out = [cell]
                while cell in parent:
                    cell = parent[cell]
                    out.append(cell)
                return out[::-1]
            i, j = cell
            g0 = best[cell]
            for dx, dy, cost in steps:
                a, b = i + dx, j + dy
                if 0 <= a < nx and 0 <= b < ny and free[a, b]:
                    g1 = g0 + cost
                    if g1 < best.get((a, b), math.inf):
                        best[(a, b)] = g1
                        parent[(a, b)] = cell
                        h = math.hypot(a - goal[0], b - goal[1])
                        heapq.heappush(heap, (g1 + h, (a, b)))
        return None


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def timed_signal(
    legs: Sequence[tuple[list[np.ndarray], float, float]],
    t0: float,
    heading0: float,
    n_samples: int,
    params: PatrolParameters,
    dt: float = TIME_STEP,
) -> np.ndarray:
    """Samples k * dt, k >= round(t0 / dt), of a demonstration along ``legs`` (step 2).

    Args:
        legs: ``(waypoints, rest_until, extra)`` per leg: follow the waypoints, then rest at the
            last one until max(arrival, ``rest_until``) + ``extra`` [s] (``rest_until``: the
            window start of its region; ``extra``: a delay of the planner).
        t0: Time of the first waypoint [s] (a multiple of dt).
        heading0: The robot's heading at t0 [rad].
        n_samples: Samples of the whole signal (the tail rests at the last waypoint).
        params: plan_speed, turn_rate.
        dt: Sample period [s].

    Returns:
        (n_samples - k0, 3) values for samples k0 .. n_samples - 1.
    """
    times = [t0]
    points = [np.asarray(legs[0][0][0], float)]
    headings = []  # heading of the interval ending at times[i + 1]
    heading = heading0
    for waypoints, rest_until, extra in legs:
        for q in waypoints[1:]:
            p = points[-1]
            d = np.asarray(q, float) - p
            length = float(np.hypot(*d))
            if length < 1e-9:
                continue
            new = math.atan2(d[1], d[0])
            turn = abs(_wrap(new - heading)) / params.turn_rate
            times.append(times[-1] + turn)  # rest while turning: heading already the new one
            points.append(p)
            headings.append(new)
            times.append(times[-1] + length / params.plan_speed)
            points.append(np.asarray(q, float))
            headings.append(new)
            heading = new
        until = max(rest_until, times[-1]) + extra
        if until > times[-1]:
            times.append(until)
            points.append(points[-1])
            headings.append(heading)
    k0 = round(t0 / dt)
    t = dt * np.arange(k0, n_samples)
    tk = np.array(times)
    pts = np.array(points)
    out = np.empty((t.size, 3))
    out[:, 0] = np.interp(t, tk, pts[:, 0])
    out[:, 1] = np.interp(t, tk, pts[:, 1])
    if headings:
        idx = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(headings) - 1)
        out[:, 2] = np.array(headings)[idx]
        out[t >= tk[-1], 2] = headings[-1]
    else:
        out[:, 2] = heading0
    return out


def _delays(params: PatrolParameters, replanning: bool = False) -> list[tuple[float, float]]:
    """(start delay, dwell at A) pairs by total delay, 1 s apart, up to max_delay each.

    Re-planning (inside a control step) tries start delays only: 11 candidates, not 121.
    """
    steps = np.arange(0.0, params.max_delay + 1e-9, 1.0)
    if replanning:
        return [(float(a), 0.0) for a in steps]
    pairs = [(float(a), float(b)) for a in steps for b in steps]
    return sorted(pairs, key=lambda p: (p[0] + p[1], p[1]))


def gap(values: np.ndarray, others: Sequence[np.ndarray]) -> float:
    """Smallest distance [m] between a (T, 3) demonstration and the (T, 3) others, same samples."""
    gaps = [np.min(np.hypot(*(values[:, :2] - o[:, :2]).T)) for o in others]
    return float(min(gaps, default=math.inf))


def _candidates(
    i: int,
    instance: PatrolInstance,
    params: PatrolParameters,
    spec: Formula,
    pose: np.ndarray,
    k_now: int,
    prefix: np.ndarray | None,
    visit_a: bool,
    planner: GridPlanner,
    n_samples: int,
):
    """Demonstrations for each delay pair, in order (module docstring, step 3)."""
    task = instance.robots[i]
    here = np.asarray(pose[:2], float)
    a_centre, b_centre = task.region_a.center, task.region_b.center
    first = planner.path(here, a_centre if visit_a else b_centre)
    second = planner.path(a_centre, b_centre) if visit_a else None
    dt = TIME_STEP
    t_now = k_now * dt
    for start_delay, dwell in _delays(params, replanning=prefix is not None):
        wait = [here, here]
        if visit_a:
            legs = [
                (wait, t_now, start_delay),
                (first, task.window_a[0], dwell),
                (second, task.window_b[0], 0.0),
            ]
        else:
            legs = [(wait, t_now, start_delay + dwell), (first, task.window_b[0], 0.0)]
        future = timed_signal(legs, t_now, float(pose[2]), n_samples, params)
        values = future if prefix is None else np.vstack([prefix[:k_now], future])
        rho = float(spec.robustness(Signal(values, dt=dt), 0))
        yield values, rho, (start_delay, dwell)


def plan_robot(
    i: int,
    instance: PatrolInstance,
    params: PatrolParameters,
    spec: Formula,
    pose: np.ndarray,
    others: Sequence[np.ndarray],
    k_now: int = 0,
    prefix: np.ndarray | None = None,
    min_rho: float = 0.02,
    rests: Sequence[Disc] = (),
    strict: bool = True,
) -> Demonstration | None:
    """The first demonstration of robot i (by total delay) that passes both checks, or None.

    With ``strict`` False and no demonstration keeping ``separation``: the one with
    rho >= min_rho that comes closest to it (largest ``gap``), or None.

    Args:
        i: Robot index.
        instance: The instance.
        params: Planner parameters.
        spec: Robot i's parsed spec.
        pose: (3,) its pose at sample k_now.
        others: (T, 3) demonstrations it must keep ``separation`` from.
        k_now: The sample the new demonstration starts planning at (re-planning: now).
        prefix: (>= k_now, 3) the executed samples before k_now (re-planning), or None.
        min_rho: Smallest acceptable rho(s, 0) [m].
        rests: Discs (resting robots) the path must avoid too.
        strict: Only demonstrations that keep ``separation`` (see above).
    """
    n_samples = instance.horizon_samples + 1  # the whole trial, whatever this spec's horizon
    planner = GridPlanner(instance, params, rests)
    best = closest = None
    for visit_a in (True, False) if prefix is not None else (True,):
        try:
            found = _candidates(
                i, instance, params, spec, pose, k_now, prefix, visit_a, planner, n_samples
            )
            for values, rho, delays in found:
                if rho < min_rho:
                    continue
                g = gap(values[k_now:], others)
                demo = Demonstration(values, TIME_STEP, rho, delays, g)
                if g >= params.separation:
                    if best is None or rho > best.rho:
                        best = demo
                    break
                if closest is None or g > closest.gap:
                    closest = demo
        except PlanningError:
            continue
    return best if best is not None or strict else closest


def plan_all(
    instance: PatrolInstance,
    params: PatrolParameters,
    specs: Sequence[Formula],
    poses: np.ndarray,
    min_rho: float = 0.02,
    strict: bool = True,
) -> list[Demonstration]:
    """One demonstration per robot, in index order (module docstring, step 3).

    Args:
        instance: The instance.
        params: Planner parameters.
        specs: Each robot's parsed spec.
        poses: (3, N) poses at t = 0 (after the Robotarium's initialization).
        min_rho: Smallest acceptable rho(s, 0) [m].
        strict: False: a robot with no demonstration that keeps ``separation`` gets the one
            that comes closest (its ``gap``; the robots' barriers and re-planning then keep
            them apart at run time).

    Raises:
        PlanningError: A robot has no demonstration with rho >= min_rho (strict: that keeps
            ``separation`` from the robots planned before it; the message names it).
    """
    if params.coordination in ("spacetime", "grid"):
        return _plan_spacetime(instance, params, specs, poses, min_rho, strict)
    demos: list[Demonstration] = []
    for i in range(instance.n_robots):
        others = [d.values for d in demos]
        demo = plan_robot(i, instance, params, specs[i], poses[:, i], others, min_rho=min_rho)
        if demo is None:  # avoid where the other robots rest, then retry
            rests = [_rest(poses[:, j], params) for j in range(instance.n_robots) if j != i]
            rests += [_rest(d.values[-1], params) for d in demos]
            demo = plan_robot(
                i, instance, params, specs[i], poses[:, i], others, min_rho=min_rho, rests=rests
            )
        if demo is None and not strict:
            demo = plan_robot(
                i, instance, params, specs[i], poses[:, i], others, min_rho=min_rho, strict=False
            )
        if demo is None:
            keeps = f" that keeps {params.separation} m from robots 0..{i - 1}" if i else ""
            raise PlanningError(
                f"robot {i}: no demonstration with rho(s, 0) >= {min_rho} m{keeps} (delays up to "
                f"{params.max_delay} s tried); {_fix(instance, i, min_rho)}"
            )
        demos.append(demo)
    return demos


#: A demonstration led in from the robot's pose (:func:`lead_in`) takes the offset out at this
#: many metres per metre it moves along its path: its direction turns by at most
#: asin(0.1) = 5.7 deg and its speed grows by at most 10 % (0.15 -> 0.165 m/s: inside the
#: filter's 0.19 m/s)
LEAD_IN_SLOPE = 0.1


def lead_in(demo: Demonstration, pose: np.ndarray, spec: Formula) -> Demonstration:
    """``demo``, planned from another start, led in from the robot's ``pose`` at sample 0.

    With o = pose - demo(0) (position only) and a(k) the path length ``demo`` has moved by
    sample k: s'(k) = s(k) + max(0, 1 - a(k) / D) o, D = |o| / LEAD_IN_SLOPE. So s'(0) is the
    robot's position (its tube starts at h = rho^2); while ``demo`` rests (at its start, turning
    in place) s' rests at the pose, so the tracker turns the robot in place as planned; a step
    of s' is the step of s plus at most LEAD_IN_SLOPE times its length, so at most 10 % longer
    and turned by at most asin(LEAD_IN_SLOPE) = 5.7 deg; from the sample at which ``demo`` has
    moved D on, s' is ``demo``. (A path shorter than D takes the offset out over its whole
    length, those bounds then |o| / length; a demonstration that never moves rests at the
    pose.) The heading column is ``demo``'s (the tube weights position only, Q = diag(1, 1, 0)).

    Args:
        demo: A demonstration of (T, 3) values.
        pose: (>= 2,) the robot's pose at sample 0.
        spec: The robot's parsed spec: rho(s', 0) is computed again.

    Returns:
        The led-in demonstration (``demo`` itself if the offset is 0); its ``gap`` is ``demo``'s.
    """
    values = np.array(demo.values, dtype=float)
    offset = np.asarray(pose, float)[:2] - values[0, :2]
    distance = float(np.hypot(*offset))
    if distance == 0.0:
        return demo
    moved = np.r_[0.0, np.cumsum(np.hypot(*np.diff(values[:, :2], axis=0).T))]
    span = min(distance / LEAD_IN_SLOPE, float(moved[-1]))
    w = np.clip(1.0 - moved / span, 0.0, 1.0) if span > 0 else np.ones(len(values))
    values[:, :2] += w[:, None] * offset
    rho = float(spec.robustness(Signal(values, dt=demo.dt), 0))
    return Demonstration(values, demo.dt, rho, demo.delays, demo.gap)


def closest_pair(demos: Sequence[Demonstration]) -> float:
    """Smallest distance [m] between two of the demonstrations at one sample (inf: < 2)."""
    out = math.inf
    for a, first in enumerate(demos):
        out = min(out, gap(first.values, [d.values for d in demos[a + 1 :]]))
    return out


def plan_from_requested(
    instance: PatrolInstance,
    params: PatrolParameters,
    specs: Sequence[Formula],
    poses: np.ndarray,
    min_rho: float = 0.02,
) -> tuple[list[Demonstration], bool]:
    """The plan from the instance's requested starts, led in from ``poses`` (the step 0 plan).

    The generator checked :func:`plan_all` at the requested starts (``strict_separation``: every
    pair ``separation`` apart); the Robotarium's initialization leaves the robots off them (up
    to its 0.05 m and 0.2 rad), and a plan made at those poses starts from other grid cells and
    other start turns, which may not be separated. So the plan made here is the one at the
    requested starts, each demonstration led in from its robot's pose (:func:`lead_in`: a pair
    keeps at least its planned distance - |o_i| - |o_j|, o the robots' offsets). If a
    led-in demonstration has rho(s, 0) < ``min_rho``, or there is no plan at the requested
    starts (``PlanningError``), the plan made at ``poses`` (``plan_all(..., strict=False)``) is
    taken. If the led-in plan has two demonstrations closer than ``separation``
    (:func:`closest_pair`), the plan at ``poses`` is made too and the one whose closest pair is
    farther apart is taken (the led-in one on a tie, and when no plan at ``poses`` exists).

    Args:
        instance: The instance (its requested starts: ``initial_poses()``).
        params: Planner parameters.
        specs: Each robot's parsed spec.
        poses: (3, N) the poses at t = 0 (after the Robotarium's initialization).
        min_rho: Smallest acceptable rho(s, 0) [m].

    Returns:
        One demonstration per robot, and True if they are the led-in plan (False: the plan at
        ``poses``).

    Raises:
        PlanningError: As ``plan_all(instance, params, specs, poses, strict=False)`` when the
            requested starts give no usable plan either (none, or a led-in rho below
            ``min_rho``).
    """
    poses = np.asarray(poses, float)
    try:
        planned = plan_all(instance, params, specs, instance.initial_poses(), min_rho, strict=False)
    except PlanningError:
        return plan_all(instance, params, specs, poses, min_rho, strict=False), False
    led = [lead_in(d, poses[:, i], specs[i]) for i, d in enumerate(planned)]
    if all(d.rho >= min_rho for d in led):
        closest = closest_pair(led)
        if closest >= params.separation:
            return led, True
    else:
        closest = -math.inf
    try:
        here = plan_all(instance, params, specs, poses, min_rho, strict=False)
    except PlanningError:
        if closest == -math.inf:  # the led-in plan is no plan either (a rho below min_rho)
            raise
        return led, True
    return (here, False) if closest_pair(here) > closest else (led, True)


def _plan_spacetime(
    instance: PatrolInstance,
    params: PatrolParameters,
    specs: Sequence[Formula],
    poses: np.ndarray,
    min_rho: float,
    strict: bool,
) -> list[Demonstration]:
    """``plan_all`` with ``coordination = "spacetime"`` (``stl_cbf.patrol.spacetime``).

    A robot the prioritized planner leaves without a demonstration raises (``strict``) or gets
    the delay planner's demonstration that comes closest to ``separation`` from the others.
    """
    # both import this module
    from stl_cbf.patrol.gridtime import plan_grid
    from stl_cbf.patrol.spacetime import plan_prioritized

    plan = plan_grid if params.coordination == "grid" else plan_prioritized
    demos, order = plan(instance, params, specs, poses, min_rho)
    for i in order:
        if demos[i] is not None:
            continue
        if strict:
            raise PlanningError(
                f"robot {i}: no demonstration with rho(s, 0) >= {min_rho} m that keeps "
                f"{params.separation} m from the other robots at every sample (space-time "
                f"planning, priority order {order}); {_fix(instance, i, min_rho)}"
            )
        others = [d.values for d in demos if d is not None]
        demos[i] = plan_robot(
            i, instance, params, specs[i], poses[:, i], others, min_rho=min_rho, strict=False
        )
        if demos[i] is None:
            raise PlanningError(
                f"robot {i}: no demonstration with rho(s, 0) >= {min_rho} m ({params.coordination} "
                f"planning, then delays up to {params.max_delay} s tried); "
                f"{_fix(instance, i, min_rho)}"
            )
    return demos


def start_clearance(instance: PatrolInstance, i: int) -> tuple[float, str]:
    """Robot i's start's distance [m] into the ``arena`` box and out of the keep-out discs.

    With the default spec (``G[0,d](!keep_out & arena)`` at sample 0) every demonstration's
    rho(s, 0) is at most this distance, whatever the planner does.

    Returns:
        The smallest distance and what it is to (``"the arena box edge"``, ``"keep-out disc
        k"``).
    """
    x, y = instance.robots[i].start[:2]
    x0, x1, y0, y1 = instance.arena_box()
    out = (min(x - x0, x1 - x, y - y0, y1 - y), "the arena box edge")
    for k, d in enumerate(instance.keep_out):
        out = min(out, (math.hypot(x - d.x, y - d.y) - d.radius, f"keep-out disc {k}"))
    return float(out[0]), out[1]


def _fix(instance: PatrolInstance, i: int, min_rho: float = -math.inf) -> str:
    """What to change when robot i has no demonstration: its start if its clearance is below
    ``min_rho`` (:func:`start_clearance`), else its regions, or its windows, which the planner
    visits A_i and B_i in, and which must lie inside its spec's time intervals."""
    task = instance.robots[i]
    c, what = start_clearance(instance, i)
    default = default_spec(task.window_a, task.window_b, bool(instance.keep_out))
    if task.spec_text == default and c < min_rho:
        x, y = task.start[:2]
        always = default[default.index("G[") :]  # the default spec's always part, whole
        return (
            f"its start ({x:g}, {y:g}) is the cause: it is {c:.4g} m from {what}, so its spec's "
            f"{always} gives rho(s, 0) <= {c:.4g} m < {min_rho} m for any demonstration; "
            f"move the start at least {min_rho} m (better 0.05 m) away from {what}"
        )
    return (
        f"move its regions or widen its windows (window_A = {list(task.window_a)}, window_B = "
        f"{list(task.window_b)}: the planner visits A_i and B_i within them, so they must lie "
        f"inside the intervals of its spec {task.spec_text!r})"
    )


def _rest(pose: np.ndarray, params: PatrolParameters) -> Disc:
    """A resting robot as a disc the planner inflates by its clearance to ``separation``."""
    return Disc(float(pose[0]), float(pose[1]), max(1e-3, params.separation - params.clearance))
