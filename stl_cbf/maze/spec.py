"""The maze specification psi of Eq. (23), built from the stl_cbf formula tree.

    psi     = (B | psi_G) & (~B | psi_H)                                    Eq. (23)
    psi_⊙   = F[10,10](ΔP_⊙ >= 0) & G[0,10](OA >= 0)

* ``ΔP_⊙ >= 0`` at sample k reads ``P_⊙(Π x0) - ||Π s_k - c_⊙||`` (Eq. (26));
  under ``F[10,10]`` it is read at t + 10 s. ``P_⊙(Π x0)`` and the goal centre ``c_⊙`` come from the
  BFS at the query (:mod:`stl_cbf.maze.path_distance`) and travel in the signal's exogenous data.
* ``OA >= 0`` is Eq. (25) with the moving obstacles frozen at the evaluation
  (query) time: the exogenous ``obstacles`` array holds the same frozen positions at every sample.
* ``B`` reads the exogenous basing signal: robustness ``+BASING_ROBUSTNESS`` if true, else
  ``-BASING_ROBUSTNESS``. That bound exceeds any ``|Φ|`` on W (``|ΔP| <= 3.8 m``, ``|OA| < 4 m``),
  so the formula's robustness equals the case split of Eq. (28):
  ``rho_psi(s, t) = Φ(s, t, H)`` if ``B(t)`` else ``Φ(s, t, G)``.

Lipschitz bookkeeping (Section V): ``ΔP_⊙`` and ``OA`` are 1-Lipschitz in ``Π x`` for the Euclidean
norm, i.e. for ``||.||_Q`` with Q = diag(1, 1, 0); ``B`` does not depend on x (constant 0). So
``psi.lipschitz_bound(Q_MAZE)`` is constant 1 with window [0, 10] s.

Exogenous layout of a maze signal (T samples, M frozen obstacles), built by :func:`expert_signal`
or :func:`maze_signal`:

========== ============ =====================================================
name        shape        meaning
========== ============ =====================================================
``B``       (T,) bool    basing signal (held at its query value)
``p0_G``    (T,)         ``P_G(Π x0)`` [m]
``goal_G``  (T, 2)       centre ``c_G`` of the goal P_G uses [m]
``p0_H``    (T,)         ``P_H(Π x0)`` [m]
``goal_H``  (T, 2)       centre ``c_H`` of the home cell P_H uses [m]
``obstacles`` (T, M, 2)  moving obstacles frozen at the query time [m]
========== ============ =====================================================
"""

from __future__ import annotations

import numpy as np

from stl_cbf.errors import ScenarioError
from stl_cbf.formulas import Always, And, Eventually, Not, Or
from stl_cbf.maze.environment import MazeEnvironment
from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance
from stl_cbf.maze.path_distance import OBSTACLE_CELL_CLEARANCE, PathDistance, path_distances
from stl_cbf.maze.robot import Q_MAZE
from stl_cbf.predicates import Predicate
from stl_cbf.signal import Signal

SPEC_HORIZON = 10.0  # [s] the 10 s of psi_⊙
BASING_ROBUSTNESS = 1.0e3  # |rho_B|: larger than any |Φ| on W, so psi is the case split


def _basing_fn(x, k, exo):
    return np.where(np.asarray(exo["B"]), BASING_ROBUSTNESS, -BASING_ROBUSTNESS)


class _ProgressFn:
    """``ΔP_⊙`` at every row: ``P_⊙(Π x0) - ||Π x - c_⊙||`` (a class, so the spec pickles)."""

    def __init__(self, label: str) -> None:
        self.p0_key, self.goal_key = f"p0_{label}", f"goal_{label}"

    def __call__(self, x, k, exo):
        d = np.asarray(x)[:, :2] - np.asarray(exo[self.goal_key])
        return np.asarray(exo[self.p0_key]) - np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


class _OAFn:
    """OA (Eq. (25)) at every row, obstacles from the exogenous data.

    psi reads OA in both branches (psi_G and psi_H) of one evaluation, on the same read-only
    arrays: a one-entry cache keyed on the array objects (kept alive here, so ``is`` is safe)
    halves the cost of a query's robustness.
    """

    def __init__(self, static_centers: np.ndarray) -> None:
        self.static_centers = np.array(static_centers, dtype=float)
        self._last: tuple = (None, None, None)

    def __getstate__(self) -> dict:
        return {"static_centers": self.static_centers}

    def __setstate__(self, state: dict) -> None:
        self.static_centers = state["static_centers"]
        self._last = (None, None, None)

    def __call__(self, x, k, exo):
        obstacles = exo["obstacles"]
        last_x, last_obstacles, last_out = self._last
        if last_x is x and last_obstacles is obstacles:
            return last_out
        out = obstacle_avoidance(np.asarray(x), self.static_centers, np.asarray(obstacles))
        frozen = isinstance(x, np.ndarray) and isinstance(obstacles, np.ndarray)
        if frozen and not x.flags.writeable and not obstacles.flags.writeable:
            out.setflags(write=False)  # shared by both branches: nobody may change it
            self._last = (x, obstacles, out)
        return out


