"""From the hardware-like parameters to the maze trial's compensations (docs/hardware_like.md).

The robust margin and the latency predictor are switches of the maze trial
(``TrialParameters.robust_margin``, ``latency_predictor``; ``stl_cbf.maze.robust_margin``,
``stl_cbf.maze.latency``); they take *bounds* on the measurement error and the actuation model.
This module turns the shim's hardware-like parameters (Gaussian σ, latency, lag) into them:

* :func:`disturbance_bound`: ν̄, φ̄ (the bounds that hold with probability ``coverage`` per step),
  the one-hold disturbance w̄ and γ, as derived in the docs;
* :func:`compensation_overrides`: the ``[trial]`` overrides of the variants (:data:`VARIANTS`)
  for one hardware-like level;
* :func:`min_query_radius`: the thinnest tube for which the robust step is feasible at a query.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from rps_shim.hardware_like import HardwareLikeParams
from stl_cbf.maze.robust_margin import h_error, hold_margin, robust_sampled_data_step

TIME_STEP = 0.033  # [s] the Robotarium's step
V_MAX = 0.2  # [m/s] U's speed bound (Section V)
COVERAGE = 0.997  # per-step probability with which the Gaussian bounds hold
#: The compensation variants of the sweep: name -> (robust margin, latency predictor).
VARIANTS: dict[str, tuple[bool, bool]] = {
    "plain": (False, False),
    "margin": (True, False),
    "predictor": (False, True),
    "both": (True, True),
    "reach": (False, True),  # the predictor with the reachable hold (REACHABLE_HOLD)
    "clear": (False, True),  # reach with clearance_tubes (CLEARANCE_TUBES)
    "clearplan": (False, True),  # clear with clearance_planner
    "slow": (False, True),  # clear with slow_creep (SLOW_CREEP)
    "slowplan": (False, True),  # slow with clearance_planner
    "turn": (False, True),  # slow with turning_hold (TURNING_HOLD)
    "turnplan": (False, True),  # turn with clearance_planner
}
#: The variants that switch on ``reachable_hold`` (docs/hardware_like.md, "Reachable hold tubes").
REACHABLE_HOLD = frozenset({"reach", "clear", "clearplan", "slow", "slowplan", "turn", "turnplan"})
#: The variants that switch on ``clearance_tubes`` (docs/hardware_like.md, "Tubes thicker than
#: the noise"), with ``clearance_radius`` = ``hold_radius``.
CLEARANCE_TUBES = frozenset({"clear", "clearplan", "slow", "slowplan", "turn", "turnplan"})
#: The variants that switch on ``slow_creep`` (docs/hardware_like.md, "The slow creep").
SLOW_CREEP = frozenset({"slow", "slowplan", "turn", "turnplan"})
#: The variants that switch on ``turning_hold`` (docs/hardware_like.md, Eq. (T1)).
TURNING_HOLD = frozenset({"turn", "turnplan"})
HOLD_RADIUS_FLOOR = 0.01  # [m] the reachable hold's rho without noise (chosen, docs)

__all__ = [
    "COVERAGE",
    "VARIANTS",
    "DisturbanceBound",
    "compensation_overrides",
    "disturbance_bound",
    "min_query_radius",
    "noise_bounds",
    "robust_sampled_data_step",
]


@dataclasses.dataclass(frozen=True)
class DisturbanceBound:
    """Bounds that hold with probability ``coverage`` per step (Gaussian noise is unbounded).

    Attributes:
        position: ν̄, bound on the norm of the 2-D position measurement error [m].
        heading: φ̄, bound on the heading measurement error [rad].
        per_hold: w̄, bound on the unmodelled displacement over one hold [m].
        gamma: γ = 2 L ρ ε + L² ε², how far the filtered state's h may lie below the true one.
    """

    position: float
    heading: float
    per_hold: float
    gamma: float


def noise_bounds(params: HardwareLikeParams, coverage: float = COVERAGE) -> tuple[float, float]:
    """(ν̄, φ̄): ν̄ = σ √(−2 ln(1 − coverage)) (the radius of a 2-D Gaussian with σ per axis that
    holds with probability ``coverage``), φ̄ = σ_θ z with z the two-sided normal quantile.

    Raises:
        ValueError: for a coverage outside (0, 1).
    """
    from statistics import NormalDist

    if not 0.0 < coverage < 1.0:
        raise ValueError(f"coverage = {coverage!r}: must be in (0, 1), e.g. 0.997")
    nu = params.position_noise * math.sqrt(-2.0 * math.log(1.0 - coverage))
    phi = params.heading_noise * NormalDist().inv_cdf(0.5 + coverage / 2.0)
    return nu, phi


def disturbance_bound(
    params: HardwareLikeParams,
    *,
    rho: float,
    coverage: float = COVERAGE,
    v_max: float = V_MAX,
    dt: float = TIME_STEP,
    lipschitz: float = 1.0,
    compensated: bool = True,
    reference_speed: float = V_MAX,
) -> DisturbanceBound:
    """w̄ and γ of docs/hardware_like.md for the hardware-like parameters.

    ``compensated``: the latency predictor runs the pending commands and the lag model (w̄ =
    ν̄ + (d + 1) Δt v_max φ̄); otherwise w̄ adds the latency term d Δt (v_max + reference_speed)
    and the lag term Δt e^(−Δt/τ) 2 v_max (``stl_cbf.maze.robust_margin.hold_margin``).

    Raises:
        ValueError: for a coverage outside (0, 1) or a negative radius.
    """
    if not (math.isfinite(rho) and rho >= 0):
        raise ValueError(f"rho = {rho!r}: must be a finite radius >= 0 [m]")
    nu, phi = noise_bounds(params, coverage)
    w, eps = hold_margin(
        nu,
        phi,
        dt=dt,
        v_max=v_max,
        latency_steps=params.latency_steps,
        time_constant=params.time_constant,
        predicted=compensated,
        reference_speed=reference_speed,
    )
    return DisturbanceBound(
        position=nu, heading=phi, per_hold=w, gamma=h_error(rho, eps, lipschitz)
    )


def compensation_overrides(
    params: HardwareLikeParams | None, variant: str, coverage: float = COVERAGE
) -> dict[str, Any]:
    """The ``[trial]`` overrides of one compensation variant (:data:`VARIANTS`) for the level
    ``params``: the actuation model is the level's latency and lag (known exactly), the bounds
    those of :func:`noise_bounds`. ``plain`` and the ideal shim (None): no overrides.

    Raises:
        ValueError: for an unknown variant.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant {variant!r}: must be one of {', '.join(VARIANTS)}")
    margin, predictor = VARIANTS[variant]
    if params is None or not (margin or predictor):
        return {}
    out: dict[str, Any] = {
        "actuation_latency": params.latency_steps,
        "actuation_time_constant": float(params.time_constant),
    }
    if predictor:
        out["latency_predictor"] = True
    if margin:
        nu, phi = noise_bounds(params, coverage)
        out.update(robust_margin=True, pose_error_bound=nu, heading_error_bound=phi)
    if variant in REACHABLE_HOLD:
        out.update(reachable_hold=True, hold_radius=hold_radius(params, coverage))
    if variant in CLEARANCE_TUBES:
        out.update(clearance_tubes=True, clearance_radius=out["hold_radius"])
    if variant in ("clearplan", "slowplan", "turnplan"):
        out["clearance_planner"] = True
    if variant in SLOW_CREEP:
        out["slow_creep"] = True
    if variant in TURNING_HOLD:
        out["turning_hold"] = True
    return out


