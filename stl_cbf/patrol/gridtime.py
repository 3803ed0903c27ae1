"""Space-time grid planning: walks that side-step and wait, against a reservation table.

With ``coordination = "grid"`` a robot's demonstration is a walk on a graph in space-time: the
cells of the planner's grid (``GridPlanner``: ``grid`` m cells that keep ``clearance`` from the
discs and the ``arena`` box) at **layers** t = 0, 1, ..., L, one layer every ``tau`` samples of
dt = 0.033 s, ``tau`` the samples a diagonal move g sqrt 2 takes at ``plan_speed`` (g = 0.04 m,
0.15 m/s: tau = 12, 0.396 s; a diagonal runs at 0.143 m/s, a side move at 0.101 m/s). A state
is (cell, heading h * 45 deg): from layer to layer a robot waits, turning in place by at most
45 deg, or moves one cell along its heading, turned by at most 45 deg; so it may leave the
straight line to let another robot pass, or wait anywhere, and never turns sharper than the
unicycle's tracker follows. It first turns in place at its start (|heading change towards
A_i| / ``turn_rate``). The demonstration interpolates the cell centres linearly between layers,
its heading that of the next move; the robot waits at its exact start (off its cell by at most
half a diagonal, or more in a strip between a disc and the box edge) and takes that offset out
over its first ``BLEED`` moves (or, if that would move faster than the smoothing bound allows,
over proportionally more: BLEED |offset| / (g sqrt(2) / 2)); a triangular moving average over
2 tau + 1 samples rounds the walk's corners and ramps its speed (it moves a sample by at most
``smooth_bound`` ~ 0.02 m; a walk it would move more is not taken).

**Reservation table** (:class:`SpaceTimeGrid`): ``blocked[t]`` marks the cells within
R = separation + margin of any reserved robot's samples between layers t - 1 and t + 1 (every
other sample). With the full margin g sqrt(2) / 2 + 0.2 m/s * dt + ``smooth_bound`` a walk on
free cells keeps ``separation`` from every reserved robot at every sample: between two layers
the robot is within g sqrt(2) / 2 of one of the two cells, the reserved positions are checked
every other sample, and the smoothing moves it by at most ``smooth_bound``. ``plan_grid`` uses
an optimistic table (margin ``OPTIMISTIC_MARGIN`` = 0) first and checks the walk's distance
to every reserved demonstration exactly, then the full one.

**One robot** (:meth:`SpaceTimeGrid.plan`): stages 0 (A_i not yet visited), 1 (A_i visited),
2 (B_i visited). A forward sweep over the layers gives the reachable (stage, heading, cell)
sets, numpy shifts of boolean grids; stage 0 -> 1 at a cell within ``goal_tolerance`` of A_i's
centre at a layer in A_i's window, 1 -> 2 likewise at B_i. At the last layer it **parks**: of
the stage-2 cells it can reach, the one farthest (up to ``separation`` + 0.1 m) from the
straight paths start -> A -> B of the robots not planned yet, and of those the nearest to B_i,
so a robot that has finished waits off the others' way rather than at its B centre. The walk is
traced back from there, waiting whenever the reachable sets allow (it drives early, waits late)
and going straight on where it can. Then rho(s, 0) >= ``min_rho`` is checked with its spec.

**Priorities** (:func:`plan_grid`): decreasing straight-line travel time (least slack first);
a robot is planned around the starts of the robots not planned yet (blocked throughout), then
around them for the first quarter of the trial, then without them; a robot with none gets
priority 0 and planning restarts (at most 2N restarts).

**Re-planning** (:class:`GridReplanner`, switch ``replan_grid``): the same sweep from the
robot's pose at sample k (its walk starts at layer ceil(k / tau), the executed samples are the
past), its remaining stages (A_i unless the past visited it), against a table of the other
robots' remaining demonstrations (stamped once per demonstration) and their current positions.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from stl_cbf import Formula, Signal
from stl_cbf.patrol.instance import PatrolInstance, RobotTask
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import Demonstration, GridPlanner, PlanningError, gap
from stl_cbf.patrol.spacetime import nominal_duration

OPTIMISTIC_MARGIN = 0.0  # [m] the first reservation table: cells separation from reserved samples
BLEED = 3  # moves over which a robot's start offset from its cell is taken out
MAX_SPEED = 0.2  # [m/s] bound on a reserved robot's speed (the Robotarium's), for the slack


def layer_samples(params: PatrolParameters, dt: float = TIME_STEP) -> int:
    """tau: samples per layer, so that a diagonal move g sqrt 2 is no faster than plan_speed."""
    return max(1, math.ceil(params.grid * math.sqrt(2.0) / params.plan_speed / dt - 1e-9))


#: (di, dj) of heading h * 45 deg, h = 0 .. 7
DIRECTIONS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def _shift(a: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i + di, j + dj] = a[i, j] (False where nothing shifts in)."""
    out = np.zeros_like(a)
    nx, ny = a.shape
    out[max(di, 0) : nx + min(di, 0), max(dj, 0) : ny + min(dj, 0)] = a[
        max(-di, 0) : nx + min(-di, 0), max(-dj, 0) : ny + min(-dj, 0)
    ]
    return out


