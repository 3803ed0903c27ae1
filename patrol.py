"""Patrol: N robots on the Robotarium, each with its own text STL task, as a Robotarium script.

Robot i must visit region A_i within [a, b] s, then region B_i within [c, d] s, and always stay
out of the keep-out discs and inside the arena, written as text and parsed by ``stl_cbf.parse``:

    F[0,20](in_A) & F[20,40](in_B) & G[0,40](!keep_out & arena)

At t = 0 a space-time planner makes one demonstration per robot (checked rho(s, 0) > 0, kept 0.3 m
apart from the others' at every sample); each robot's tube CBF h = rho^2 -
||x - s(t)||^2_Q (Q = diag(1, 1, 0)), the arena walls and the other robots (discs of 0.2 m, the
pairwise barrier shared in halves) filter its Lyapunov tracking command in one QP per robot, inside
the wheel limits; a robot whose QP cannot keep its tube re-plans from where it is. docs/patrol.md
has the details and the campaign's numbers.

Crowded arenas: with more than 4 robots (``--robots`` or an instance file's) the run takes the
settings of ``experiments/configs/patrol_ten.toml`` (``CROWDED``): the space-time grid planner
(walks that side-step, wait and park off the others' paths; re-plans on the grid too), pairwise
barrier gain 3, start turn at 2 rad/s, the plan at t = 0 made at the requested starts and led in
from the poses the initialization left, and for a generated instance its two keep-out discs of
radius 0.10-0.15 m (strict separation of a generated draw as in the defaults); so ``--robots 10
--seed S`` runs the instance and parameters of that campaign's trial with instance seed S. Up to
4 robots: the defaults (straight paths timed sample by sample).

Usage:
    python patrol.py                        # the testbed configuration: figure, real time,
                                            # initialization; 4 robots, instance seed 0
    python patrol.py --headless             # no figure, not real time: a fast local run
    python patrol.py --headless --robots 6 --seed 3 --out run3.npy
    python patrol.py --headless --instance experiments/instances/patrol_four.toml

Flags (defaults: ``PatrolParameters``):
    --headless      show_figure=False and sim_in_real_time=False
    --seed N        instance seed, an integer >= 0 (default 0); not with --instance
    --robots N      robots of a generated instance, in [1, 10] (default ``ROBOTS`` = 4; an
                    upload, which gets no arguments, sets ``ROBOTS``); not with --instance;
                    above 4 the crowded-arena settings (``CROWDED``)
    --instance F    a TOML instance file (regions, discs, specs) instead of a generated one
                    (its [[robots]] tables say how many robots)
    --no-replan     never re-plan a demonstration
    --skip-init     skip rps 2.1.0's initialization phase (debugging only)
    --out PATH      where to save the record (.npy), in an existing writable folder (default
                    patrol_trial.npy in the working directory)
    --traceback     on an error, print the full traceback (also: STL_CBF_TRACEBACK=1)

Errors: a bad argument, a bad instance file, a spec that does not parse or an infeasible
instance prints one line naming it and exits with status 2 before the Robotarium starts; an
error during the run prints one line and exits with status 1.

rps or the local shim: if ``rps`` is importable it is used unchanged; otherwise ``rps_shim``
stands in for it (decided once, below). Everything else comes from ``stl_cbf``.
"""

from __future__ import annotations

import argparse
import importlib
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

from stl_cbf import STLCBFError
from stl_cbf.patrol.controller import PatrolController
from stl_cbf.patrol.drawing import draw_instance
from stl_cbf.patrol.instance import PatrolInstance
from stl_cbf.patrol.parameters import MAX_ROBOTS, PatrolParameters
from stl_cbf.patrol.planner import plan_all
from stl_cbf.patrol.trial import feasible_instance
from stl_cbf.record_path import check_record_path
from stl_cbf.robotarium import make_robotarium, robotarium_axes, robotarium_report

