"""Construct a Robotarium and read what rps has no public accessor for (both scenarios use it).

stl_cbf never imports rps or rps_shim: every function here takes the Robotarium class (the
caller's ``rps.robotarium.Robotarium``) or the Robotarium object ``r`` as its first argument.

- :func:`make_robotarium`: the constructor, by keyword (rps 2.x's is keyword-only,
  ``Robotarium(**kwargs)``), with ``number_of_robots`` a Python int taken from the initial
  poses (rps rejects ``np.int64``); keywords a classic rps constructor does not name
  (``skip_initialization``) are left out for it.
- :func:`robotarium_error_counts`, :func:`robotarium_iterations`: rps 2.1.0's collision,
  boundary and actuator counts and its iteration counter. ``debug()`` only prints them, so these
  read the private ``_errors`` and ``_iteration`` (the one place that does), and give -1 where
  a Robotarium lacks them.
- :func:`robotarium_axes`: the figure's axes, projected onto the testbed floor (rps 2.x's
  private ``_axes_handle``, classic rps's ``axes``), or None when headless.
- :func:`robotarium_report`: the end-of-script report, ``debug()`` (rps 2.x) or
  ``call_at_scripts_end()`` (classic rps).

Public API (docs/scenarios.md).
"""

from __future__ import annotations

import inspect
import math
import numbers
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError

__all__ = [
    "ERROR_COUNT_KEYS",
    "MAX_CHARGERS",
    "MAX_ROBOTS",
    "make_robotarium",
    "robotarium_axes",
    "robotarium_error_counts",
    "robotarium_iterations",
    "robotarium_report",
]

#: rps's limit on number_of_robots (``ARobotarium`` asserts 0 <= N <= 50).
MAX_ROBOTS = 50
#: rps 2.x's charger poses (11 x positions, 2 rows): its constructor samples N of them, so N <= 22.
MAX_CHARGERS = 22

#: The counts of :func:`robotarium_error_counts`, and the keys rps 2.x (then classic rps) keeps
#: each under in ``r._errors``.
ERROR_COUNT_KEYS = {
    "collisions": ("robots_too_close", "collision"),
    "boundary": ("robots_outside_boundaries", "boundary"),
    "actuator": ("exceeded_actuator_limits", "actuator"),
}


def make_robotarium(
    robotarium_class: Any,
    initial_conditions: Any,
    *,
    show_figure: bool = False,
    sim_in_real_time: bool = False,
    skip_initialization: bool = False,
) -> Any:
    """``robotarium_class(number_of_robots=N, initial_conditions=..., ...)``, by keyword.

    Args:
        robotarium_class: the Robotarium class, e.g. ``rps.robotarium.Robotarium`` (not the
            module).
        initial_conditions: (3, N) initial poses [p_x; p_y; theta], N >= 1 robots; rps 2.x
            drives the robots there in its initialization phase.
        show_figure: draw the arena figure (on the testbed: projected onto the floor).
        sim_in_real_time: pace the simulation at the wall clock.
        skip_initialization: skip rps 2.x's initialization phase (debugging only; the testbed
            always runs it). Left out for a constructor that does not name it (classic rps).

    Returns:
        The Robotarium object.

    Raises:
        ScenarioError: if ``robotarium_class`` is not a class taking ``number_of_robots=``
            and ``initial_conditions=`` (a module, an instance, ``int``), if
            ``initial_conditions`` is not a finite real (3, N) array with 1 <= N <= 22
            (:data:`MAX_CHARGERS`, rps 2.x) or N <= 50 (:data:`MAX_ROBOTS`, a classic
            constructor without ``skip_initialization``), or if a flag is not a bool.
    """
    if not inspect.isclass(robotarium_class):
        hint = (
            " (a module: pass its Robotarium class, e.g. rps.robotarium.Robotarium)"
            if hasattr(robotarium_class, "Robotarium")
            else ""
        )
        raise ScenarioError(
            f"make_robotarium: robotarium_class must be the Robotarium class, got "
            f"{robotarium_class!r}{hint}"
        )
    try:
        parameters = inspect.signature(robotarium_class).parameters
    except (TypeError, ValueError):  # builtins such as int have no inspectable constructor
        parameters = {}
    takes_any = any(p.kind is p.VAR_KEYWORD for p in parameters.values())
    if not takes_any and not {"number_of_robots", "initial_conditions"} <= set(parameters):
        raise ScenarioError(
            f"make_robotarium: robotarium_class {robotarium_class.__qualname__} does not take "
            "the Robotarium keyword arguments number_of_robots= and initial_conditions=; pass "
            "the Robotarium class, e.g. rps.robotarium.Robotarium"
        )
    try:
        raw = np.asarray(initial_conditions)
    except ValueError:  # ragged nested sequences
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be a (3, N) array of poses "
            f"[p_x; p_y; theta], got a ragged {type(initial_conditions).__name__}"
        ) from None
    if raw.dtype.kind not in "iuf":  # complex would lose its imaginary part, bool read as 0/1
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be real numbers, got dtype {raw.dtype} "
            f"(shape {raw.shape})"
        )
    poses = np.array(raw, dtype=float)
    if poses.ndim != 2 or poses.shape[0] != 3 or poses.shape[1] < 1:
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be a (3, N) array of poses "
            f"[p_x; p_y; theta], N >= 1, got shape {poses.shape}; one column per robot"
        )
    if not np.all(np.isfinite(poses)):
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be finite, got {poses.tolist()}"
        )
    # rps 2.x (the constructor that takes skip_initialization, by name or **kwargs) places the
    # robots on MAX_CHARGERS charger poses first; every rps asserts N <= MAX_ROBOTS.
    rps2 = takes_any or "skip_initialization" in parameters
    limit = MAX_CHARGERS if rps2 else MAX_ROBOTS
    if poses.shape[1] > limit:
        why = (
            f"rps 2.x starts the robots on its {MAX_CHARGERS} chargers"
            if rps2
            else f"rps asserts number_of_robots <= {MAX_ROBOTS}"
        )
        raise ScenarioError(
            f"make_robotarium: {poses.shape[1]} robots (columns of initial_conditions), at most "
            f"{limit} allowed: {why}"
        )
    flags = {
        "show_figure": show_figure,
        "sim_in_real_time": sim_in_real_time,
        "skip_initialization": skip_initialization,
    }
    for name, value in flags.items():
        if not isinstance(value, (bool, np.bool_)):
            raise ScenarioError(f"make_robotarium: {name} must be True or False, got {value!r}")
    kwargs: dict[str, Any] = {
        "number_of_robots": int(poses.shape[1]),
        "show_figure": bool(show_figure),
        "sim_in_real_time": bool(sim_in_real_time),
        "initial_conditions": poses,
        "skip_initialization": bool(skip_initialization),
    }
    if not takes_any:
        kwargs = {k: v for k, v in kwargs.items() if k in parameters}
    return robotarium_class(**kwargs)


