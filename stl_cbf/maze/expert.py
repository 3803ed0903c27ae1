"""The expert of Section V: a single-integrator waypoint planner and its signal s (T, 3).

"Expert Signal Construction" (Section V): a controlled single integrator produces a waypoint signal
``w`` in W; the expert signal is ``s(t) = [w(t); atan2(w_dot_y, w_dot_x)]``. Here the single
integrator follows BFS waypoints through free cells at constant speed ``speed`` (<= 0.2 m/s), over
the horizon ``[0, 10]`` s, sampled every ``dt`` seconds (default 0.05 s: 201 samples, so 10 s and
the 0.25 s re-query period are whole numbers of samples).

Planner (one :meth:`ExpertPlanner.query`):

1. P_⊙ for both goal sets from the reference start ``x0`` (one BFS,
   :func:`stl_cbf.maze.path_distance.path_distances`), the frozen moving obstacles' cells blocked;
   ⊙ = H if the basing signal B is true, else G.
2. If no goal of ⊙ is reachable (``feasible=False``), hold: ``s(t) = x0`` for all t.
3. Otherwise build candidates and keep the one with the largest robustness margin (ties: first):

   * **forward**: ``x0 ->`` centres of the path cells ``->`` the goal centre, then stay; truncated
     at the sample where ``min(ΔP_⊙, running min of OA)`` is largest (so a late close pass is not
     taken);
   * **forward via the own centre**: the same, but first to the centre of ``x0``'s cell (helps when
     ``x0`` is near a cell border or an obstacle);
   * **detour** (both variants): when the path first leads away from the goal in Euclidean distance
     (a U-shaped path longer than 10 s makes ``ΔP_⊙(10) < 0`` for any path-following signal), go
     out along the path for up to half the horizon, come back along it, and end a short step
     ``δ`` from ``x0`` straight towards the goal centre (``ΔP_⊙ = δ > 0``). The ego tracks only
     the first 0.25 s before the next query, so it still moves along the path;
   * **hold** at ``x0``: ``ΔP_⊙ = 0``, robustness ``min(0, OA(x0)) = 0`` when ``x0`` is safe.

   The candidates are ranked by their margin ``min(ΔP_⊙(end), min_t OA(w(t)))`` computed directly;
   the reported ``rho`` is always the STL formula's robustness ``spec.robustness(signal, 0)``
   (Eq. (28)), which equals that margin for the active goal set.

Heading ``s[:, 2]``: the direction of the segment leaving each sample, ``atan2`` in (-pi, pi];
where ``w`` does not move the previous heading is held, and before the first motion (or when the
whole signal holds) the heading is ``x0``'s own heading (0 if ``x0`` is a 2-vector).

Why the margin is positive: a path between adjacent cell centres stays >= 0.2 m (Chebyshev) from
every cell not on the path, so it is >= 0.2 m from static cells (``OA >= 0.2`` there) and, as the
frozen obstacles' cells (plus cells within 0.03 m of an obstacle) are blocked, >= 0.23 m from moving
obstacles (``OA >= 0.05``); the first segment from ``x0`` stays in the convex union of two cells,
where the distance to the outside is concave, so it keeps at least ``min(OA-like margin at x0,
margin at the next centre)``. ``rho <= OA(x0)`` and ``rho <= P_⊙(x0)`` always: the guarantee
``rho >= 0`` for a feasible query needs a safe start, ``OA(x0) >= 0`` (if the ego itself is inside
an obstacle margin, every signal starting at x0 has ``rho <= OA(x0) < 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.environment import MazeEnvironment
from stl_cbf.maze.grid import CELL_CENTERS
from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance
from stl_cbf.maze.path_distance import OBSTACLE_CELL_CLEARANCE, PathDistance, path_distances

EXPERT_SPEED = 0.2  # [m/s] single-integrator speed (Section V: <= 0.2 m/s, the unicycle's limit)
EXPERT_HORIZON = 10.0  # [s] the 10 s of psi_⊙ (Eq. (23))
EXPERT_DT = 0.05  # [s] sampling period of the expert signal
QUERY_PERIOD = 0.25  # [s] the expert is re-queried this often (Section V, Implementation)
_STILL = 1e-12  # [m] a sample-to-sample displacement below this counts as "not moving"


@dataclass(frozen=True)
class ExpertQuery:
    """The answer of one expert query.

    Attributes:
        values: (T, 3) expert signal ``s``: rows ``[x, y, theta]`` at times ``k * dt`` [m, m, rad].
        dt: sampling period [s].
        rho: ``rho_psi(s, 0)`` from the STL formula (Eq. (28)); the tube radius.
        margin: the planner's own ranking value (equals ``rho`` up to rounding).
        spec: the formula psi (Eq. (23)) that ``rho`` was computed with.
        signal: the :class:`stl_cbf.Signal` of ``values`` with its exogenous data.
        feasible: False if no goal of the active set was reachable (the expert holds).
        basing: the basing signal B at the query.
        goal_set: ``"H"`` if ``basing`` else ``"G"``.
        goal_cell: ``(column, row)`` of the goal that P_⊙ uses (the expert heads for it).
        path_distance: the active :class:`PathDistance` (P_⊙ and its path).
        kind: ``"forward"``, ``"forward-via-centre"``, ``"detour"``, ``"detour-via-centre"`` or
            ``"hold"``.
        x0: (3,) the reference start (pose at the query).
        obstacles: (M, 2) the moving obstacles frozen at the query time.
    """

    values: np.ndarray
    dt: float
    rho: float
    margin: float
    spec: object
    signal: object
    feasible: bool
    basing: bool
    goal_set: str
    goal_cell: tuple[int, int]
    path_distance: PathDistance
    kind: str
    x0: np.ndarray
    obstacles: np.ndarray

    @property
    def times(self) -> np.ndarray:
        """(T,) sample times [s] since the query."""
        return np.arange(self.values.shape[0]) * self.dt


def _polyline_samples(points: np.ndarray, arc: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``arc`` (K,) along the polyline ``points`` (P, 2), clamped."""
    seg = np.sqrt(np.sum(np.diff(points, axis=0) ** 2, axis=1))
    keep = np.concatenate([[True], seg > _STILL])
    points = points[keep]
    if points.shape[0] == 1:
        return np.repeat(points, arc.shape[0], axis=0)
    cum = np.concatenate([[0.0], np.cumsum(seg[keep[1:]])])
    a = np.minimum(arc, cum[-1])
    return np.column_stack([np.interp(a, cum, points[:, 0]), np.interp(a, cum, points[:, 1])])