DEFAULT_OUT = "patrol_trial.npy"
TRACEBACK_ENV = "STL_CBF_TRACEBACK"
#: Robots of a generated instance without ``--robots``. The Robotarium runs the main file without
#: arguments, so an upload of another count sets it here (docs/patrol.md "Upload").
ROBOTS = 4
#: Runs with more robots than this take ``CROWDED`` (docs/patrol.md, "Ten robots").
CROWDED_ABOVE = 4
#: The [trial] settings of experiments/configs/patrol_ten.toml besides n_robots (a test keeps
#: them equal): 10 robots met every criterion only with these; 4 robots keep the defaults, with
#: which docs/patrol.md's four-robot campaign ran.
CROWDED = {
    "coordination": "grid",  # side-steps, waits, parks off the others' paths
    "robot_alpha": 3.0,  # the pairwise barriers hold robots back only within ~0.25 m
    "turn_rate": 2.0,  # [rad/s] the start turn (1: robots wait at their starts too long)
    "strict_separation": True,  # as the defaults: a draw the planner cannot keep apart is redrawn
    "plan_requested_starts": True,  # step 0 runs the plan the generator checked, led in
    "replan_grid": True,  # re-plans side-step, wait and park on the space-time grid too
    "n_discs": 2,  # a generated instance: the campaign's two keep-out discs
    "disc_radius": (0.1, 0.15),
}


# ---------------------------------------------------------------------------------------------
# Command line (validated before anything runs)
# ---------------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _int_in(low: int, high: int | None, example: str):
    """An int in [low, high] (no upper bound for ``high=None``)."""

    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low or (high is not None and value > high):
            want = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"{text!r}: give an integer {want}, {example}")
        return value

    return check


def _instance(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"{text!r}: give the path of a TOML instance file, e.g. "
            "--instance experiments/instances/patrol_four.toml"
        )
    return text


