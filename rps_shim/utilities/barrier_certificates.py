"""Mirror of ``rps.utilities.barrier_certificates`` (rps 2.1.0): collision-avoidance filters.

Same factories, keyword names, defaults and returned closures as rps, and the same QP:

    min_v ‖v − v̂‖²  s.t.  A v ≤ b,   v = [ẋ_0, ẏ_0, ẋ_1, ẏ_1, …] (robot-major), v̂ = the command,

with these rows (r = safety radius, γ = barrier gain, μ = magnitude limit, c8 = cos(π/8)):

* one row per pair i < j (in that order): −2 (p_i − p_j)ᵀ v_i + 2 (p_i − p_j)ᵀ v_j ≤ γ h³,
  h = ‖p_i − p_j‖² − r²;
* ``*_with_boundary`` only, 4 rows per robot for the walls [x_min, x_max, y_min, y_max]:
  ẏ ≤ 0.4 γ (y_max − r/2 − y)³, −ẏ ≤ 0.4 γ (y − y_min − r/2)³,
  ẋ ≤ 0.4 γ (x_max − r/2 − x)³, −ẋ ≤ 0.4 γ (x − x_min − r/2)³;
* 8 rows per robot, an octagon around the origin: d_kᵀ v_i ≤ c8 μ for the directions
  d_k = (cos kπ/4, sin kπ/4), k = 0…7 — except that without boundary rows the first row
  (ẋ ≤ μ) uses μ itself, as rps does.

The unicycle certificates map commands and poses to the point ``projection_distance`` ahead of
each robot (SI radius ``safety_radius + 2 · projection_distance``), filter there and map back;
``create_uni_barrier_certificate_with_boundary``'s ``obstacles`` (2, M) points join the QP as
extra robots with zero nominal velocity. With fewer than 2 robots every certificate returns its
input unchanged (the same object), as rps does. On an infeasible or unsolvable QP a certificate
warns with rps's message and returns zeros (2, N).

The shim solves the QP to 1e-9 (rps: cvxopt at 1e-2) with ``rps_shim._qp``. Importing this
module sets cvxopt's global solver options to rps's values (show_progress False, reltol and
feastol 1e-2, maxiters 50), exactly the side effect importing rps's module has on the Robotarium;
code that uses cvxopt itself should pass its own ``options=``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from rps_shim import _libm
from rps_shim._errors import require
from rps_shim._qp import solve_least_distance_qp
from rps_shim.utilities.transformations import (  # noqa: F401  (rps's `import *` surface)
    _check_pair,
    create_si_to_uni_mapping,
    create_uni_to_si_mapping,
)

try:  # rps imports these names and sets these global options at import time
    from cvxopt import matrix, sparse
    from cvxopt.solvers import options, qp

    options["show_progress"] = False
    options["reltol"] = 1e-2
    options["feastol"] = 1e-2
    options["maxiters"] = 50
except ImportError:  # pragma: no cover - cvxopt is a requirement of the shim
    matrix = sparse = qp = options = None

_COS_PI_8 = np.cos(np.pi / 8)
_INV_SQRT2 = 1 / np.sqrt(2)
_OCTAGON = np.array(
    [
        [1, 0],
        [_INV_SQRT2, _INV_SQRT2],
        [0, 1],
        [-_INV_SQRT2, _INV_SQRT2],
        [-1, 0],
        [-_INV_SQRT2, -_INV_SQRT2],
        [0, -1],
        [_INV_SQRT2, -_INV_SQRT2],
    ]
)
_WALLS = np.array([[0, 1], [0, -1], [1, 0], [-1, 0]])  # +Y, -Y, +X, -X rows, as rps orders them
_OCTAGON_ROWS = [tuple(row) for row in _OCTAGON.tolist()]
SMALL = 8  # up to this many agents the nominal is first checked on Python floats


class _SingleIntegratorQP:
    """Builds and solves the SI certificate QP; constant rows and buffers are cached per size."""

    def __init__(self, safety_radius, barrier_gain, magnitude_limit, with_boundary):
        self.r = safety_radius
        self.gain = barrier_gain
        self.limit = magnitude_limit
        self.with_boundary = with_boundary
        self._cache: dict[int, tuple] = {}

    def _template(self, n: int):
        entry = self._cache.get(n)
        if entry is not None:
            return entry
        P = math.comb(n, 2)
        W = 4 * n if self.with_boundary else 0
        m = P + W + 8 * n
        A = np.zeros((m, 2 * n))
        b = np.empty(m)
        for k in range(n):
            if W:
                A[P + 4 * k : P + 4 * k + 4, 2 * k : 2 * k + 2] = _WALLS
            rows = slice(P + W + 8 * k, P + W + 8 * k + 8)
            A[rows, 2 * k : 2 * k + 2] = _OCTAGON
            b[rows] = self.limit * _COS_PI_8
            if not W:
                b[P + 8 * k] = self.limit
        # Pair rows: A[p, 2i:2i+2] = -2 (x_i - x_j), A[p, 2j:2j+2] = +2 (x_i - x_j), written as
        # incidence (P, n) times the pair differences into the strided x and y columns.
        pi, pj = np.triu_indices(n, 1)
        incidence = np.zeros((P, n))
        incidence[np.arange(P), pi] = 1.0
        incidence[np.arange(P), pj] = -1.0
        minus_two_incidence = -2.0 * incidence
        entry = (A, b, incidence, minus_two_incidence, P)
        self._cache[n] = entry
        return entry

    def nominal_is_feasible(self, vx, vy, px, py, boundary) -> bool:
        """A v̂ ≤ b, row block by row block, on Python floats (lists of n); exact up to rounding.

        Used for few agents, where it costs less than assembling A; a True answer means v̂ is
        the minimiser. Non-finite input answers False (the QP path then reports the failure).
        """
        n = len(px)
        if not math.isfinite(sum(vx) + sum(vy) + sum(px) + sum(py)):
            return False
        # pair rows first: they are the ones that bind when robots meet
        r_sq = self.r**2
        gain = self.gain
        for i in range(n - 1):
            xi, yi, ui, wi = px[i], py[i], vx[i], vy[i]
            for j in range(i + 1, n):
                dx = xi - px[j]
                dy = yi - py[j]
                h = dx * dx + dy * dy - r_sq
                if -2.0 * (dx * (ui - vx[j]) + dy * (wi - vy[j])) > gain * h**3:
                    return False
        if self.with_boundary:
            g = 0.4 * self.gain
            half = self.r / 2
            x_min, x_max, y_min, y_max = (float(value) for value in boundary)
            top, bottom = y_max - half, y_min + half
            right, left = x_max - half, x_min + half
            for k in range(n):
                if (
                    vy[k] > g * (top - py[k]) ** 3
                    or -vy[k] > g * (py[k] - bottom) ** 3
                    or vx[k] > g * (right - px[k]) ** 3
                    or -vx[k] > g * (px[k] - left) ** 3
                ):
                    return False
        cap = self.limit * _COS_PI_8
        first_cap = cap if self.with_boundary else self.limit
        cap_sq = cap * cap
        for k in range(n):
            a, c = vx[k], vy[k]
            if a * a + c * c > cap_sq:  # inside the inscribed circle no octagon row can bind
                if a > first_cap:
                    return False
                for ox, oy in _OCTAGON_ROWS[1:]:
                    if ox * a + oy * c > cap:
                        return False
        return True

    def solve(self, vhat: np.ndarray, px: np.ndarray, py: np.ndarray, boundary):
        """vhat (2n,) robot-major nominal, px/py (n,) positions → (2n,) safe velocities or None."""
        n = px.shape[0]
        A, b, incidence, minus_two_incidence, P = self._template(n)
        if P:
            d = incidence @ np.column_stack((px, py))  # (P, 2) pair differences p_i - p_j
            dx = d[:, 0]
            dy = d[:, 1]
            np.multiply(minus_two_incidence, dx[:, None], out=A[:P, 0::2])
            np.multiply(minus_two_incidence, dy[:, None], out=A[:P, 1::2])
            h = dx * dx
            h += dy * dy
            h -= self.r**2
            h = _libm.cube(h)  # C pow: the same last bit on every CPU (_libm)
            np.multiply(h, self.gain, out=b[:P])
        if self.with_boundary:
            half = self.r / 2
            walls = b[P : P + 4 * n].reshape(n, 4)
            np.subtract(boundary[3] - half, py, out=walls[:, 0])
            np.subtract(py, boundary[2] + half, out=walls[:, 1])
            np.subtract(boundary[1] - half, px, out=walls[:, 2])
            np.subtract(px, boundary[0] + half, out=walls[:, 3])
            walls[:] = _libm.cube(walls)
            walls *= 0.4 * self.gain
        return solve_least_distance_qp(A, b, vhat)

    def solve_columns(self, dxi: np.ndarray, x: np.ndarray, boundary):
        """dxi (2, n) nominal, x (≥2, n) positions → (2, n) safe velocities or None."""
        n = dxi.shape[1]
        if n <= SMALL and self.nominal_is_feasible(
            dxi[0].tolist(), dxi[1].tolist(), x[0].tolist(), x[1].tolist(), boundary
        ):
            return np.array(dxi, dtype=float)
        v = self.solve(dxi.T.reshape(-1), x[0], x[1], boundary)
        return None if v is None else v.reshape(n, 2).T


def _solve_qp(N: int, vhat: np.ndarray, A: np.ndarray, b: np.ndarray):
    """rps's private QP helper (the distance-sensor example imports it): min ‖v − v̂‖² s.t.
    A v ≤ b, with v̂ (2, N) flattened column by column (robot i's (vx, vy) at 2i, 2i + 1).

    Solved as rps solves it, by cvxopt with the module's global options (reltol = feastol =
    1e-2, 50 iterations), and accepted only when cvxopt reports "optimal": a script that calls
    it gets rps's answer, not the exact optimum the certificates return. This matters: in a
    symmetric deadlock (an obstacle dead ahead) cvxopt's inexact answer has a small sideways
    part that lets the robot slip past, where the exact one is exactly zero sideways.

    Args:
        N: Number of robots (columns of ``vhat``).
        vhat: (2, N) (or (2N,)) nominal velocities [m/s].
        A: (m, 2N) constraint rows, in the flattened order.
        b: (m,) bounds.

    Returns:
        (2, N) minimiser, or None when cvxopt fails or does not report "optimal" (as rps).
    """
    flat = np.asarray(vhat, dtype=float).reshape(-1, order="F")
    A = np.asarray(A, dtype=float).reshape(-1, flat.size)
    b = np.asarray(b, dtype=float).reshape(-1)
    if qp is None:  # pragma: no cover - cvxopt is a requirement of the shim
        v = solve_least_distance_qp(A, b, flat)
        return None if v is None else v.reshape((2, N), order="F")
    try:
        solution = qp(
            sparse(matrix(2.0 * np.eye(flat.size))), matrix(-2.0 * flat), matrix(A), matrix(b)
        )
    except (ArithmeticError, ValueError, TypeError):
        return None
    if solution["status"] != "optimal":
        return None
    return np.array(solution["x"]).reshape((2, N), order="F")


def _zeros_on_failure(result, n: int, message: str):
    """``result``, or rps's answer to a failed QP: warn with ``message``, command zeros (2, n)."""
    if result is None:
        warnings.warn(message, stacklevel=3)  # point at the caller of the certificate
        return np.zeros((2, n))
    return result