def headings(w: np.ndarray, theta0: float) -> np.ndarray:
    """Heading of a waypoint signal: ``atan2`` of the segment leaving each sample.

    Args:
        w: (T, 2) waypoints.
        theta0: heading used before the first motion [rad].

    Returns:
        (T,) headings in (-pi, pi]; held where ``w`` does not move.
    """
    d = np.diff(w, axis=0)
    moving = np.sum(d * d, axis=1) > _STILL**2
    out = np.empty(w.shape[0])
    # math.atan2 (the C library), not np.arctan2: numpy's AVX512 kernel rounds some headings
    # differently, and the signal must be the same on every machine (maze reference digests)
    th = np.array([math.atan2(dy, dx) for dx, dy in d.tolist()], dtype=float)
    idx = np.where(moving, np.arange(d.shape[0]), -1)
    idx = np.maximum.accumulate(idx)  # last moving segment at or before each sample
    out[:-1] = np.where(idx >= 0, th[np.maximum(idx, 0)], theta0)
    out[-1] = out[-2] if w.shape[0] > 1 else theta0
    if w.shape[0] == 1:
        out[0] = theta0
    return out


class ExpertPlanner:
    """Single-integrator BFS planner producing expert signals for one environment (Section V).

    Args:
        env: the environment.
        speed: single-integrator speed [m/s], in (0, 0.2].
        horizon: signal length [s] (10 s in the paper); must be a whole number of ``dt``.
        dt: sampling period [s].
        clearance: frozen-obstacle cell clearance [m]
            (:func:`stl_cbf.maze.path_distance.frozen_obstacle_mask`).
        spec: the formula to evaluate (default :func:`stl_cbf.maze.spec.build_spec` of ``env``).
        inflation: r [m] (``TrialParameters.clearance_planner``; 0: the paper's planner): at a
            query with OA(x0) >= r the candidates are ranked, truncated and their detours sized
            with every obstacle inflated by r (OA - r in place of OA), so a signal ranked with
            margin m >= 0 keeps OA >= m + r; at OA(x0) < r no signal can (OA(s(0)) = OA(x0)) and
            the paper's ranking is used. P_⊙ and psi are unchanged: ``rho`` is the formula's own
            robustness of the chosen signal, ``margin`` the ranking value (``rho >= margin``).

    Example:
        >>> planner = ExpertPlanner(generate_environment(0))
        >>> q = planner.query(x0=np.array([x, y, theta]), obstacles=poses[:2, 1:].T, basing=False)
        >>> q.values, q.rho, q.feasible
    """

    def __init__(
        self,
        env: MazeEnvironment,
        *,
        speed: float = EXPERT_SPEED,
        horizon: float = EXPERT_HORIZON,
        dt: float = EXPERT_DT,
        clearance: float = OBSTACLE_CELL_CLEARANCE,
        spec=None,
        inflation: float = 0.0,
    ) -> None:
        if not isinstance(env, MazeEnvironment):
            raise ScenarioError(f"env={env!r}: expected a MazeEnvironment")
        if not (math.isfinite(speed) and 0.0 < speed <= 0.2 + 1e-12):
            raise ScenarioError(f"speed={speed!r} m/s: expected 0 < speed <= 0.2 (Section V)")
        if not (math.isfinite(dt) and dt > 0):
            raise ScenarioError(f"dt={dt!r} s: expected a finite period > 0")
        steps = round(horizon / dt)
        if not (math.isfinite(horizon) and horizon > 0) or abs(steps * dt - horizon) > 1e-9:
            raise ScenarioError(
                f"horizon={horizon!r} s is not a whole number of dt={dt} s samples: choose dt "
                "dividing the horizon (e.g. 0.05 s for 10 s)"
            )
        if not (math.isfinite(clearance) and clearance >= 0):
            raise ScenarioError(f"clearance={clearance!r} m: expected >= 0")
        if isinstance(inflation, bool) or not isinstance(inflation, (int, float)):
            raise ScenarioError(f"inflation={inflation!r} m: expected a number >= 0")
        if not (math.isfinite(inflation) and inflation >= 0):
            raise ScenarioError(f"inflation={inflation!r} m: expected a finite radius >= 0")
        self.env = env
        self.speed = float(speed)
        self.horizon = float(horizon)
        self.dt = float(dt)
        self.steps = int(steps)  # T = steps + 1 samples
        self.clearance = float(clearance)
        self.inflation = float(inflation)
        if spec is None:
            from stl_cbf.maze.spec import build_spec

            spec = build_spec(env, horizon=self.horizon)
        self.spec = spec
        self._arc = self.speed * self.dt * np.arange(self.steps + 1)  # (T,) [m]

    # -- candidates -------------------------------------------------------------------------
    def _oa(self, w: np.ndarray, obstacles: np.ndarray, inflation: float = 0.0) -> np.ndarray:
        """OA of Eq. (25), minus ``inflation`` (the obstacles grown by it) when that is > 0."""
        oa = obstacle_avoidance(w, self.env.static_centers, obstacles)
        return oa - inflation if inflation else oa

    def _plan(self, xy0: np.ndarray, pd: PathDistance, obstacles: np.ndarray, r: float = 0.0):
        """Best candidate for a feasible query: (w (T, 2) or None for hold, margin, kind),
        ranked with the obstacles inflated by ``r``.

        No signal can beat ``min(OA(x0), P_⊙(x0))`` (it starts at x0, and ``ΔP_⊙ <= P_⊙(x0)``),
        so the search stops as soon as a candidate reaches that bound.
        """
        steps = self.steps
        step = self.speed * self.dt  # [m] per sample
        centres = CELL_CENTERS[list(pd.path[1:])]
        own = CELL_CENTERS[pd.path[0]]
        if len(centres):
            variants = [("forward", np.vstack([xy0, centres]))]
            if np.hypot(*(own - xy0)) > 1e-6:
                variants.append(("forward-via-centre", np.vstack([xy0, own, centres])))
        else:  # x0 is in the goal cell: go to its centre
            variants = [("forward", np.vstack([xy0, own]))]
        p0 = pd.p0
        best_w, best_margin, kind = None, -math.inf, "hold"
        bound = math.inf
        runs = []
        for name, waypoints in variants:
            w = _polyline_samples(waypoints, self._arc)
            oa_run = np.minimum.accumulate(self._oa(w, obstacles, r))
            if not runs:  # every candidate starts at x0
                bound = min(float(oa_run[0]), p0)
                best_margin = min(0.0, float(oa_run[0]))  # hold
            runs.append((name, w, oa_run))
            score = np.minimum(pd.difference(w), oa_run)
            top = float(np.max(score))
            if top > best_margin:
                # the latest sample within 1e-9 of the best (more progress, same margin)
                k = int(np.flatnonzero(score >= top - 1e-9)[-1])
                w = w.copy()
                w[k + 1 :] = w[k]
                best_w, best_margin, kind = w, top, name
            if best_margin >= bound - 1e-12:
                return best_w, best_margin, kind
        # detour tips x0 + delta u towards the goal, delta = step, 2 step, ... <= min(0.2, p0)
        n_tip_max = min(math.ceil(0.2 / step - 1e-9), math.floor(p0 / step + 1e-9))
        if n_tip_max < 1 or min(bound, step * n_tip_max) <= best_margin:
            return best_w, best_margin, kind
        u = (pd.center - xy0) / p0
        delta = step * np.arange(1, n_tip_max + 1)
        tips = xy0 + delta[:, None] * u
        tip_score = np.minimum(delta, np.minimum.accumulate(self._oa(tips, obstacles, r)))
        i = int(np.argmax(tip_score))
        n_tip = i + 1
        j_max = (steps - n_tip) // 2
        if j_max < 1:
            return best_w, best_margin, kind
        j_min = min(j_max, max(1, round(QUERY_PERIOD / self.dt)))
        for name, w_out, run in runs:
            target = min(float(tip_score[i]), float(run[j_min]))
            if target <= best_margin:
                continue
            # go out as long as the running OA margin stays at the target (at least j_min samples)
            j = max(j_min, int(np.flatnonzero(run[: j_max + 1] >= target)[-1]))
            out = w_out[: j + 1]
            w = np.vstack([out, out[-2::-1], tips[:n_tip]])
            w = np.vstack([w, np.repeat(w[-1:], steps + 1 - w.shape[0], axis=0)])
            best_w, best_margin, kind = w, target, name.replace("forward", "detour")
        return best_w, best_margin, kind

    # -- public -------------------------------------------------------------------------------
    def query(
        self,
        x0: np.ndarray,
        obstacles: np.ndarray | None = None,
        basing: bool = False,
    ) -> ExpertQuery:
        """Plan an expert signal from the reference start ``x0`` (Section V).

        Args:
            x0: (3,) ego pose ``[x, y, theta]`` at the query (or (2,) position; heading 0) [m, rad].
            obstacles: (M, 2) moving-obstacle positions, frozen at the query time [m] (e.g.
                ``poses[:2, 1:].T``); None for none.
            basing: the basing signal B at the query (True: head for the home set H).

        Returns:
            The :class:`ExpertQuery` (``values`` (T, 3), ``rho``, ``feasible``, ...).
        """
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.size not in (2, 3) or not np.all(np.isfinite(x0)):
            raise ScenarioError(f"x0={x0!r}: expected a finite (3,) pose [x, y, theta] or (2,)")
        pose0 = np.array([x0[0], x0[1], x0[2] if x0.size == 3 else 0.0])
        xy0 = pose0[:2].copy()
        if obstacles is None:
            obstacles = np.zeros((0, 2))
        obstacles = np.asarray(obstacles, dtype=float)
        if obstacles.ndim != 2 or obstacles.shape[1] != 2 or not np.all(np.isfinite(obstacles)):
            raise ScenarioError(
                f"obstacles of shape {obstacles.shape}: expected finite (M, 2) positions "
                "(e.g. poses[:2, 1:].T)"
            )
        basing = bool(basing)
        env = self.env
        pd_g, pd_h = path_distances(
            xy0,
            (env.goal_cells, env.home_cells),
            obstacles=obstacles,
            blocked_static=env.static_blocked,
            clearance=self.clearance,
        )
        pd = pd_h if basing else pd_g
        best_w, kind = None, "hold"
        if pd.feasible:
            r = self.inflation
            if r and float(self._oa(xy0, obstacles)) < r:  # no signal from x0 keeps r clear
                r = 0.0
            best_w, best_margin, kind = self._plan(xy0, pd, obstacles, r)
        else:
            best_margin = min(0.0, float(self._oa(xy0, obstacles)))
        if best_w is None:
            best_w = np.repeat(xy0[None, :], self.steps + 1, axis=0)
        values = np.column_stack([best_w, headings(best_w, pose0[2])])
        from stl_cbf.maze.spec import expert_signal

        signal = expert_signal(values, self.dt, pd_g, pd_h, obstacles, basing)
        rho = float(self.spec.robustness(signal, 0))
        return ExpertQuery(
            values=values,
            dt=self.dt,
            rho=rho,
            margin=float(best_margin),
            spec=self.spec,
            signal=signal,
            feasible=pd.feasible,
            basing=basing,
            goal_set="H" if basing else "G",
            goal_cell=pd.goal_cell,
            path_distance=pd,
            kind=kind,
            x0=pose0,
            obstacles=obstacles.copy(),
        )


def frozen_obstacles(poses: np.ndarray) -> np.ndarray:
    """(N-1, 2) positions of robots 1..N-1 from (3, N) poses (robot 0 is the ego)."""
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[0] < 2:
        raise ScenarioError(f"poses of shape {poses.shape}: expected (3, N)")
    return poses[:2, 1:].T.copy()


__all__ = [
    "EXPERT_DT",
    "EXPERT_HORIZON",
    "EXPERT_SPEED",
    "QUERY_PERIOD",
    "ExpertPlanner",
    "ExpertQuery",
    "frozen_obstacles",
    "headings",
]