def basing_predicate() -> Predicate:
    """The atomic proposition B on the exogenous basing signal (Lipschitz constant 0)."""
    return Predicate(_basing_fn, lipschitz=0.0, name="B", Q=Q_MAZE)


def progress_predicate(label: str) -> Predicate:
    """``ΔP_⊙ >= 0`` for ⊙ = ``label`` ("G" or "H"), Eq. (26); 1-Lipschitz."""
    if label not in ("G", "H"):
        raise ScenarioError(f"goal set label {label!r}: expected 'G' or 'H'")
    return Predicate(_ProgressFn(label), lipschitz=1.0, name=f"dP_{label} >= 0", Q=Q_MAZE)


def oa_predicate(env: MazeEnvironment) -> Predicate:
    """``OA >= 0`` (Eq. (25)) for the static cells of ``env``; 1-Lipschitz."""
    return Predicate(_OAFn(env.static_centers), lipschitz=1.0, name="OA >= 0", Q=Q_MAZE)


def _goal_spec(progress: Predicate, oa: Predicate, horizon: float):
    return And(Eventually(progress, horizon, horizon), Always(oa, 0.0, horizon))


def build_goal_spec(env: MazeEnvironment, label: str, horizon: float = SPEC_HORIZON):
    """``psi_⊙ = F[h,h](ΔP_⊙ >= 0) & G[0,h](OA >= 0)`` (Section V), h = ``horizon`` seconds."""
    return _goal_spec(progress_predicate(label), oa_predicate(env), horizon)


def build_spec(env: MazeEnvironment, horizon: float = SPEC_HORIZON):
    """``psi = (B | psi_G) & (~B | psi_H)`` of Eq. (23) for ``env``.

    The formula depends only on the static cells; everything query-dependent (x0, goals, frozen
    obstacles, B) is read from the signal's exogenous data, so one formula serves every query.
    """
    if not isinstance(env, MazeEnvironment):
        raise ScenarioError(f"env={env!r}: expected a MazeEnvironment")
    b = basing_predicate()
    oa = oa_predicate(env)
    return And(
        Or(b, _goal_spec(progress_predicate("G"), oa, horizon)),
        Or(Not(b), _goal_spec(progress_predicate("H"), oa, horizon)),
    )


def expert_signal(
    values: np.ndarray,
    dt: float,
    pd_g: PathDistance,
    pd_h: PathDistance,
    obstacles: np.ndarray | None,
    basing: bool,
) -> Signal:
    """The :class:`~stl_cbf.signal.Signal` of a maze signal with its exogenous data.

    Args:
        values: (T, 3) signal ``s`` (``[x, y, theta]`` rows) sampled every ``dt`` [s].
        dt: sampling period [s].
        pd_g: P_G for the query's reference start (from ``path_distances``).
        pd_h: P_H for the same start.
        obstacles: (M, 2) moving obstacles frozen at the query time, or None.
        basing: B at the query.

    Returns:
        The signal (exogenous layout in the module docstring).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != 3:
        raise ScenarioError(f"values of shape {values.shape}: expected (T, 3) [x, y, theta]")
    t = values.shape[0]
    obs = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, dtype=float)
    obs = obs.reshape(-1, 2)
    exo = {
        "B": np.full(t, bool(basing)),
        "p0_G": np.full(t, pd_g.p0),
        "goal_G": np.broadcast_to(pd_g.center, (t, 2)),
        "p0_H": np.full(t, pd_h.p0),
        "goal_H": np.broadcast_to(pd_h.center, (t, 2)),
        "obstacles": np.broadcast_to(obs, (t, *obs.shape)),
    }
    return Signal(values, dt, exogenous=exo)


def maze_signal(
    env: MazeEnvironment,
    values: np.ndarray,
    dt: float,
    x0: np.ndarray,
    obstacles: np.ndarray | None = None,
    basing: bool = False,
    clearance: float = OBSTACLE_CELL_CLEARANCE,
) -> Signal:
    """:func:`expert_signal` for any (T, 3) signal, computing P_G and P_H from ``x0`` first.

    Args:
        env: the environment.
        values: (T, 3) signal.
        dt: sampling period [s].
        x0: (2,) or (3,) reference start of P_⊙.
        obstacles: (M, 2) frozen moving obstacles, or None.
        basing: B at the evaluation time.
        clearance: frozen-obstacle cell clearance of the BFS [m].
    """
    pd_g, pd_h = path_distances(
        x0,
        (env.goal_cells, env.home_cells),
        obstacles=obstacles,
        blocked_static=env.static_blocked,
        clearance=clearance,
    )
    return expert_signal(values, dt, pd_g, pd_h, obstacles, basing)
