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
from typing import Any

import numpy as np

from stl_cbf.errors import ScenarioError

__all__ = [
    "ERROR_COUNT_KEYS",
    "make_robotarium",
    "robotarium_axes",
    "robotarium_error_counts",
    "robotarium_iterations",
    "robotarium_report",
]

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
        ScenarioError: if ``robotarium_class`` is not callable (or is a module), if
            ``initial_conditions`` is not a finite (3, N) array with N >= 1, or if a flag is not
            a bool.
    """
    if not callable(robotarium_class):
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
        poses = np.array(initial_conditions, dtype=float)
    except (TypeError, ValueError):
        poses = np.full((0,), np.nan)
    if poses.ndim != 2 or poses.shape[0] != 3 or poses.shape[1] < 1:
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be a (3, N) array of poses "
            f"[p_x; p_y; theta], N >= 1, got shape {poses.shape}; one column per robot"
        )
    if not np.all(np.isfinite(poses)):
        raise ScenarioError(
            f"make_robotarium: initial_conditions must be finite, got {poses.tolist()}"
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
    try:
        parameters = inspect.signature(robotarium_class.__init__).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without signatures
        parameters = None
    if parameters is not None and not any(p.kind is p.VAR_KEYWORD for p in parameters.values()):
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
        ``r`` has no ``_errors`` dict, a value -1 if it is not a count. Never raises.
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
            value = max(value.values(), default=0)
        try:
            out[name] = int(value)
        except (TypeError, ValueError):
            out[name] = -1
    return out


def robotarium_iterations(r: Any) -> int:
    """Steps the Robotarium ``r`` has taken, initialization phase included (``_iteration``).

    Returns:
        The count, or -1 if ``r`` has no integer ``_iteration``.
    """
    value = getattr(r, "_iteration", -1)
    try:
        return int(value)
    except (TypeError, ValueError):
        return -1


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