def create_si_barrier_certificate(safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2):
    """Single-integrator certificate against inter-robot collisions (no walls).

    Returns:
        ``barrier_certificate(dxi (2, N), x (≥2, N)) -> (2, N)`` [m/s].
    """
    solver = _SingleIntegratorQP(safety_radius, barrier_gain, magnitude_limit, with_boundary=False)

    def barrier_certificate(dxi, x):
        N = dxi.shape[1]
        if N < 2:
            return dxi
        return _zeros_on_failure(
            solver.solve_columns(dxi, x, None),
            N,
            "create_si_barrier_certificate: QP failed. Commanding zero velocities.",
        )

    return barrier_certificate


def create_si_barrier_certificate_with_boundary(
    safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2, boundary_points=None
):
    """Single-integrator certificate against collisions and the walls ``boundary_points``
    ``[x_min, x_max, y_min, y_max]`` [m] (default ``[-1.7, 1.7, -1.1, 1.1]``, as rps).

    Returns:
        ``barrier_certificate(dxi (2, N), x (≥2, N)) -> (2, N)`` [m/s].
    """
    solver = _SingleIntegratorQP(safety_radius, barrier_gain, magnitude_limit, with_boundary=True)

    def barrier_certificate(dxi, x):
        N = dxi.shape[1]
        if N < 2:
            return dxi
        bp = boundary_points if boundary_points is not None else np.array([-1.7, 1.7, -1.1, 1.1])
        return _zeros_on_failure(
            solver.solve_columns(dxi, x, bp),
            N,
            "create_si_barrier_certificate_with_boundary: QP failed. Commanding zero velocities.",
        )

    return barrier_certificate