def robotarium_error_counts(r: Any) -> dict[str, int]:
    """The collision, boundary and actuator counts of a Robotarium ``r`` (after the run).

    rps 2.1.0 (and the shim) add a key to ``r._errors`` once it counts something
    (``robots_too_close``, ``robots_outside_boundaries``, ``exceeded_actuator_limits``): an
    absent key is 0. Classic rps keeps ``_errors["collision"]`` and ``["boundary"]`` as dicts
    robot id -> count (the largest is taken) and ``["actuator"]``.

    Args:
        r: the Robotarium object.

    Returns:
        ``{"collisions": int, "boundary": int, "actuator": int}``; every value -1 (unknown) if
        ``r`` has no ``_errors`` dict, a value -1 if it is not a count (a non-negative integer;
        -3.7, True, "3" and None are not). Never raises.
    """
    errors = getattr(r, "_errors", None)
    out = dict.fromkeys(ERROR_COUNT_KEYS, -1)
    if not isinstance(errors, dict):
        return out
    for name, candidates in ERROR_COUNT_KEYS.items():
        value = 0  # absent = never counted
        for key in candidates:
            if key in errors:
                value = errors[key]
                break
        if isinstance(value, dict):  # classic rps: robot id -> count
            counts = [_count(v) for v in value.values()]
            out[name] = -1 if -1 in counts else max(counts, default=0)
        else:
            out[name] = _count(value)
    return out


def _count(value: Any) -> int:
    """``value`` as a count (a non-negative integer: int, numpy integer or integral float), or
    -1 (no record) for anything else: a negative or fractional number, a bool, a string, None."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return -1
    if not math.isfinite(value) or value < 0 or value != int(value):
        return -1
    return int(value)


def robotarium_iterations(r: Any) -> int:
    """Steps the Robotarium ``r`` has taken, initialization phase included (``_iteration``).

    Returns:
        The count, or -1 if ``r`` has no ``_iteration`` that is a count (a non-negative integer).
    """
    return _count(getattr(r, "_iteration", -1))


def robotarium_axes(r: Any) -> Any:
    """The matplotlib axes of ``r``'s figure in arena coordinates [m], or None (headless).

    rps 2.x keeps them in the private ``_axes_handle`` (only when ``show_figure``); classic rps
    in ``axes``.
    """
    return getattr(r, "_axes_handle", None) or getattr(r, "axes", None)


def robotarium_report(r: Any) -> None:
    """Print ``r``'s end-of-script report: ``r.debug()`` (rps 2.x) or ``call_at_scripts_end()``.

    Raises:
        ScenarioError: if ``r`` has neither method (not a Robotarium).
    """
    if hasattr(r, "debug"):
        r.debug()
    elif hasattr(r, "call_at_scripts_end"):
        r.call_at_scripts_end()
    else:
        raise ScenarioError(
            f"robotarium_report: {r!r} has neither debug() (rps 2.x) nor call_at_scripts_end() "
            "(classic rps); pass the Robotarium object"
        )
