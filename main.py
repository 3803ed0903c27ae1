"""The paper's reactive maze experiment (Section V) as a Robotarium script.

A unicycle (robot 0) drives through an 8 x 5 maze of 0.4 m cells with 8 static obstacle cells and
4 moving obstacles (robots 1-4, real Robotarium robots), first to the nearest reachable goal of G,
then -- once the basing signal B turns true -- to the nearest home (corner) cell of H, Eq.
(eq:example_spec). Every 0.25 s a single-integrator expert plans a 10 s signal s with robustness
rho(s, 0) >= 0; the ego tracks s with a Lyapunov controller filtered by the CBF
h(x, t) = rho^2 - (x - s(t))^T Q (x - s(t)), Q = diag(1, 1, 0), alpha(h) = 2 h
(Eq. (eq:example_barrier_filter), Eq. (eq:example_controller)), limited to
U = [-0.2, 0.2] x [-pi/4, pi/4] and the wheel-speed cap, held for 0.033 s.

Usage:
    python main.py                      # the testbed configuration: figure (maze, goals, tube and
                                        # path projected on the arena), real time, initialization
    python main.py --headless           # no figure, not real time: a fast local run
    python main.py --headless --seed 3 --duration 30 --out run3.npy

Flags:
    --headless        show_figure=False and sim_in_real_time=False
    --seed N          environment seed E(N) (default 0)
    --duration S      time limit [s] after the initialization phase (default 60)
    --backend NAME    CBF filter backend: closed_form (default) or cvxopt (both on the server);
                      cvxpy only locally
    --mode NAME       filter mode: project (paper, default) or qp
    --basing NAME     basing schedule: on_goal (default), at_time, never
    --basing-time S   time [s] at which B turns true for --basing at_time (default 30)
    --skip-init       skip rps 2.1.0's initialization phase (debugging only)
    --out PATH        where to save the record (default maze_trial.npy in the working directory)

rps or the local shim: if ``rps`` is importable (the Robotarium server, or rps 2.1.0 installed
locally) it is used unchanged; otherwise ``rps_shim`` stands in for it. That choice is made once,
below. Everything else this script imports from the repository comes from ``stl_cbf`` (uploaded as
flat files).

The record (.npy, one structured array of shape (K,), one row per 0.033 s step, no pickle):
    t (K,) [s]; poses (K, 3, 5) [x, y, theta] of all robots before the step (robot 0 = ego);
    commands (K, 2, 5) [v, omega] sent; u_nominal (K, 2) the ego's tracking input before the
    filter; h (K,) the CBF value (NaN while holding); oa (K,) OA(x, t) [m]; path_distance (K,) P
    [m]; filter_status (K,) int8 (0 OK, 1 CLIPPED, 2 RELAXED, -1 held); basing (K,) B(t);
    rho (K,) rho(s, 0) at query steps, NaN elsewhere; query (K,) bool; rho_active (K,) radius of
    the tube in force; signal_time (K,) t - t_r [s]; reference (K, 3) s(t - t_r);
    compute_time (K,) controller wall time [s]; metadata_json (bytes): JSON metadata split over
    the rows (``json.loads(b"".join(a["metadata_json"]))``: parameters, environment, goal reached
    and when, Robotarium error counts). Read it with ``np.load(path)`` or
    ``stl_cbf.maze.record.TrialRecord.load(path)``.

Exit status 0 after the report (``r.debug()``; ``r.call_at_scripts_end()`` on classic rps).
"""

from __future__ import annotations

import argparse
import sys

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

from stl_cbf.maze.environment import generate_environment
from stl_cbf.maze.trial import (
    RobotariumBindings,
    TrialParameters,
    build_controllers,
    initial_conditions,
    report,
    run_trial,
)

DEFAULT_OUT = "maze_trial.npy"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description="Section V maze experiment (STL-CBF).")
    parser.add_argument("--headless", action="store_true", help="no figure, not real time")
    parser.add_argument("--seed", type=int, default=0, help="environment seed (default 0)")
    parser.add_argument("--duration", type=float, default=60.0, help="time limit [s] (60)")
    parser.add_argument(
        "--backend", default="closed_form", choices=("closed_form", "cvxopt", "cvxpy")
    )
    parser.add_argument("--mode", default="project", choices=("project", "qp"))
    parser.add_argument("--basing", default="on_goal", choices=("on_goal", "at_time", "never"))
    parser.add_argument("--basing-time", type=float, default=30.0, help="[s] for --basing at_time")
    parser.add_argument("--skip-init", action="store_true", help="skip the initialization phase")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"record path (default {DEFAULT_OUT})")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the experiment; returns the exit status (0)."""
    args = parse_args(argv)

    # =========================================================================================
    # Parameters (defaults: the paper's values, Section V)
    # =========================================================================================
    params = TrialParameters(
        env_seed=args.seed,
        duration=args.duration,  # [s] time limit
        expert_period=0.25,  # [s] expert re-query period
        horizon=10.0,  # [s] expert horizon, the windows of psi
        alpha=2.0,  # alpha(h) = 2 h, Eq. (eq:example_controller)
        lyapunov_gain=2.0,  # dV/dt = -2 V for the tracked point
        filter_backend=args.backend,
        filter_mode=args.mode,
        basing=args.basing,
        basing_time=args.basing_time,
        show_figure=not args.headless,  # the figure is projected onto the testbed
        sim_in_real_time=not args.headless,
        skip_initialization=args.skip_init,
    )
    env = generate_environment(params.env_seed)
    N = params.number_of_robots  # ego (robot 0) + 4 moving obstacles
    bindings = RobotariumBindings(
        robotarium=robotarium,
        barrier_certificates=barrier_certificates,
        controllers=controllers,
        transformations=transformations,
        misc=misc,
    )

    if shim is not None:  # the shim's initialization phase draws from its own generator
        shim.seed(params.env_seed)

    # =========================================================================================
    # Controller and safety setup: Lyapunov tracker, CBF filter, expert, moving obstacles
    # =========================================================================================
    trial_controllers = build_controllers(params, bindings, env=env)

    # =========================================================================================
    # Robotarium initialization
    # =========================================================================================
    robotarium_kwargs = {"skip_initialization": True} if params.skip_initialization else {}
    r = robotarium.Robotarium(
        number_of_robots=N,
        show_figure=params.show_figure,
        sim_in_real_time=params.sim_in_real_time,
        # cell centres of E(seed); the ego faces its expert's first direction
        initial_conditions=initial_conditions(env, trial_controllers.planner),
        **robotarium_kwargs,
    )

    # =========================================================================================
    # Loop: x = r.get_poses(); ...; r.set_velocities(ids, dxu); r.step() -- in run_trial, the
    # one trial loop shared with the experiments' campaign runner
    # =========================================================================================
    record = run_trial(params, bindings, robotarium=r, controllers=trial_controllers)

    # =========================================================================================
    # Report
    # =========================================================================================
    report(r)  # r.debug() (rps 2.x) or r.call_at_scripts_end() (classic rps)
    path = record.save_npy(args.out)
    meta = record.metadata
    h = record.h[np.isfinite(record.h)]
    print(
        f"Maze seed {params.env_seed}: {len(record)} steps, "
        f"goal reached: {meta['goal_reached']} (t = {meta['goal_time']}), "
        f"min OA {np.min(record.oa):.3f} m, min h {np.min(h) if h.size else float('nan'):.4f}, "
        f"{meta['counts']['queries']} expert queries; record saved to {path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
