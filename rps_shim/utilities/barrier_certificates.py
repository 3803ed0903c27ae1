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


class _SingleIntegratorQP:
    """Builds and solves the SI certificate QP; constant rows are cached per robot count."""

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
        pi, pj = np.triu_indices(n, 1)
        rows = np.arange(P) * (2 * n)
        flat = np.concatenate((rows + 2 * pi, rows + 2 * pi + 1, rows + 2 * pj, rows + 2 * pj + 1))
        entry = (A, b, pi, pj, flat, P)
        self._cache[n] = entry
        return entry

    def solve(self, dxi: np.ndarray, x: np.ndarray, boundary) -> np.ndarray | None:
        """dxi (2, n) nominal, x (≥2, n) positions → (2, n) safe velocities or None."""
        n = dxi.shape[1]
        A, b, pi, pj, flat, P = self._template(n)
        px = x[0]
        py = x[1]
        dx = px[pi] - px[pj]
        dy = py[pi] - py[pj]
        A.reshape(-1)[flat] = np.concatenate((-2 * dx, -2 * dy, 2 * dx, 2 * dy))
        h = dx * dx + dy * dy - self.r**2
        b[:P] = self.gain * (h**3)
        if self.with_boundary:
            half = self.r / 2
            walls = b[P : P + 4 * n].reshape(n, 4)
            walls[:, 0] = boundary[3] - half - py
            walls[:, 1] = py - boundary[2] - half
            walls[:, 2] = boundary[1] - half - px
            walls[:, 3] = px - boundary[0] - half
            walls **= 3
            walls *= 0.4 * self.gain
        v = solve_least_distance_qp(A, b, dxi.T.reshape(-1))
        if v is None:
            return None
        return v.reshape(n, 2).T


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
        vnew = solver.solve(dxi, x, None)
        if vnew is None:
            warnings.warn(
                "create_si_barrier_certificate: QP failed. Commanding zero velocities.",
                stacklevel=2,
            )
            return np.zeros((2, N))
        return vnew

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
        vnew = solver.solve(dxi, x, bp)
        if vnew is None:
            warnings.warn(
                "create_si_barrier_certificate_with_boundary: QP failed. "
                "Commanding zero velocities.",
                stacklevel=2,
            )
            return np.zeros((2, N))
        return vnew

    return barrier_certificate


def _check_uni_inputs(dxu, x):
    require(x.shape[0] == 3, f"states must be 3xN. Got {x.shape[0]}x{x.shape[1]}.")
    _check_pair(dxu, 2, "dxu", x, 3, "states")


def _uni_filter(solver, dxu, x, d, boundary, obstacles):
    """Map to the projection points, solve the SI QP (with obstacle points), map back."""
    N = dxu.shape[1]
    c = np.cos(x[2])
    s = np.sin(x[2])
    lateral = d * dxu[1]
    M = 0 if obstacles is None or obstacles.size == 0 else obstacles.shape[1]
    xi = np.empty((2, N + M))
    dxi = np.zeros((2, N + M))
    xi[0, :N] = x[0] + d * c
    xi[1, :N] = x[1] + d * s
    dxi[0, :N] = c * dxu[0] - s * lateral
    dxi[1, :N] = s * dxu[0] + c * lateral
    if M:
        xi[:, N:] = obstacles[:2]
    safe = solver.solve(dxi, xi, boundary)
    if safe is None:
        return None
    out = np.empty((2, N))
    out[0] = c * safe[0, :N] + s * safe[1, :N]
    out[1] = (c * safe[1, :N] - s * safe[0, :N]) / d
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
    require(
        isinstance(projection_distance, (int, float)) and projection_distance > 0,
        "projection_distance must be a positive number.",
    )
    d = projection_distance
    solver = _SingleIntegratorQP(
        safety_radius + 2 * projection_distance,
        barrier_gain,
        velocity_magnitude_limit,
        with_boundary=False,
    )

    def barrier_unicycle(dxu, x):
        N = dxu.shape[1]
        if N < 2:
            return dxu
        _check_uni_inputs(dxu, x)
        out = _uni_filter(solver, dxu, x, d, None, None)
        if out is None:
            warnings.warn(
                "create_uni_barrier_certificate: Safety QP failed. Commanding zero velocities.",
                stacklevel=2,
            )
            return np.zeros((2, N))
        return out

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
    require(
        isinstance(projection_distance, (int, float)) and projection_distance > 0,
        "projection_distance must be a positive number.",
    )
    d = projection_distance
    bp = boundary_points if boundary_points is not None else np.array([-1.6, 1.6, -1.0, 1.0])
    solver = _SingleIntegratorQP(
        safety_radius + 2 * projection_distance,
        barrier_gain,
        velocity_magnitude_limit,
        with_boundary=True,
    )

    def barrier_unicycle(dxu, x, obstacles=None):
        N = dxu.shape[1]
        if N < 2:
            return dxu
        _check_uni_inputs(dxu, x)
        out = _uni_filter(solver, dxu, x, d, bp, obstacles)
        if out is None:
            warnings.warn(
                "create_uni_barrier_certificate_with_boundary: Safety QP failed. "
                "Commanding zero velocities.",
                stacklevel=2,
            )
            return np.zeros((2, N))
        return out

    return barrier_unicycle