def _moved(near: np.ndarray) -> np.ndarray:
    """(8, nx, ny): near[h] | near[h] shifted one cell along heading h (:func:`_shift`)."""
    out = near.copy()
    nx, ny = near.shape[1:]
    for h, (di, dj) in enumerate(DIRECTIONS):
        out[h, max(di, 0) : nx + min(di, 0), max(dj, 0) : ny + min(dj, 0)] |= near[
            h, max(-di, 0) : nx + min(-di, 0), max(-dj, 0) : ny + min(-dj, 0)
        ]
    return out


def _polyline_distance(px: np.ndarray, py: np.ndarray, points: Sequence[np.ndarray]) -> np.ndarray:
    """Distance from every (px, py) to the polyline through ``points``."""
    out = np.full(px.shape, np.inf)
    for p, q in itertools.pairwise(points):
        d = q - p
        dd = float(d @ d)
        s = np.zeros(px.shape) if dd == 0 else ((px - p[0]) * d[0] + (py - p[1]) * d[1]) / dd
        s = np.clip(s, 0.0, 1.0)
        out = np.minimum(out, np.hypot(px - p[0] - s * d[0], py - p[1] - s * d[1]))
    return out


class SpaceTimeGrid:
    """The space-time graph of one instance and its reservation table (module docstring).

    Args:
        instance: The instance (discs, arena box, horizon).
        params: grid, clearance, separation, plan_speed, turn_rate.
        separation: Distance to keep from reserved robots [m] (default ``params.separation``).
    """

    def __init__(
        self,
        instance: PatrolInstance,
        params: PatrolParameters,
        separation: float | None = None,
        goal_tolerance: float = 0.03,
        margin: float | None = None,
    ) -> None:
        self.instance = instance
        self.params = params
        self.planner = GridPlanner(instance, params)
        self.free = self.planner.free
        self.xs, self.ys = self.planner.xs, self.planner.ys
        self.gx, self.gy = np.meshgrid(self.xs, self.ys, indexing="ij")
        self.tau = layer_samples(params)
        self.n_samples = instance.horizon_samples + 1
        self.L = (self.n_samples - 1) // self.tau
        self.separation = params.separation if separation is None else separation
        g = params.grid
        kernel = np.convolve(np.ones(self.tau + 1), np.ones(self.tau + 1))
        self.kernel = kernel / kernel.sum()
        offsets = np.abs(np.arange(kernel.size) - self.tau)
        # a smoothed sample is a kernel average of samples j away, each within j moves of at
        # most g sqrt 2 / tau: it moves at most that times the kernel's mean |j|
        self.smooth_bound = float(self.kernel @ offsets) * g * math.sqrt(2.0) / self.tau
        bound = g * math.sqrt(2.0) / 2.0 + MAX_SPEED * TIME_STEP + self.smooth_bound
        self.radius = self.separation + (bound if margin is None else margin)
        self.goal_tolerance = goal_tolerance
        self.blocked = np.zeros((self.L + 1, *self.free.shape), dtype=bool)

    # --- reservation -------------------------------------------------------------------------
    def _stamp(self, mask: np.ndarray, points: np.ndarray, radius: float) -> None:
        """Mark in ``mask`` (nx, ny) the cells within ``radius`` of any of ``points`` (M, 2)."""
        g = self.params.grid
        if len(points) > 1 and np.all(points == points[0]):  # a resting robot: one disc
            points = points[:1]
        lo = np.floor((points.min(axis=0) - radius - self.planner.lo) / g).astype(int)
        hi = np.ceil((points.max(axis=0) + radius - self.planner.lo) / g).astype(int) + 1
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, self.free.shape)
        if np.any(hi <= lo):
            return
        px = self.gx[lo[0] : hi[0], lo[1] : hi[1]]
        py = self.gy[lo[0] : hi[0], lo[1] : hi[1]]
        d2 = (px[..., None] - points[:, 0]) ** 2 + (py[..., None] - points[:, 1]) ** 2
        mask[lo[0] : hi[0], lo[1] : hi[1]] |= np.any(d2 < radius * radius, axis=-1)

    def reserve(self, positions: np.ndarray, k0: int = 0) -> None:
        """Reserve a robot's (T, 2) positions at samples k0 .. k0 + T - 1 (module docstring)."""
        positions = np.asarray(positions, float)[:, :2]
        tau = self.tau
        for t in range(self.L + 1):
            a = max(k0, (t - 1) * tau)
            b = self.n_samples - 1 if t == self.L else min(self.n_samples - 1, (t + 1) * tau)
            if b < a or a - k0 >= len(positions):
                continue
            window = positions[a - k0 : b - k0 + 1 : 2]
            if (b - a) % 2:
                window = np.vstack([window, positions[min(b - k0, len(positions) - 1)]])
            self._stamp(self.blocked[t], window, self.radius)

    def block_point(
        self, point: np.ndarray, until: int | None = None, radius: float | None = None
    ) -> np.ndarray:
        """(L + 1, nx, ny) cells within ``radius`` (the table's) of ``point`` at layers < until."""
        out = np.zeros_like(self.blocked)
        disc = np.zeros(self.free.shape, dtype=bool)
        r = self.radius if radius is None else radius
        self._stamp(disc, np.asarray(point, float)[None, :2], r)
        out[: self.L + 1 if until is None else until] = disc
        return out

    # --- one robot ---------------------------------------------------------------------------
    def _cells_near(self, point: np.ndarray) -> np.ndarray:
        near = np.hypot(self.gx - point[0], self.gy - point[1]) <= self.goal_tolerance
        near &= self.free
        if not near.any():  # the nearest free cell
            i, j = self.planner.nearest_cell(np.asarray(point, float))
            near[i, j] = True
        return near

    def plan(
        self,
        i: int,
        spec: Formula,
        pose: np.ndarray,
        extra_blocked: np.ndarray | None = None,
        avoid: Sequence[Sequence[np.ndarray]] = (),
        min_rho: float = 0.02,
        k0: int = 0,
        stage0: int = 0,
        prefix: np.ndarray | None = None,
        hold: int = 0,
        park_points: np.ndarray | None = None,
        use_table: bool = True,
    ) -> Demonstration | None:
        """Robot i's demonstration from ``pose`` at sample k0 (module docstring), or None.

        Args:
            i: Robot index.
            spec: Its parsed spec.
            pose: (3,) its pose at sample k0.
            extra_blocked: (L + 1, nx, ny) more blocked cells (starts of robots not planned).
            avoid: Polylines (lists of (2,) points) its parking cell keeps away from.
            min_rho: Smallest acceptable rho(s, 0) of the whole demonstration [m].
            k0: The sample it starts from (re-planning: now); its walk starts at layer
                t0 = ceil(k0 / tau) and it rests at ``pose`` until then.
            stage0: 0: A_i still to visit; 1: visited (re-planning: the executed past did).
            prefix: (>= k0, 3) the executed samples before k0 (the demonstration's past).
            hold: Its start cell stays free at layers t0 .. t0 + hold, blocked or not (a
                re-plan starts where the robot is, which may be near another robot).
            park_points: (M, 2) points its parking cell keeps away from (instead of
                ``avoid``'s polylines; only the reachable cells are scored).
            use_table: False: ``extra_blocked`` is the whole table (``blocked`` unused).
        """
        task = self.instance.robots[i]
        params = self.params
        tau, L = self.tau, self.L
        dt = TIME_STEP
        if stage0 not in (0, 1):
            raise ValueError(f"stage0 = {stage0!r}: must be 0 (A_i to visit) or 1 (visited)")
        if not 0 <= k0 < self.n_samples or (k0 > 0 and (prefix is None or len(prefix) < k0)):
            raise ValueError(
                f"k0 = {k0!r}: must be in [0, {self.n_samples - 1}], with a prefix of >= k0 "
                "executed samples when > 0"
            )
        t0 = -(-k0 // tau)  # ceil(k0 / tau)
        if t0 > L:
            return None
        if not use_table:
            if extra_blocked is None:
                raise ValueError("use_table=False needs the whole table as extra_blocked")
            blocked = extra_blocked
        elif extra_blocked is None:
            blocked = self.blocked
        else:
            blocked = self.blocked | extra_blocked
        ok = self.free[None] & ~blocked
        here = np.asarray(pose[:2], float)
        try:
            s0 = self.planner.nearest_cell(here)
        except PlanningError:
            return None
        if hold:
            ok[t0 : t0 + hold + 1, s0[0], s0[1]] = True
        a_centre, b_centre = task.region_a.center, task.region_b.center
        goals = [self._cells_near(a_centre), self._cells_near(b_centre)]
        windows = [
            (math.ceil(w[0] / (tau * dt) - 1e-9), math.floor(w[1] / (tau * dt) + 1e-9))
            for w in (task.window_a, task.window_b)
        ]
        h0 = round(float(pose[2]) / (math.pi / 4)) % 8  # its heading, to the nearest 45 deg
        # it first turns in place towards its next region at turn_rate (a random start heading
        # may be pi away; 45 deg per layer would be faster than the tracker turns)
        d = (a_centre if stage0 == 0 else b_centre) - here
        turn = abs((math.atan2(d[1], d[0]) - float(pose[2]) + math.pi) % (2 * math.pi) - math.pi)
        # (a re-plan, k0 > 0, may start moving after one layer: it may be in another's way)
        n_min = 2 if k0 == 0 else 1
        n_still = max(n_min, math.ceil(turn / params.turn_rate / (tau * dt) - 1e-9))
        shape = self.free.shape
        reach = np.zeros((L + 1, 3, 8, *shape), dtype=bool)
        reach[t0, stage0, h0][s0] = True
        for t in range(t0 + 1, L + 1):
            for s in range(stage0, 3):
                prev = reach[t - 1, s]
                if not prev.any():
                    continue
                # heading h is reached from h - 1, h, h + 1: wait (turning in place by at most
                # 45 deg) or move one cell along h
                near = prev | np.roll(prev, 1, axis=0) | np.roll(prev, -1, axis=0)
                row = near if t <= t0 + n_still else _moved(near)
                np.logical_and(row, ok[t], out=reach[t, s])
            for s in range(2):
                lo, hi = windows[s]
                if lo <= t <= hi:
                    reach[t, s + 1] |= reach[t, s] & goals[s][None]
            if t > windows[0][1]:
                reach[t, 0] = False
            if t > windows[1][1]:
                reach[t, 1] = False
            if not reach[t].any():
                return None
        final = reach[L, 2].any(axis=0)
        if not final.any():
            return None
        if park_points is not None:
            score = np.full(shape, np.inf)
            if len(park_points):
                cand = np.argwhere(final)
                px, py = self.xs[cand[:, 0]], self.ys[cand[:, 1]]
                pts = np.asarray(park_points, float)
                d2 = (px[:, None] - pts[:, 0]) ** 2 + (py[:, None] - pts[:, 1]) ** 2
                score[cand[:, 0], cand[:, 1]] = np.sqrt(d2.min(axis=1))
            cells = self._trace(reach, final, goals, windows, (), b_centre, t0, score)
        else:
            cells = self._trace(reach, final, goals, windows, avoid, b_centre)
        centres = np.c_[self.xs[cells[:, 0]], self.ys[cells[:, 1]]]
        # it waits at its exact start, off its cell by at most half a diagonal, and takes the
        # offset out over its first BLEED moves (a step onto the cell alone would be a slow
        # move the tracker turns towards); plan_grid checks the separation of the result.
        # A start farther off (a strip between a disc and the box edge, a box corner) may make
        # that too fast for the smoothing bound: then the offset is taken out over
        # proportionally more moves, at most g sqrt(2) / 2 / BLEED a layer as from a start
        # within half a diagonal; if even that is too fast, no walk (None)
        offset = here - centres[0]
        changed = np.flatnonzero(np.any(cells[1:] != cells[:-1], axis=1))
        m = int(changed[0]) + 1 if changed.size else len(cells)
        half = params.grid * math.sqrt(2.0) / 2.0
        slow = max(BLEED, math.ceil(BLEED * float(np.hypot(*offset)) / half - 1e-9))
        values = None
        for n_bleed in dict.fromkeys((BLEED, slow)):
            w = np.clip(1.0 - (np.arange(len(cells)) - m + 1) / n_bleed, 0.0, 1.0)
            positions = centres + w[:, None] * offset
            future = self._samples(positions, float(pose[2]), k0)
            if future is not None:
                values = future if k0 == 0 else np.vstack([np.asarray(prefix, float)[:k0], future])
                break
        if values is None:
            return None
        rho = float(spec.robustness(Signal(values, dt=dt), 0))
        if rho < min_rho:
            return None
        k_a = int(np.argmax(np.hypot(*(values[:, :2] - a_centre).T) <= self.goal_tolerance))
        return Demonstration(values, dt, rho, (0.0, round(k_a * dt, 3)))

    def _trace(
        self, reach, final, goals, windows, avoid, b_centre, t0: int = 0, score=None
    ) -> np.ndarray:
        """(L + 1 - t0, 2) cells of the walk from layer t0 that ends parked in ``final``.

        The parking cell keeps away from ``avoid``'s polylines, or by ``score`` (nx, ny): each
        cell's distance to what it keeps away from (module docstring).
        """
        L = self.L
        if score is not None:
            pass
        elif avoid:
            score = np.min([_polyline_distance(self.gx, self.gy, line) for line in avoid], axis=0)
        else:
            score = np.full(self.free.shape, np.inf)
        cap = self.separation + 0.1
        b = b_centre
        key = np.where(
            final, -np.minimum(score, cap) * 1e3 + np.hypot(self.gx - b[0], self.gy - b[1]), np.inf
        )
        c = np.unravel_index(int(np.argmin(key)), final.shape)
        h = int(np.argmax(reach[L, 2][(slice(None), *c)]))
        out = np.empty((L + 1 - t0, 2), dtype=int)
        s = 2
        for t in range(L, t0, -1):
            out[t - t0] = c
            while s > 0 and windows[s - 1][0] <= t <= windows[s - 1][1]:
                if goals[s - 1][c] and reach[t, s - 1, h][c]:
                    s -= 1  # visited its region here: the walk before is of the stage before
                else:
                    break
            prev = reach[t - 1, s]
            turns = (h, (h - 1) % 8, (h + 1) % 8)  # straight on first
            waited = next((g for g in turns if prev[g][c]), None)
            if waited is not None:  # wait: drive early, wait late
                h = waited
                continue
            di, dj = DIRECTIONS[h]
            c = (c[0] - di, c[1] - dj)
            moved = next((g for g in turns if prev[g][c]), None)
            if moved is None:  # cannot happen: reach[t] comes from reach[t - 1]
                raise PlanningError("space-time trace lost its way")
            h = moved
        out[0] = c
        return out

    def _samples(self, positions: np.ndarray, heading0: float, k0: int = 0) -> np.ndarray | None:
        """(n_samples - k0, 3) values: positions interpolated between layers, move headings.

        None if the smoothing would move a sample more than ``smooth_bound`` (the table's
        margin assumes it does not): a walk whose start offset is taken out too fast.

        ``positions`` are the walk's at layers t0 .. L (t0 = ceil(k0 / tau)); it rests at the
        first of them from sample k0 to layer t0. While it waits the heading is already that of
        its next move (it turns in place); after its last move it keeps that move's heading.
        """
        tau, n = self.tau, self.n_samples
        t0 = -(-k0 // tau)
        k = np.arange(k0, n)
        t_layer = np.arange(t0, self.L + 1) * tau
        if t0 * tau > k0:  # it rests where it is until its first layer
            t_layer = np.r_[k0, t_layer]
            positions = np.vstack([positions[:1], positions])
        x = np.interp(k, t_layer, positions[:, 0])
        y = np.interp(k, t_layer, positions[:, 1])
        steps = np.diff(positions, axis=0)
        # a move of less than half a cell (the start onto its cell) gives no heading
        moving = np.hypot(*steps.T) > 0.5 * self.params.grid
        head = np.arctan2(steps[:, 1], steps[:, 0])
        n_layers = len(steps)
        layer_heading = np.empty(n_layers) if n_layers else np.array([heading0])
        nxt = head[np.flatnonzero(moving)[-1]] if moving.any() else heading0
        for t in range(n_layers - 1, -1, -1):  # a waiting layer takes its next move's heading
            if moving[t]:
                nxt = head[t]
            layer_heading[t] = nxt
        idx = np.clip(np.searchsorted(t_layer, k, side="right") - 1, 0, len(layer_heading) - 1)
        theta = layer_heading[idx]
        # a triangular moving average over 2 tau + 1 samples rounds the walk's corners and
        # ramps its speed, which the unicycle follows; ends padded (it rests there)
        smooth = [
            np.convolve(np.pad(v, tau, mode="edge"), self.kernel, mode="valid") for v in (x, y)
        ]
        moved = float(np.max(np.hypot(smooth[0] - x, smooth[1] - y)))
        if moved > self.smooth_bound + 1e-9:
            return None
        return np.c_[smooth[0], smooth[1], theta]


def plan_grid(
    instance: PatrolInstance,
    params: PatrolParameters,
    specs: Sequence[Formula],
    poses: np.ndarray,
    min_rho: float = 0.02,
) -> tuple[list[Demonstration | None], list[int]]:
    """One demonstration per robot by prioritized space-time grid planning (module docstring).

    Args:
        instance: The instance.
        params: Planner parameters.
        specs: Each robot's parsed spec.
        poses: (3, N) poses at t = 0.
        min_rho: Smallest acceptable rho(s, 0) [m].

    Returns:
        Per robot its demonstration (None: none found in the last ordering tried) and the
        order of that last attempt.
    """
    N = instance.n_robots
    order = sorted(range(N), key=lambda i: (-nominal_duration(i, instance, params), i))
    lines = [
        [poses[:2, j].astype(float), t.region_a.center, t.region_b.center]
        for j, t in enumerate(instance.robots)
    ]
    demos: list[Demonstration | None] = [None] * N
    # the optimistic table first (its walks are checked exactly), then the guaranteed one
    grids = [
        SpaceTimeGrid(instance, params, margin=OPTIMISTIC_MARGIN),
        SpaceTimeGrid(instance, params),
    ]
    quarter = grids[0].L // 4
    start_blocks = [[g.block_point(poses[:2, j]) for j in range(N)] for g in grids]
    for _restart in range(2 * N + 1):
        for grid in grids:
            grid.blocked[:] = False
        demos = [None] * N
        failed = None
        for rank, i in enumerate(order):
            unplanned = order[rank + 1 :]
            avoid = [lines[j] for j in unplanned]
            others = [demos[j].values for j in order[:rank]]
            demo = None
            for mode in ("all", "early", "none"):
                for grid, blocks_of in zip(grids, start_blocks, strict=True):
                    extra = np.zeros_like(grid.blocked)
                    if mode != "none":
                        for j in unplanned:
                            extra |= blocks_of[j]
                        if mode == "early":
                            extra[quarter:] = False
                    demo = grid.plan(i, specs[i], poses[:, i], extra, avoid, min_rho)
                    g = -math.inf if demo is None else gap(demo.values, others)
                    if g >= params.separation:
                        break
                    demo = None
                if demo is not None:
                    break
            if demo is None:
                failed = i
                break
            demos[i] = Demonstration(demo.values, demo.dt, demo.rho, demo.delays, g)
            for grid in grids:
                grid.reserve(demo.values)
        if failed is None:
            return demos, order
        if order[0] == failed:
            return demos, order
        order = [failed] + [j for j in order if j != failed]
    return demos, order


HOLD_LAYERS = 3  # a re-plan may wait at its start cell this many layers (~1.2 s), blocked or not
CONFLICT_LAYERS = 5  # ... for this many layers (~2 s) beyond the hold


def visited_a(task: RobotTask, prefix: np.ndarray, margin: float = 0.04) -> bool:
    """Whether the executed ``prefix`` (K, >= 2) was ``margin`` inside A_i in A_i's window."""
    k = np.arange(len(prefix)) * TIME_STEP
    inside = (k >= task.window_a[0] - 1e-9) & (k <= task.window_a[1] + 1e-9)
    if not inside.any():
        return False
    d = np.hypot(*(np.asarray(prefix, float)[inside, :2] - task.region_a.center).T)
    return bool(np.min(d) <= task.region_a.radius - margin)


class GridReplanner:
    """Run-time re-planning on one instance's space-time grid (:meth:`replan`).

    Each other robot's demonstration is stamped into a table of its own (the optimistic
    radius, separation + ``OPTIMISTIC_MARGIN``; the walk is then checked exactly) and kept
    while that demonstration stays the robot's; a re-plan ORs the tables of the robots it plans
    against, so a control step that re-plans pays for the sweeps, not for the stamping.

    Args:
        instance: The instance.
        params: Re-planning parameters (``separation``: what a re-plan keeps from the others'
            remaining demonstrations; ``robot_distance``: the barrier's distance).
    """

    def __init__(self, instance: PatrolInstance, params: PatrolParameters) -> None:
        self.grid = SpaceTimeGrid(instance, params)
        self.radius = self.grid.separation + OPTIMISTIC_MARGIN
        self._tables: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def table(self, j: int, values: np.ndarray) -> np.ndarray:
        """(L + 1, nx, ny) cells robot j's demonstration ``values`` (n_samples, >= 2) blocks."""
        hit = self._tables.get(j)
        if hit is not None and hit[0] is values:
            return hit[1]
        grid = self.grid
        full, saved = grid.radius, grid.blocked
        try:
            grid.radius, grid.blocked = self.radius, np.zeros_like(saved)
            grid.reserve(np.asarray(values, float)[:, :2])
            out = grid.blocked
        finally:
            grid.radius, grid.blocked = full, saved
        self._tables[j] = (values, out)
        return out

    def replan(
        self,
        i: int,
        spec: Formula,
        pose: np.ndarray,
        others: dict[int, np.ndarray],
        positions: dict[int, np.ndarray],
        k_now: int,
        prefix: np.ndarray,
        min_rho: float = 1e-3,
    ) -> Demonstration | None:
        """Robot i's new demonstration from ``pose`` at sample k_now, or None.

        The executed ``prefix[:k_now]`` is the demonstration's past; the walk starts where the
        robot is (the new tube is centred on it now: h = rho^2) against the reservation table
        of the other robots' demonstrations (``others``, from k_now on) and, for the first
        ``HOLD_LAYERS`` layers, their current ``positions`` (disc of the barrier's distance:
        they may be off their demonstrations); at those layers it may also wait at its start
        cell (it may be near another robot now: the barriers keep them apart). Its remaining
        stages: A_i if the past has not visited it (:func:`visited_a`) and its window is open,
        then B_i; it parks off the others' remaining paths. The walk's distance to the kept
        demonstrations is checked exactly (>= separation after the hold); if that fails and a
        robot's demonstration passes within separation of it during the hold (in conflict with
        it now), once more without those robots' demonstrations for the hold and
        ``CONFLICT_LAYERS`` layers more, their current positions blocked instead (they re-plan
        around this one when their filters block them); from then on their demonstrations are
        blocked again and kept ``robot_distance`` from, checked exactly (a parked robot never
        re-plans). rho(s, 0) of the whole demonstration >= ``min_rho``.

        Args:
            i: Robot index.
            spec: Its parsed spec.
            pose: (3,) its pose at k_now.
            others: Robot index -> its (n_samples, >= 2) demonstration (the same array
                object while it is in force: the tables are kept by identity).
            positions: Robot index -> its (2,) position now.
            k_now: The current sample (> 0).
            prefix: (>= k_now, >= 2) the executed poses (the past).
            min_rho: Smallest acceptable rho(s, 0) [m].

        Raises:
            ValueError: k_now outside [1, horizon], a prefix shorter than k_now, or a
                demonstration not of n_samples samples.
        """
        grid = self.grid
        n = grid.n_samples
        if not 0 < k_now < n or len(prefix) < k_now:
            raise ValueError(
                f"k_now = {k_now!r}: must be in [1, {n - 1}] with >= k_now executed samples "
                f"(got {len(prefix)})"
            )
        for j, o in others.items():
            if np.shape(o)[0] != n or np.ndim(o) != 2:
                raise ValueError(
                    f"others[{j}] has shape {np.shape(o)}: give the whole demonstration, "
                    f"({n}, >= 2)"
                )
        task = grid.instance.robots[i]
        prefix = np.asarray(prefix, float)[:k_now]
        if visited_a(task, prefix):
            stages = [1]
        elif k_now * TIME_STEP <= task.window_a[1]:
            stages = [0, 1]  # A_i still to visit; if that fails, as if visited (rho decides)
        else:
            stages = [1]
        t0 = -(-k_now // grid.tau)
        hold_until = min(grid.L + 1, t0 + HOLD_LAYERS + 1)
        rest = {j: np.asarray(o, float)[k_now:, :2] for j, o in others.items()}
        # it parks off the others' remaining paths: their positions once a layer (<= 0.08 m
        # apart at the Robotarium's 0.2 m/s)
        park = np.concatenate([o[:: grid.tau] for o in rest.values()] + [np.zeros((0, 2))])
        check_from = min(n - 1, hold_until * grid.tau) - k_now
        here = np.asarray(pose[:2], float)
        conflict = tuple(
            j for j, o in rest.items()
            if np.min(np.hypot(*(o[: check_from + 1] - here).T)) < grid.separation
        )  # fmt: skip
        passes = [(), conflict] if conflict else [()]
        position_blocks = {
            j: [grid.block_point(p, until=min(grid.L + 1, hold_until + extra),
                                 radius=grid.params.robot_distance)
                for extra in (0, CONFLICT_LAYERS)]
            for j, p in positions.items()
        }  # fmt: skip
        # the robots in conflict now are dropped only for the hold and CONFLICT_LAYERS: from
        # then on their demonstrations are blocked again (a parked one never re-plans) and
        # checked at the barrier's distance at least
        after = min(grid.L + 1, hold_until + CONFLICT_LAYERS)
        late_from = min(n - 1, after * grid.tau) - k_now
        for dropped in passes:
            kept = [j for j in others if j not in dropped]
            blocked = np.zeros_like(grid.blocked)
            for j in kept:
                blocked |= self.table(j, others[j])
            for j in dropped:
                blocked[after:] |= self.table(j, others[j])[after:]
            for j, blocks in position_blocks.items():
                blocked |= blocks[j in dropped]
            for stage0 in stages:
                demo = grid.plan(
                    i, spec, pose, blocked, min_rho=min_rho, k0=k_now, stage0=stage0,
                    prefix=prefix, hold=HOLD_LAYERS, park_points=park, use_table=False,
                )  # fmt: skip
                if demo is None:
                    continue
                future = demo.values[k_now + check_from :, :2]
                g = min(
                    (float(np.min(np.hypot(*(future - rest[j][check_from:]).T))) for j in kept),
                    default=math.inf,
                )
                late = demo.values[k_now + late_from :, :2]
                g_dropped = min(
                    (float(np.min(np.hypot(*(late - rest[j][late_from:]).T))) for j in dropped),
                    default=math.inf,
                )
                if g >= grid.separation and g_dropped >= grid.params.robot_distance:
                    return Demonstration(demo.values, demo.dt, demo.rho, demo.delays, g)
        return None