def hold_radius(params: HardwareLikeParams, coverage: float = COVERAGE,
                v_max: float = V_MAX, dt: float = TIME_STEP) -> float:  # fmt: skip
    """The rho the reachable hold creeps for, Eq. (H6): ``HOLD_RADIUS_FLOOR`` + 2 ν̄ + D φ̄
    (the measured h >= 0 needs rho > ||x_meas - s|| <= ν̄ (this measurement) + ν̄ (the one the
    reference started from) + D φ̄ (its heading error over the reference's length D: the
    coast-down of v_max and the longest creep); the floor leaves room for the model's own
    mismatch (dead zone, rounding) without noise."""
    from stl_cbf.maze.latency import lag_blend
    from stl_cbf.maze.reachable_hold import MAX_CREEP, coast_distance

    nu, phi = noise_bounds(params, coverage)
    length = coast_distance(v_max, lag_blend(dt, params.time_constant), dt) + MAX_CREEP
    length += params.latency_steps * dt * v_max
    return HOLD_RADIUS_FLOOR + 2.0 * nu + length * phi


def min_query_radius(margin: float, alpha: float = 2.0, dt: float = TIME_STEP,
                     lipschitz: float = 1.0, cross: float = 0.0) -> float:  # fmt: skip
    """Smallest ρ for which the robust step is feasible at a query step (e = 0, h = ρ²):
    R = ρ √(αΔt) must cover L (w̄ + b), b = ``cross`` the reference's step across the heading."""
    return (margin + cross) / (lipschitz * math.sqrt(alpha * dt))