def _check_uni_inputs(dxu, x):
    require(x.shape[0] == 3, f"states must be 3xN. Got {x.shape[0]}x{x.shape[1]}.")
    _check_pair(dxu, 2, "dxu", x, 3, "states")


def _uni_solver(safety_radius, barrier_gain, projection_distance, limit, with_boundary):
    """The SI QP at the projection points: radius ``safety_radius + 2 projection_distance``
    (rps's mapping checks ``projection_distance`` with this message when the factory runs)."""
    require(
        isinstance(projection_distance, (int, float)) and projection_distance > 0,
        "projection_distance must be a positive number.",
    )
    return _SingleIntegratorQP(
        safety_radius + 2 * projection_distance, barrier_gain, limit, with_boundary
    )


def _uni_filter(solver, dxu, x, d, boundary, obstacles):
    """Map to the projection points, solve the SI QP (with obstacle points), map back."""
    N = dxu.shape[1]
    M = 0 if obstacles is None or obstacles.size == 0 else obstacles.shape[1]
    if N + M <= SMALL:
        xs, ys, ts = x[:3].tolist()
        vs, ws = dxu.tolist()
        cs = [math.cos(t) for t in ts]
        ss = [math.sin(t) for t in ts]
        px = [xs[k] + d * cs[k] for k in range(N)]
        py = [ys[k] + d * ss[k] for k in range(N)]
        vx = [cs[k] * vs[k] - ss[k] * (d * ws[k]) for k in range(N)]
        vy = [ss[k] * vs[k] + cs[k] * (d * ws[k]) for k in range(N)]
        if M:
            px += obstacles[0].tolist()
            py += obstacles[1].tolist()
            vx += [0.0] * M
            vy += [0.0] * M
        if solver.nominal_is_feasible(vx, vy, px, py, boundary):
            return np.array(dxu, dtype=float)  # = the map back of the unchanged nominal
    c = _libm.cos(x[2])  # as the list path above, on every CPU (_libm)
    s = _libm.sin(x[2])
    if M:
        px = np.concatenate((x[0] + d * c, obstacles[0]))
        py = np.concatenate((x[1] + d * s, obstacles[1]))
    else:
        px = d * c
        px += x[0]
        py = d * s
        py += x[1]
    vhat = np.zeros(2 * (N + M))  # robot-major [ẋ_0, ẏ_0, ẋ_1, …]; obstacles at rest
    lateral = d * dxu[1]
    vhat[0 : 2 * N : 2] = c * dxu[0] - s * lateral
    vhat[1 : 2 * N : 2] = s * dxu[0] + c * lateral
    safe = solver.solve(vhat, px, py, boundary)
    if safe is None:
        return None
    sx = safe[0 : 2 * N : 2]
    sy = safe[1 : 2 * N : 2]
    out = np.empty((2, N))
    out[0] = c * sx + s * sy
    out[1] = (c * sy - s * sx) / d
    return out


