"""Hardware-like mode of the shim (shim-only, opt-in): the testbed's imperfections, seeded.

Off by default: a Robotarium built while no :class:`HardwareLikeParams` is active behaves exactly
as before (the shim's ideal step, bit for bit). When active, every Robotarium built from then on
gets its own :class:`HardwareLike` model, which changes three things:

* ``get_poses()`` returns the true poses plus Gaussian measurement noise (σ ``position_noise``
  on x and y, σ ``heading_noise`` on θ, wrapped to (-π, π]); the true poses stay what
  ``_validate``/``debug()`` judge (collisions and boundaries are physical).
* ``step()`` validates and counts exactly as the shim does (pre-step true poses, the raw command;
  initialization steps not counted), thresholds each wheel to ±12.5 rad/s as the Robotarium does,
  then drives the robots through the actuator chain, per robot and per wheel::

      command dead zone   (|v| < dead_zone_v and |ω| < dead_zone_omega: motors off)
      → latency           (the wheel command acts latency_steps steps after set_velocities)
      → saturation        (|φ̇*| ≤ wheel_speed_limit)
      → wheel dead zone   (|φ̇*| < wheel_dead_zone: 0)
      → first-order lag   φ̇ ← φ̇ + (1 − exp(−Δt/τ)) (φ̇* − φ̇), τ = time_constant
      → wheel radii       v = (r_L φ̇_L + r_R φ̇_R)/2, ω = (r_R φ̇_R − r_L φ̇_L)/L,
                          r_{L,R} = r (1 + ε), ε ~ N(0, wheel_radius_error²) once per robot wheel

  and integrates the unicycle with forward Euler and the pre-step heading, as rps does. The
  encoders count the wheels' actual rotation.

Reproducible: each model owns a ``np.random.Generator``: ``default_rng(params.seed)`` when a seed
is given, else a child of the shim generator's seed sequence at construction
(``rps_shim.seed(n)`` ⇒ the same noise for the same n; the shim's own stream is not advanced, so the
initialization phase and sensors draw what they draw with the mode off). Draws: the wheel-radius
errors at construction (if ``wheel_radius_error > 0``), then one (3, N) normal array per
``get_poses()`` (if any noise is on).

Turn it on with ``python -m rps_shim run X --hardware-like [--hw key=value ...]``, with
``with rps_shim.hardware_like.active(params):`` (one block, this thread only: campaign workers), or
process-wide with :func:`enable` / ``RPS_SHIM_HARDWARE_LIKE=1`` (or a JSON object of overrides,
inherited by subprocesses). The parameter values and their sources: ``docs/hardware_like.md``.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import json
import math
import os
from collections import deque
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rps_shim._rng import get_rng

HARDWARE_LIKE_ENV = "RPS_SHIM_HARDWARE_LIKE"
MAX_LATENCY_STEPS = 30  # ~1 s: beyond the robots' own 0.5 s command timeout, not a latency
#: The Robotarium thresholds every wheel command here (rps 2.1.0 ``MAX_WHEEL_VELOCITY``) before
#: the actuator chain sees it, so a larger ``wheel_speed_limit`` would have no effect.
MAX_WHEEL_SPEED = 12.5
#: Upper bounds of the command dead zone under which rps's initialization is never zeroed
#: (docs/hardware_like.md "Dead-zone bounds"; the firmware's own are 1e-4 m/s and 0.01 rad/s): a
#: robot more than 0.2 rad off turns with |ω| = 2 |heading error| > 0.4 rad/s, and one more than
#: ε = 3 cm away drives with v = 0.8 d cos φ, where the heading error φ is < 1.5 dead_zone_omega
#: whenever |ω| = (2/3) φ is inside the dead zone, so v ≥ 0.024 cos 0.45 > 0.0216 m/s.
MAX_DEAD_ZONE_V = 0.02
MAX_DEAD_ZONE_OMEGA = 0.3
#: Steps after which rps's initialization under the hardware-like mode gives up (~200 s at
#: 0.033 s per step; the ideal path has no cap): noise, lag or a dead zone can keep a robot from
#: ever reaching 5 cm / 0.2 rad, which would otherwise loop forever.
MAX_INITIALIZATION_STEPS = 6000


@dataclasses.dataclass(frozen=True)
class HardwareLikeParams:
    """The imperfections of the hardware-like mode (defaults and sources: docs/hardware_like.md).

    Attributes:
        position_noise: σ of the pose measurement noise on x and y [m].
        heading_noise: σ of the pose measurement noise on θ [rad].
        latency_steps: whole 0.033 s steps between ``set_velocities`` and the motors.
        time_constant: τ of the first-order lag of each wheel speed [s] (0: none).
        wheel_speed_limit: saturation of each wheel speed [rad/s].
        wheel_dead_zone: wheel-speed commands below this are not executed [rad/s] (0: none).
        dead_zone_v: with ``dead_zone_omega``, the firmware's command dead zone: a command with
            |v| < dead_zone_v [m/s] and |ω| < dead_zone_omega [rad/s] turns the motors off.
        dead_zone_omega: see ``dead_zone_v`` [rad/s].
        wheel_radius_error: relative σ of each wheel's radius, drawn once per robot (0: exact).
        seed: seed of the model's generator; None: a child of the shim generator's seed sequence.
    """

    position_noise: float = 0.001
    heading_noise: float = 0.01
    latency_steps: int = 1
    time_constant: float = 0.1
    wheel_speed_limit: float = 12.5
    wheel_dead_zone: float = 0.0
    dead_zone_v: float = 1e-4
    dead_zone_omega: float = 0.01
    wheel_radius_error: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in (
            "position_noise",
            "heading_noise",
            "time_constant",
            "wheel_dead_zone",
            "dead_zone_v",
            "dead_zone_omega",
            "wheel_radius_error",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"HardwareLikeParams.{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"HardwareLikeParams.{name} = {value!r}: must be finite and >= 0 (0 turns it "
                    "off)"
                )
        limit = self.wheel_speed_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ValueError(
                f"HardwareLikeParams.wheel_speed_limit = {limit!r}: must be > 0 [rad/s] (the "
                "GRITSbot's is 12.5)"
            )
        if limit > MAX_WHEEL_SPEED:
            raise ValueError(
                f"HardwareLikeParams.wheel_speed_limit = {limit!r}: must be <= {MAX_WHEEL_SPEED} "
                f"rad/s (the Robotarium clips every wheel at ±{MAX_WHEEL_SPEED} first, so more has "
                "no effect)"
            )
        if self.wheel_dead_zone >= limit:
            raise ValueError(
                f"HardwareLikeParams.wheel_dead_zone = {self.wheel_dead_zone!r}: must be < "
                f"wheel_speed_limit = {limit!r} rad/s (else every wheel command is zeroed and "
                "the robots cannot move)"
            )
        for name, bound in (
            ("dead_zone_v", MAX_DEAD_ZONE_V),
            ("dead_zone_omega", MAX_DEAD_ZONE_OMEGA),
        ):
            if getattr(self, name) > bound:
                raise ValueError(
                    f"HardwareLikeParams.{name} = {getattr(self, name)!r}: must be <= {bound} "
                    "(larger zeroes the commands rps's initialization ends with, and it never "
                    "converges; docs/hardware_like.md)"
                )
        steps = self.latency_steps
        if isinstance(steps, bool) or not isinstance(steps, int):
            raise TypeError(
                f"HardwareLikeParams.latency_steps must be an int (whole steps), got {steps!r}"
            )
        if not 0 <= steps <= MAX_LATENCY_STEPS:
            raise ValueError(
                f"HardwareLikeParams.latency_steps = {steps}: must be in [0, "
                f"{MAX_LATENCY_STEPS}] steps of 0.033 s"
            )
        if self.wheel_radius_error >= 0.5:
            raise ValueError(
                f"HardwareLikeParams.wheel_radius_error = {self.wheel_radius_error}: a relative "
                "σ of 50 % or more is not a wheel; use e.g. 0.02"
            )
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0
        ):
            raise ValueError(f"HardwareLikeParams.seed must be a non-negative int or None, got "
                             f"{self.seed!r}")  # fmt: skip

    @classmethod
    def ideal(cls) -> HardwareLikeParams:
        """Every imperfection off: the model then reproduces the shim's ideal step."""
        return cls(
            position_noise=0.0,
            heading_noise=0.0,
            latency_steps=0,
            time_constant=0.0,
            wheel_speed_limit=12.5,
            wheel_dead_zone=0.0,
            dead_zone_v=0.0,
            dead_zone_omega=0.0,
            wheel_radius_error=0.0,
        )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> HardwareLikeParams:
        """The defaults with ``values`` overridden (e.g. a ``[hardware_like]`` config table).

        Raises:
            ValueError: for a key that is not a parameter (the message lists them).
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(
                f"unknown hardware-like parameter(s) {unknown}; known: {', '.join(names)}"
            )
        return cls(**dict(values))

    def as_dict(self) -> dict[str, Any]:
        """All parameters as a JSON-ready dict."""
        return dataclasses.asdict(self)


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"latency_steps=2"`` → ``("latency_steps", 2)`` (value read as JSON: numbers, null)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ValueError(f"--hw {text!r}: expected KEY=VALUE, e.g. --hw latency_steps=2")
    if raw.strip().lower() in ("inf", "+inf", "-inf", "infinity", "+infinity", "-infinity", "nan"):
        # a number, just not a JSON one: the parameter's own check then names the bound
        return key, float(raw)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        raise ValueError(f"--hw {text!r}: the value {raw!r} is not a number (or null)") from None
    return key, value


# ----------------------------------------------------------------------------------------------
# activation: a context variable (per thread / task) over a process default over the environment
# ----------------------------------------------------------------------------------------------

_UNSET = object()
_ACTIVE: contextvars.ContextVar[Any] = contextvars.ContextVar("rps_shim_hardware_like")
_process_default: HardwareLikeParams | None = None


def enable(params: HardwareLikeParams | None = None) -> HardwareLikeParams:
    """Turn the mode on process-wide (``params`` or the defaults); returns what is in force."""
    global _process_default
    if params is not None and not isinstance(params, HardwareLikeParams):
        raise TypeError(f"enable: expected HardwareLikeParams or None, got {params!r}")
    _process_default = params or HardwareLikeParams()
    return _process_default


def disable() -> None:
    """Turn the process-wide mode off (a surrounding :func:`active` block still applies)."""
    global _process_default
    _process_default = None


@contextlib.contextmanager
def active(params: HardwareLikeParams | None) -> Iterator[HardwareLikeParams | None]:
    """Robotariums built inside the block (in this thread or task) use ``params``; None: off
    inside the block, whatever the process default."""
    if params is not None and not isinstance(params, HardwareLikeParams):
        raise TypeError(f"active: expected HardwareLikeParams or None, got {params!r}")
    token = _ACTIVE.set(params)
    try:
        yield params
    finally:
        _ACTIVE.reset(token)


def _from_environment() -> HardwareLikeParams | None:
    raw = os.environ.get(HARDWARE_LIKE_ENV, "").strip()
    if raw.lower() in ("", "0", "false", "no", "off"):
        return None
    if raw.lower() in ("1", "true", "yes", "on"):
        return HardwareLikeParams()
    try:
        values = json.loads(raw)
    except json.JSONDecodeError:
        values = None
    if not isinstance(values, dict):
        raise ValueError(
            f"{HARDWARE_LIKE_ENV}={raw!r}: use 1 (defaults) or a JSON object of parameters, "
            'e.g. {"latency_steps": 2}'
        )
    return HardwareLikeParams.from_mapping(values)


def current() -> HardwareLikeParams | None:
    """The parameters in force for a Robotarium built now (None: the ideal shim)."""
    value = _ACTIVE.get(_UNSET)
    if value is not _UNSET:
        return value
    if _process_default is not None:
        return _process_default
    return _from_environment()


def attach(robotarium: Any) -> HardwareLike | None:
    """The model for a Robotarium being built (None when the mode is off). Called once by the
    shim's ``Robotarium.__init__`` before the initialization phase (the testbed's robots drive
    onto their initial conditions with the same imperfections)."""
    params = current()
    if params is None:
        return None
    return HardwareLike(
        params,
        number_of_robots=robotarium.number_of_robots,
        wheel_radius=robotarium.WHEEL_RADIUS,
        base_length=robotarium.BASE_LENGTH,
        time_step=robotarium.TIME_STEP,
        rng=_generator(params),
    )


def _generator(params: HardwareLikeParams) -> np.random.Generator:
    if params.seed is not None:
        return np.random.default_rng(params.seed)
    bit_generator = get_rng().bit_generator
    seed_seq = bit_generator.seed_seq  # numpy >= 1.25 (the server has 2.2.6)
    return np.random.default_rng(seed_seq.spawn(1)[0])


# ----------------------------------------------------------------------------------------------
# the model
# ----------------------------------------------------------------------------------------------


class HardwareLike:
    """One Robotarium's imperfections (module docstring); state: the pending wheel commands,
    the actual wheel speeds (2, N) [rad/s] and the wheel radii (2, N) [m]."""

    def __init__(
        self,
        params: HardwareLikeParams,
        *,
        number_of_robots: int,
        wheel_radius: float,
        base_length: float,
        time_step: float,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.rng = rng
        n = number_of_robots
        self._r0 = float(wheel_radius)  # nominal: what the firmware converts with
        self._base = float(base_length)
        self._dt = float(time_step)
        self._pending: deque[NDArray[np.floating]] = deque(
            np.zeros((2, n)) for _ in range(params.latency_steps)
        )
        self.wheels = np.zeros((2, n))  # actual wheel speeds [rad/s] (left; right)
        self.radii = np.full((2, n), float(wheel_radius))
        if params.wheel_radius_error > 0:
            self.radii *= 1.0 + params.wheel_radius_error * rng.standard_normal((2, n))
        tau = params.time_constant
        self._blend = 1.0 if tau == 0 else -math.expm1(-self._dt / tau)  # 1 − exp(−Δt/τ)

    def measure(self, poses: NDArray[np.floating]) -> NDArray[np.floating]:
        """A measured copy of the true (3, N) poses: Gaussian noise, heading wrapped."""
        out = np.array(poses, dtype=float)
        p = self.params
        if p.position_noise == 0 and p.heading_noise == 0:
            return out
        noise = self.rng.standard_normal(out.shape)
        out[0] += p.position_noise * noise[0]
        out[1] += p.position_noise * noise[1]
        if p.heading_noise:
            out[2] += p.heading_noise * noise[2]
            out[2] = np.arctan2(np.sin(out[2]), np.cos(out[2]))
        return out

    def actuate(self, wheel_command: NDArray[np.floating]) -> NDArray[np.floating]:
        """One step of the actuator chain: thresholded wheel command (2, N) [rad/s] in, the
        actual wheel speeds (2, N) out (module docstring: dead zone → latency → saturation →
        wheel dead zone → lag)."""
        p = self.params
        command = np.array(wheel_command, dtype=float)
        if p.dead_zone_v or p.dead_zone_omega:
            v = 0.5 * self._r0 * (command[0] + command[1])
            w = self._r0 * (command[1] - command[0]) / self._base
            command[:, (np.abs(v) < p.dead_zone_v) & (np.abs(w) < p.dead_zone_omega)] = 0.0
        if self._pending:
            self._pending.append(command)
            command = self._pending.popleft()
        np.clip(command, -p.wheel_speed_limit, p.wheel_speed_limit, out=command)
        if p.wheel_dead_zone:
            command[np.abs(command) < p.wheel_dead_zone] = 0.0
        if self._blend == 1.0:
            self.wheels = command
        else:
            self.wheels = self.wheels + self._blend * (command - self.wheels)
        return self.wheels.copy()

    def body_velocities(self, wheels: NDArray[np.floating]) -> NDArray[np.floating]:
        """(v, ω) (2, N) of actual wheel speeds (2, N) with this robot's wheel radii."""
        left = self.radii[0] * wheels[0]
        right = self.radii[1] * wheels[1]
        return np.array((0.5 * (left + right), (right - left) / self._base))

    def advance(self, r: Any) -> NDArray[np.floating]:
        """The shim's ``step()`` core with the imperfections: validate and count (true pre-step
        poses, raw command; not while initializing), threshold, actuate, integrate. Returns the
        actual wheel speeds (2, N) [rad/s] for the encoders."""
        poses = r._poses
        theta = poses[2]
        c = np.cos(theta)
        s = np.sin(theta)
        raw = r._uni_to_diff(r._velocities)  # (2, N) [rad/s], the command as sent
        if not r.initializing:
            r._count_errors(c, s, raw)
        r._iteration += 1
        limit = r.MAX_WHEEL_VELOCITY
        wheels = self.actuate(np.clip(raw, -limit, limit))
        v = self.body_velocities(wheels)
        r._velocities = v
        r._velocities_old = v.copy()
        travel = self._dt * v[0]
        poses[0] += travel * c
        poses[1] += travel * s
        theta += self._dt * v[1]
        np.arctan2(np.sin(theta), np.cos(theta), out=theta)
        return wheels


# ----------------------------------------------------------------------------------------------
# command line (python -m rps_shim run ... --hardware-like --hw key=value)
# ----------------------------------------------------------------------------------------------


def add_arguments(parser: Any) -> None:
    """``--hardware-like`` and ``--hw KEY=VALUE`` on an argparse parser."""
    parser.add_argument(
        "--hardware-like",
        action="store_true",
        help="pose noise, latency, actuator lag, wheel saturation and dead zone "
        "(docs/hardware_like.md); off by default",
    )
    names = ", ".join(f.name for f in dataclasses.fields(HardwareLikeParams))
    parser.add_argument(
        "--hw",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override one hardware-like parameter (implies --hardware-like): {names}",
    )


def params_from_arguments(args: Any) -> HardwareLikeParams | None:
    """The parameters the parsed ``--hardware-like``/``--hw`` ask for (None: mode off).

    Raises:
        ValueError: for a malformed or unknown ``--hw`` or a bad value (message names it).
    """
    if not (args.hardware_like or args.hw):
        return None
    return HardwareLikeParams.from_mapping(dict(parse_assignment(a) for a in args.hw))
