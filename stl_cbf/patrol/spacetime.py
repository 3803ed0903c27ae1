"""Prioritized space-time planning: each robot's path timed against the robots planned before it.

A demonstration is a path (``GridPlanner``: straight segments around the inflated discs) and a
time profile along it. The **nominal profile** (:func:`nominal_profile`) drives the path at
``plan_speed`` and turns in place at ``turn_rate`` before every segment, every segment and turn
rounded up to whole samples of dt = 0.033 s, so that the path's waypoints are samples. A time
profile sigma(k) (the nominal sample shown at sample k) advances by one nominal sample or waits,
sample by sample: the demonstration is nominal[sigma(k)], never faster than ``plan_speed`` nor
turning faster than ``turn_rate`` (what the unicycle's tube tracker follows), and it may wait
anywhere on its path -- at its start, before a crossing, at a region.

**Reservation** (:func:`time_profile`): the robots planned before it are (T, 2) positions per
sample (their demonstrations); a state (sigma, k) is free when nominal[sigma] keeps
``separation`` from every one of them at sample k (robots not planned yet are not reserved: a
robot whose start another one's demonstration passes leaves before it comes, or fails and is
re-ordered).
The windows are masks on the states: leg end m (A_i's centre) with window [a, b] needs
sigma(k) <= m for k <= ceil(a / dt) and sigma(k) >= m for k >= floor(b / dt), so the profile
rests at m at some sample in [a, b]; the last leg's end (B_i's centre) is reached by its window's
end and held, free, to the end of the trial. A forward sweep over k (one numpy row per sample)
gives every reachable state; the earliest reachable arrival that stays free is traced back,
waiting as late as the reachable set allows: the robot drives as early as it can (it leaves its
start, where robots planned later wait, at once) and waits just before a conflict.

**Priorities** (:func:`plan_prioritized`): robots are planned in decreasing order of their
nominal travel time (least slack first; ties by index). For each robot up to five paths are
tried: around the starts of the robots not planned yet (so that it does not run over them), the
shortest, around every other robot's start and B centre (where robots rest), and around the
swept path of the one, then the two, planned robots that block its shortest path most (a robot
met head-on in a corridor cannot be waited for). A robot with none gets priority 0 and
planning restarts (at most N restarts). Every accepted demonstration has rho(s, 0) >= ``min_rho``.

Re-planning (:func:`replan_spacetime`) times a path from the robot's pose now against the other
robots' remaining demonstrations, with the executed samples as the past.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from stl_cbf import Formula, Signal
from stl_cbf.patrol.instance import Disc, PatrolInstance
from stl_cbf.patrol.parameters import TIME_STEP, PatrolParameters
from stl_cbf.patrol.planner import Demonstration, GridPlanner, PlanningError, gap


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def nominal_profile(
    legs: Sequence[Sequence[np.ndarray]],
    heading0: float,
    params: PatrolParameters,
    dt: float = TIME_STEP,
) -> tuple[np.ndarray, list[int]]:
    """The nominal samples along ``legs`` and the sample index of each leg's end.

    Args:
        legs: Waypoint lists, (2,) each; each leg starts where the previous one ended.
        heading0: Heading at sample 0 [rad].
        params: plan_speed, turn_rate.
        dt: Sample period [s].

    Returns:
        (S, 3) samples (x, y, heading; while turning in place the heading is already the next
        segment's) and the S-based index of each leg's last waypoint.
    """
    p = np.asarray(legs[0][0], float)
    heading = float(heading0)
    rows = [(p[0], p[1], heading)]
    marks = []
    for waypoints in legs:
        for q in waypoints[1:]:
            q = np.asarray(q, float)
            d = q - p
            length = float(np.hypot(*d))
            if length < 1e-9:
                continue
            new = math.atan2(d[1], d[0])
            n_turn = math.ceil(abs(_wrap(new - heading)) / params.turn_rate / dt - 1e-9)
            rows.extend([(p[0], p[1], new)] * n_turn)
            n_move = max(1, math.ceil(length / params.plan_speed / dt - 1e-9))
            s = np.arange(1, n_move + 1) / n_move
            rows.extend(zip(p[0] + s * d[0], p[1] + s * d[1], [new] * n_move, strict=True))
            p, heading = q, new
        marks.append(len(rows) - 1)
    return np.array(rows, dtype=float), marks


def time_profile(
    nominal: np.ndarray,
    marks: Sequence[tuple[int, float, float]],
    others: Sequence[np.ndarray],
    separation: float,
    k0: int = 0,
    n_samples: int | None = None,
    dt: float = TIME_STEP,
) -> np.ndarray | None:
    """The profile sigma(k), k = k0 .. n_samples - 1, that keeps ``separation``, or None.

    Args:
        nominal: (S, 3) nominal samples (:func:`nominal_profile`).
        marks: ``(m, a, b)`` per region: rest at nominal sample m at some time in [a, b] [s]
            (absolute times); the last sample S - 1 is held from its arrival to the end.
        others: (n_samples - k0, 2) positions of each other robot at samples k0 .., or (2,)
            for a robot held there throughout.
        separation: Smallest distance to every other robot at every sample [m].
        k0: The first sample (re-planning: now).
        n_samples: Samples of the whole trial.
        dt: Sample period [s].

    Returns:
        (n_samples - k0,) int indices into ``nominal``, or None if no profile exists.
    """
    S = nominal.shape[0]
    T = n_samples - k0
    P = nominal[:, :2]
    ok = np.ones((T, S), dtype=bool)
    pp = np.einsum("ij,ij->i", P, P)
    lo, hi = P.min(axis=0) - separation, P.max(axis=0) + separation
    sep2 = separation * separation
    for other in others:
        o = np.asarray(other, float)
        if o.ndim == 1:
            ok &= (np.sum((P - o) ** 2, axis=1) >= sep2)[None, :]
            continue
        near = np.all((o >= lo) & (o <= hi), axis=1)  # samples where it can come close at all
        if not near.any():
            continue
        rows = np.flatnonzero(near)
        on = o[rows]
        d2 = pp[None, :] + np.einsum("ij,ij->i", on, on)[:, None] - 2.0 * on @ P.T
        ok[rows] &= d2 >= sep2 - 1e-12
    k = k0 + np.arange(T)
    sigma_idx = np.arange(S)
    for m, a, b in marks:
        ka = math.ceil(a / dt - 1e-9)
        kb = math.floor(b / dt + 1e-9)
        if kb < k0 or ka > kb:
            return None
        ok[np.ix_(k <= ka, sigma_idx > m)] = False
        ok[np.ix_(k >= kb, sigma_idx < m)] = False
    reach = np.zeros((T, S), dtype=bool)
    reach[0, 0] = True  # the robot is where it is (a re-plan may start inside a conflict)
    for tau in range(1, T):
        prev = reach[tau - 1]
        row = prev.copy()
        row[1:] |= prev[:-1]
        row &= ok[tau]
        reach[tau] = row
        if not row.any():
            return None
    # earliest arrival at the end from which the end stays free to the last sample
    free_end = ok[:, S - 1]
    stays = np.flip(np.logical_and.accumulate(np.flip(free_end)))
    arrivals = np.flatnonzero(reach[:, S - 1] & stays)
    if arrivals.size == 0:
        return None
    tau = int(arrivals[0])
    sigma = np.full(T, S - 1, dtype=int)
    s = S - 1
    for t in range(tau, 0, -1):  # back from the arrival: wait as late as reachable
        sigma[t] = s
        if s > 0 and not reach[t - 1, s]:
            s -= 1
    sigma[0] = s
    if s != 0:  # cannot happen: reach[0] holds sample 0 only
        return None
    return sigma


def _spec_demo(
    spec: Formula, values: np.ndarray, min_rho: float, delays: tuple[float, float], gap_: float
) -> Demonstration | None:
    rho = float(spec.robustness(Signal(values, dt=TIME_STEP), 0))
    if rho < min_rho:
        return None
    return Demonstration(values, TIME_STEP, rho, delays, gap_)


def _waits(sigma: np.ndarray, marks: Sequence[int]) -> tuple[float, float]:
    """(waiting before A's centre, waiting after it) [s] beyond the nominal profile."""
    first = marks[0]
    k_at = int(np.argmax(sigma >= first))
    before = (k_at - first) * TIME_STEP
    end = int(np.argmax(sigma >= sigma[-1]))
    after = (end - k_at - (sigma[-1] - first)) * TIME_STEP
    return (round(before, 3), round(after, 3))


def plan_one(
    i: int,
    instance: PatrolInstance,
    params: PatrolParameters,
    spec: Formula,
    pose: np.ndarray,
    others: Sequence[np.ndarray],
    path_obstacles: Sequence[Disc],
    k0: int = 0,
    prefix: np.ndarray | None = None,
    visit_a: bool = True,
    min_rho: float = 0.02,
) -> Demonstration | None:
    """Robot i's demonstration from ``pose`` at sample k0, timed against ``others``, or None.

    Args:
        i: Robot index.
        instance: The instance.
        params: Planner parameters.
        spec: Robot i's parsed spec.
        pose: (3,) its pose at sample k0.
        others: See :func:`time_profile`.
        path_obstacles: Discs its path avoids (inflated by ``clearance``).
        k0: First planned sample.
        prefix: (>= k0, 3) executed samples before k0 (re-planning), or None.
        visit_a: Whether the path goes to A_i's centre before B_i's.
        min_rho: Smallest acceptable rho(s, 0) [m].
    """
    task = instance.robots[i]
    n_samples = instance.horizon_samples + 1
    planner = GridPlanner(instance, params, path_obstacles)
    here = np.asarray(pose[:2], float)
    try:
        if visit_a:
            legs = [
                planner.path(here, task.region_a.center),
                planner.path(task.region_a.center, task.region_b.center),
            ]
        else:
            legs = [planner.path(here, task.region_b.center)]
    except PlanningError:
        return None
    nominal, ends = nominal_profile(legs, float(pose[2]), params)
    windows = [task.window_a, task.window_b] if visit_a else [task.window_b]
    marks = [(m, w[0], w[1]) for m, w in zip(ends, windows, strict=True)]
    sigma = time_profile(nominal, marks, others, params.separation, k0, n_samples)
    if sigma is None:
        return None
    future = nominal[sigma]
    values = future if prefix is None else np.vstack([prefix[:k0], future])
    moving = [o for o in others if np.ndim(o) == 2]
    return _spec_demo(spec, values, min_rho, _waits(sigma, ends), gap(future, moving))


def nominal_duration(i: int, instance: PatrolInstance, params: PatrolParameters) -> float:
    """Straight-line travel time start -> A_i -> B_i at ``plan_speed`` [s] (the priority key)."""
    task = instance.robots[i]
    s = np.asarray(task.start[:2], float)
    a, b = task.region_a.center, task.region_b.center
    return float(np.hypot(*(a - s)) + np.hypot(*(b - a))) / params.plan_speed


def _rest_disc(point: np.ndarray, params: PatrolParameters) -> Disc:
    """A resting robot as a disc that the planner's clearance inflates to ``separation``."""
    return Disc(float(point[0]), float(point[1]), max(1e-3, params.separation - params.clearance))


def plan_prioritized(
    instance: PatrolInstance,
    params: PatrolParameters,
    specs: Sequence[Formula],
    poses: np.ndarray,
    min_rho: float = 0.02,
) -> tuple[list[Demonstration | None], list[int]]:
    """One demonstration per robot by prioritized planning (module docstring).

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
    starts = [poses[:2, j].astype(float) for j in range(N)]
    rests = [_rest_disc(starts[j], params) for j in range(N)]
    rests_b = [_rest_disc(instance.robots[j].region_b.center, params) for j in range(N)]
    demos: list[Demonstration | None] = [None] * N
    for _restart in range(N + 1):
        demos = [None] * N
        failed = None
        for rank, i in enumerate(order):
            planned = set(order[:rank])
            others = [demos[j].values[:, :2] for j in order[:rank]]
            around_unplanned = [rests[j] for j in range(N) if j != i and j not in planned]
            around_all = around_unplanned + [rests[j] for j in planned]
            around_all += [rests_b[j] for j in range(N) if j != i]
            for obstacles in _path_obstacles(
                i, instance, params, poses, others, around_unplanned, around_all
            ):
                demo = plan_one(
                    i, instance, params, specs[i], poses[:, i], others, obstacles,
                    min_rho=min_rho,
                )  # fmt: skip
                if demo is not None:
                    demos[i] = demo
                    break
            if demos[i] is None:
                failed = i
                break
        if failed is None:
            return demos, order
        if order[0] == failed:  # it fails even first: no ordering helps it
            return demos, order
        order = [failed] + [j for j in order if j != failed]
    return demos, order


def _path_obstacles(
    i: int,
    instance: PatrolInstance,
    params: PatrolParameters,
    poses: np.ndarray,
    others: Sequence[np.ndarray],
    around_unplanned: Sequence[Disc],
    around_all: Sequence[Disc],
):
    """The obstacle sets robot i's path is planned around, in the order tried (lazily).

    Around the starts of the robots not planned yet, none, around every start and B centre;
    then around the swept path of the planned robot that blocks its shortest path most (a
    robot met head-on in a corridor cannot be waited for), then of the two that block most.
    """
    yield around_unplanned
    yield ()
    yield around_all
    if not others:
        return
    task = instance.robots[i]
    try:
        planner = GridPlanner(instance, params)
        here = poses[:2, i].astype(float)
        legs = [
            planner.path(here, task.region_a.center),
            planner.path(task.region_a.center, task.region_b.center),
        ]
    except PlanningError:
        return
    nominal, _ = nominal_profile(legs, float(poses[2, i]), params)
    P = nominal[:: max(1, len(nominal) // 200), :2]
    counts = []
    for other in others:
        o = other[::5]
        d2 = np.sum((P[None, :, :] - o[:, None, :]) ** 2, axis=2)
        counts.append(int(np.count_nonzero(d2 < params.separation**2)))
    ranked = [j for j in np.argsort(counts)[::-1] if counts[j] > 0][:2]
    swept: list[Disc] = []
    for j in ranked:
        swept += _swept_discs(others[j], params)
        yield list(around_unplanned) + swept


def _swept_discs(positions: np.ndarray, params: PatrolParameters, spacing: float = 0.1):
    """Discs along a demonstration's positions, ``spacing`` m apart, inflated to separation."""
    out = [positions[0]]
    for q in positions[1:]:
        if np.hypot(*(q - out[-1])) >= spacing:
            out.append(q)
    out.append(positions[-1])
    return [_rest_disc(q, params) for q in out]


def replan_spacetime(
    i: int,
    instance: PatrolInstance,
    params: PatrolParameters,
    spec: Formula,
    pose: np.ndarray,
    others: Sequence[np.ndarray],
    k_now: int,
    prefix: np.ndarray,
    path_obstacles: Sequence[Disc],
    min_rho: float = 1e-3,
) -> Demonstration | None:
    """Robot i's new demonstration from ``pose`` at sample k_now (module docstring), or None.

    Tries the path through A_i's centre and the path straight to B_i (A_i may be visited
    already: the executed prefix counts), keeps the one with the larger rho.
    """
    best = None
    for visit_a in (True, False):
        demo = plan_one(
            i, instance, params, spec, pose, others, path_obstacles,
            k0=k_now, prefix=prefix, visit_a=visit_a, min_rho=min_rho,
        )  # fmt: skip
        if demo is not None and (best is None or demo.rho > best.rho):
            best = demo
    return best
