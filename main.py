"""The paper's reactive maze experiment (Section V) as a Robotarium script.

A unicycle (robot 0) drives through an 8 x 5 maze of 0.4 m cells with 8 static obstacle cells and
4 moving obstacles (robots 1-4, real Robotarium robots), first to the nearest reachable goal of G,
then -- once the basing signal B turns true -- to the nearest home (corner) cell of H, Eq.
(23). Every 0.25 s a single-integrator expert plans a 10 s signal s with robustness
rho(s, 0) >= 0; the ego tracks s with a Lyapunov controller filtered by the CBF
h(x, t) = rho^2 - (x - s(t))^T Q (x - s(t)), Q = diag(1, 1, 0), alpha(h) = 2 h
(Eq. (29), Eq. (30)), limited to
U = [-0.2, 0.2] x [-pi/4, pi/4], held for 0.033 s. Our additions to the paper's method are on
(stl_cbf/maze/parameters.py lists them; docs/maze.md measures each).

Usage:
    python main.py                      # the testbed configuration: figure (maze, goals, tube and
                                        # path projected on the arena), real time, initialization
    python main.py --headless           # no figure, not real time: a fast local run
    python main.py --headless --seed 3 --duration 30 --out run3.npy

Flags (defaults: ``TrialParameters``):
    --headless        show_figure=False and sim_in_real_time=False
    --seed N          environment seed E(N), an integer >= 0 (default 0)
    --duration S      time limit [s] after the initialization phase, in (0, 900] (default 60;
                      900 s: the Robotarium's longest experiment, stl_cbf.maze.parameters)
    --backend NAME    CBF filter backend: closed_form (default) or cvxopt (both on the server);
                      cvxpy only locally
    --mode NAME       filter mode: project (paper, default) or qp
    --basing NAME     basing schedule: on_goal (default), at_time, never
    --basing-time S   time [s] in [0, 900] at which B turns true; only with --basing at_time
                      (default 30)
    --skip-init       skip rps 2.1.0's initialization phase (debugging only)
    --out PATH        where to save the record, in an existing writable folder
                      (default maze_trial.npy in the working directory)
    --traceback       on an error, print the full traceback (also: STL_CBF_TRACEBACK=1)

Errors: a bad argument prints one line naming the value and the fix, before anything runs, and
exits with status 2; an error during the run prints one line and exits with status 1.

rps or the local shim: if ``rps`` is importable (the Robotarium server, or rps 2.1.0 installed
locally) it is used unchanged; otherwise ``rps_shim`` stands in for it. That choice is made once,
below. Everything else this script imports from the repository comes from ``stl_cbf`` (uploaded as
flat files). The record it saves (one row per step) is documented in stl_cbf/maze/record.py.

Exit status 0 after the report (``r.debug()``; ``r.call_at_scripts_end()`` on classic rps).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import traceback

import numpy as np

# ---------------------------------------------------------------------------------------------
# rps or the shim (decided here, once)
# ---------------------------------------------------------------------------------------------
try:
    import rps.robotarium as robotarium

    shim = None  # the real rps (server, or rps 2.1.0 installed locally)
except ImportError:  # no rps installed: the local stand-in
    import rps_shim as shim

    shim.install_rps_alias()
    import rps.robotarium as robotarium
import rps.utilities.barrier_certificates as barrier_certificates
import rps.utilities.controllers as controllers
import rps.utilities.misc as misc
import rps.utilities.transformations as transformations

from stl_cbf.maze.controller import MazeController
from stl_cbf.maze.parameters import (
    BASING_SCHEDULES,
    FILTER_BACKENDS,
    FILTER_MODES,
    MAX_DURATION,
    TrialParameters,
)
from stl_cbf.maze.rps_adapter import RobotariumBindings
from stl_cbf.record_path import check_record_path
from stl_cbf.robotarium import make_robotarium, robotarium_report

DEFAULT_OUT = "maze_trial.npy"
DEFAULTS = TrialParameters()  # every flag's default is the TrialParameters field's
TRACEBACK_ENV = "STL_CBF_TRACEBACK"


# ---------------------------------------------------------------------------------------------
# Command line (validated before anything runs)
# ---------------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _duration(text: str) -> float:
    value = _number(text)
    if not (math.isfinite(value) and 0.0 < value <= MAX_DURATION):
        raise argparse.ArgumentTypeError(
            f"{text} s: give a time limit in (0, {MAX_DURATION:g}] s, e.g. --duration 60"
        )
    return value


def _basing_time(text: str) -> float:
    value = _number(text)
    if not (math.isfinite(value) and 0.0 <= value <= MAX_DURATION):
        raise argparse.ArgumentTypeError(
            f"{text} s: give a finite time >= 0 s and <= {MAX_DURATION:g} s, e.g. --basing-time 30"
        )
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give an integer >= 0, e.g. --seed 3") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text}: give an integer >= 0, e.g. --seed 3")
    return value


def _out(text: str) -> str:
    try:
        return check_record_path(text, example="--out run.npy")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring); a bad value exits with status 2."""
    parser = _Parser(prog="main.py", description="Section V maze experiment (STL-CBF).")
    parser.add_argument("--headless", action="store_true", help="no figure, not real time")
    parser.add_argument("--seed", type=_seed, default=DEFAULTS.env_seed, help="environment seed")
    parser.add_argument("--duration", type=_duration, default=DEFAULTS.duration, help="[s]")
    parser.add_argument("--backend", default=DEFAULTS.filter_backend, choices=FILTER_BACKENDS)
    parser.add_argument("--mode", default=DEFAULTS.filter_mode, choices=FILTER_MODES)
    parser.add_argument("--basing", default=DEFAULTS.basing, choices=BASING_SCHEDULES)
    parser.add_argument("--basing-time", type=_basing_time, default=None, help="[s] at_time")
    parser.add_argument("--skip-init", action="store_true", help="skip the initialization phase")
    parser.add_argument("--out", type=_out, default=DEFAULT_OUT, help="record path (.npy)")
    parser.add_argument("--traceback", action="store_true", help="full traceback on errors")
    args = parser.parse_args(argv)
    if args.basing_time is None:
        args.basing_time = DEFAULTS.basing_time
    elif args.basing != "at_time":  # it would be ignored: say so rather than run without it
        parser.error(
            f"argument --basing-time: {args.basing_time:g} s is used only with --basing at_time "
            f"(got --basing {args.basing}); add --basing at_time or drop --basing-time"
        )
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; returns the exit status (0 ok, 1 the run failed, 2 bad arguments)."""
    try:
        args = parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a bad argument (2)
        return int(exc.code or 0)
    try:
        return experiment(args)
    except Exception as exc:  # one line, unless asked for the whole trace
        if args.traceback or os.environ.get(TRACEBACK_ENV, "") not in ("", "0"):
            traceback.print_exc()
        else:
            print(
                f"main.py: error: {type(exc).__name__}: {exc} "
                f"(rerun with --traceback for the full trace)",
                file=sys.stderr,
            )
        return 1


def experiment(args: argparse.Namespace) -> int:
    """Parameters, setup, the rps loop and the report, as in the rps examples."""
    # =========================================================================================
    # Parameters (every other value: TrialParameters' defaults, the paper's, Section V)
    # =========================================================================================
    params = TrialParameters(
        env_seed=args.seed,
        duration=args.duration,  # [s] time limit
        filter_backend=args.backend,
        filter_mode=args.mode,  # "project": the paper's QP, then projection onto U
        basing=args.basing,
        basing_time=args.basing_time,
        show_figure=not args.headless,  # the figure is projected onto the testbed
        sim_in_real_time=not args.headless,
        skip_initialization=args.skip_init,
    )
    N = params.number_of_robots  # ego (robot 0) + 4 moving obstacles

    # =========================================================================================
    # Controller and safety setup: expert, tube, Lyapunov tracker, CBF filter, moving obstacles
    # (the obstacles use rps's si-to-uni map and unicycle barrier certificate)
    # =========================================================================================
    bindings = RobotariumBindings(
        robotarium=robotarium,
        barrier_certificates=barrier_certificates,
        controllers=controllers,
        transformations=transformations,
        misc=misc,
    )
    controller = MazeController(params, bindings)

    # =========================================================================================
    # Robotarium initialization
    # =========================================================================================
    if shim is not None:  # the shim's initialization phase draws from its own generator
        shim.seed(params.env_seed)
    r = make_robotarium(  # robotarium.Robotarium(number_of_robots=N, ...), by keyword
        robotarium.Robotarium,
        # (3, N): cell centres of E(seed); the ego faces its expert's first direction
        initial_conditions=controller.initial_poses(),
        show_figure=params.show_figure,
        sim_in_real_time=params.sim_in_real_time,
        skip_initialization=params.skip_initialization,
    )
    if params.show_figure:
        controller.draw_on(r)  # maze, goals, tube and path on the arena figure

    # =========================================================================================
    # Loop: get_poses -> controller -> set_velocities -> step
    # =========================================================================================
    x = r.get_poses()
    for k in range(controller.n_steps):
        dxu = controller.step(x, k * r.TIME_STEP)  # (2, N) [v; omega] of all robots
        if dxu is None:  # the final goal is reached: the experiment is over
            break
        r.set_velocities(np.arange(N), dxu)
        r.step()
        x = r.get_poses()
    record = controller.finish(x, r)  # judges the last state, adds the Robotarium's counts

    # =========================================================================================
    # Report
    # =========================================================================================
    robotarium_report(r)  # r.debug() (rps 2.x) or r.call_at_scripts_end() (classic rps)
    path = record.save_npy(args.out)
    meta = record.metadata
    h = record.post_step_h()
    h = h[np.isfinite(h)]
    goal_at = "" if meta["goal_time"] is None else f" (t = {meta['goal_time']:.2f} s)"
    print(
        f"Maze seed {params.env_seed}: {len(record)} steps, "
        f"goal reached: {meta['goal_reached']}{goal_at}, "
        f"min OA {np.nanmin(record.post_step_oa()):.3f} m, "
        f"min h {np.min(h) if h.size else float('nan'):.4f}, "
        f"{meta['counts']['queries']} expert queries; record saved to {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