def create_uni_barrier_certificate(
    barrier_gain=100.0, safety_radius=0.15, projection_distance=0.05, velocity_magnitude_limit=0.2
):
    """Unicycle certificate against inter-robot collisions (no walls).

    Note rps's argument order: ``barrier_gain`` comes first here, ``safety_radius`` first in the
    other three factories. Always pass keywords.

    Returns:
        ``barrier_unicycle(dxu (2, N), x (3, N)) -> (2, N)`` ``[v; ω]``.
    """
    d = projection_distance
    solver = _uni_solver(
        safety_radius, barrier_gain, d, velocity_magnitude_limit, with_boundary=False
    )

    def barrier_unicycle(dxu, x):
        N = dxu.shape[1]
        if N < 2:
            return dxu
        _check_uni_inputs(dxu, x)
        return _zeros_on_failure(
            _uni_filter(solver, dxu, x, d, None, None),
            N,
            "create_uni_barrier_certificate: Safety QP failed. Commanding zero velocities.",
        )

    return barrier_unicycle


def create_uni_barrier_certificate_with_boundary(
    safety_radius=0.12,
    barrier_gain=150.0,
    projection_distance=0.03,
    velocity_magnitude_limit=0.2,
    boundary_points=None,
):
    """Unicycle certificate against collisions, obstacle points and the walls
    ``boundary_points`` ``[x_min, x_max, y_min, y_max]`` [m] (default the arena
    ``[-1.6, 1.6, -1.0, 1.0]``).

    Returns:
        ``barrier_unicycle(dxu (2, N), x (3, N), obstacles=None) -> (2, N)`` ``[v; ω]``;
        ``obstacles``: (2, M) points treated as extra (free) robots with zero nominal velocity.
    """
    d = projection_distance
    bp = boundary_points if boundary_points is not None else np.array([-1.6, 1.6, -1.0, 1.0])
    solver = _uni_solver(
        safety_radius, barrier_gain, d, velocity_magnitude_limit, with_boundary=True
    )

    def barrier_unicycle(dxu, x, obstacles=None):
        N = dxu.shape[1]
        if N < 2:
            return dxu
        _check_uni_inputs(dxu, x)
        return _zeros_on_failure(
            _uni_filter(solver, dxu, x, d, bp, obstacles),
            N,
            "create_uni_barrier_certificate_with_boundary: Safety QP failed. "
            "Commanding zero velocities.",
        )

    return barrier_unicycle