def _out(text: str) -> str:
    try:
        return check_record_path(text, example="run.npy")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (module docstring); a bad value exits with status 2."""
    parser = _Parser(prog="patrol.py", description="Patrol: N robots, one STL task each.")
    parser.add_argument("--headless", action="store_true", help="no figure, not real time")
    parser.add_argument(
        "--seed",
        # any int >= 0, as PatrolParameters.instance_seed and numpy.random.default_rng take
        type=_int_in(0, None, "e.g. --seed 3"),
        default=None,
        help="instance seed of a generated instance, an integer >= 0 (default 0); not with "
        "--instance",
    )
    parser.add_argument(
        "--robots",
        type=_int_in(1, MAX_ROBOTS, "e.g. --robots 4"),
        default=None,
        help=f"robots of a generated instance, in [1, {MAX_ROBOTS}] (default {ROBOTS}); not with "
        f"--instance; above {CROWDED_ABOVE} the crowded-arena settings of patrol_ten.toml",
    )
    parser.add_argument("--instance", type=_instance, default=None, help="TOML instance file")
    parser.add_argument("--no-replan", action="store_true", help="never re-plan")
    parser.add_argument("--skip-init", action="store_true", help="skip the initialization phase")
    parser.add_argument("--out", type=_out, default=DEFAULT_OUT, help="record path (.npy)")
    parser.add_argument("--traceback", action="store_true", help="full traceback on errors")
    args = parser.parse_args(argv)
    if args.instance is not None and args.robots is not None:  # the file says how many
        parser.error(
            f"argument --robots: --robots {args.robots} is for generated instances; "
            f"{args.instance} gives its own robots (its [[robots]] tables): drop --robots"
        )
    if args.instance is not None and args.seed is not None:  # nothing to generate
        parser.error(
            f"argument --seed: --seed {args.seed} is the seed of a generated instance; "
            f"{args.instance} gives its own starts and regions: drop --seed"
        )
    if args.robots is None:
        args.robots = ROBOTS
    if args.seed is None:
        args.seed = PatrolParameters.instance_seed
    return args


def parameters(args: argparse.Namespace, n_robots: int) -> PatrolParameters:
    """The run's parameters: the command line's, and ``CROWDED`` above ``CROWDED_ABOVE`` robots.

    Args:
        args: The parsed command line (``parse_args``).
        n_robots: Robots of the run (``--robots``, or the instance file's).
    """
    crowded = dict(CROWDED) if n_robots > CROWDED_ABOVE else {}
    if args.no_replan:  # --no-replan: no re-planning at all, the grid's either
        crowded["replan_grid"] = False
    return PatrolParameters(
        instance_seed=args.seed,
        n_robots=n_robots,
        replan=not args.no_replan,
        show_figure=not args.headless,  # the figure is projected onto the testbed
        sim_in_real_time=not args.headless,
        skip_initialization=args.skip_init,
        **crowded,
    )


def load_instance(path: str) -> PatrolInstance:
    """A TOML instance file (``tomllib``, or ``tomli`` on Python 3.10); errors are one line."""
    # tomllib from Python 3.11 on; the Robotarium's Python 3.10 has the tomli package instead
    tomllib = importlib.import_module("tomllib" if sys.version_info >= (3, 11) else "tomli")
    try:
        with open(path, "rb") as handle:
            data = handle.read()
    except OSError as exc:
        raise STLCBFError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        raw = tomllib.loads(data.decode("utf-8-sig"))  # a UTF-8 BOM, as Windows editors write
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise STLCBFError(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); TOML files "
            "must be UTF-8: save the file as UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise STLCBFError(f"{path}: not valid TOML: {exc}") from None
    return PatrolInstance.from_dict(raw, where=path)


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; returns the exit status (0 ok, 1 the run failed, 2 bad input)."""
    try:
        args = parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    stage = "setup"
    try:
        if args.instance is not None:  # the file says how many robots, and so which settings
            instance, attempt = load_instance(args.instance), 0
            params = parameters(args, instance.n_robots)
            plan_all(instance, params, instance.specs(), instance.initial_poses(), strict=False)
        else:
            params = parameters(args, args.robots)
            instance, attempt = feasible_instance(params)
        stage = "run"
        return experiment(args, params, instance, attempt)
    except Exception as exc:  # one line, unless asked for the whole trace
        if args.traceback or os.environ.get(TRACEBACK_ENV, "") not in ("", "0"):
            traceback.print_exc()
        else:
            print(f"patrol.py: error: {_one_line(exc)}", file=sys.stderr)
        return 2 if stage == "setup" and isinstance(exc, STLCBFError) else 1


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line; the class name only for errors that are not ours."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, STLCBFError):  # our own message names the value and the fix
        return text
    return f"{type(exc).__name__}: {text} (rerun with --traceback for the full trace)"


def experiment(
    args: argparse.Namespace, params: PatrolParameters, instance: PatrolInstance, attempt: int
) -> int:
    """Setup, the rps loop and the report, as in the rps examples."""
    # =========================================================================================
    # Controller: specs, planner, tubes, one QP per robot (stl_cbf/patrol/controller.py)
    # =========================================================================================
    controller = PatrolController(instance, params, attempt)
    N = instance.n_robots

    # =========================================================================================
    # Robotarium initialization
    # =========================================================================================
    if shim is not None:  # the shim's initialization phase draws from its own generator
        shim.seed(params.instance_seed)
    r = make_robotarium(  # robotarium.Robotarium(number_of_robots=N, ...), by keyword
        robotarium.Robotarium,
        initial_conditions=controller.initial_poses(),  # (3, N): the instance's starts
        show_figure=params.show_figure,
        sim_in_real_time=params.sim_in_real_time,
        skip_initialization=params.skip_initialization,
    )
    axes = robotarium_axes(r)  # the figure's axes (None when headless)
    if params.show_figure and axes is not None:
        draw_instance(axes, instance)  # regions, discs and the arena box on the testbed

    # =========================================================================================
    # Loop: get_poses -> controller -> set_velocities -> step
    # =========================================================================================
    x = r.get_poses()
    for k in range(controller.n_steps):
        dxu = controller.step(x, k * r.TIME_STEP)  # (2, N) [v; omega], inside the wheel limits
        r.set_velocities(np.arange(N), dxu)
        r.step()
        x = r.get_poses()
    record = controller.finish(x, r, rps="rps_shim" if shim is not None else "rps")

    # =========================================================================================
    # Report
    # =========================================================================================
    robotarium_report(r)  # r.debug() (rps 2.x) or r.call_at_scripts_end() (classic rps)
    path = record.save_npy(args.out)
    v = record.verdicts()
    closest = "none (one robot)" if N == 1 else f"{v['min_distance']:.3f} m"
    source = args.instance if args.instance is not None else f"seed {params.instance_seed}"
    print(
        f"Patrol {source}, {N} robot{'s' if N != 1 else ''}: spec satisfied by "
        f"{sum(rho >= 0 for rho in record.metadata['executed_rho'])}/{N} "
        f"(min rho {v['min_rho']:.3f} m), min h {v['min_h']:.4f}, "
        f"min distance {closest}, {v['replans']} re-plans; "
        f"record saved to {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
