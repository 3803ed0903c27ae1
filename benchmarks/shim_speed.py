"""Speed of the shim's Robotarium loop against rps 2.1.0 (or an in-run cvxopt baseline).

The loop (issue 2): ``x = r.get_poses()``; ``dxu = create_pose_controller_hybrid()(x, goal)``;
``dxu = create_uni_barrier_certificate_with_boundary()(dxu, x)``; ``r.set_velocities``;
``r.step()`` — 1000 steps, no figure, not real time, ``skip_initialization=True``, N = 5 and
N = 20 robots, goals re-drawn every 200 steps (the same seeded goals for every simulator) so the
robots keep meeting each other and the barrier QP keeps binding.

Simulators:

* ``shim``: rps_shim as shipped (exact least-distance QP, ``rps_shim._qp``).
* ``rps``: the real rps 2.1.0, when importable: ``--rps-path DIR`` or ``RPS_PATH=DIR`` (a checkout
  whose ``DIR/rps`` is the package, e.g. ``git archive b23069e`` of
  robotarium/robotarium_python_simulator), or an installed ``rps``. Never installed by this script.
* ``shim+cvxopt`` (the baseline when rps is absent): the shim with every certificate QP handed to
  cvxopt with rps's settings (dense 2I, reltol = feastol = 1e-2, maxiters 50), i.e. the cost rps
  pays for its solver, measured in the same run.

Per configuration: a 100-step warm-up, then ``--runs`` timed runs of ``--steps`` steps; the table
shows the median ms/step and the ratio to the baseline. Last line: one JSON object.

    python benchmarks/shim_speed.py [--rps-path /work/rps_src] [--runs 3] [--steps 1000]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

WARMUP_STEPS = 100
GOAL_PERIOD = 200  # [steps] between goal changes


def scenario(n: int, seed: int, steps: int):
    """Initial poses (3, n) and a goal schedule [(3, n)] with the project's seeded generator."""
    rng = np.random.default_rng(seed)

    def poses():
        # jittered grid cells 0.4 m apart inside x in [-1.2, 1.2], y in [-0.6, 0.6]
        cells = [(x, y) for x in np.linspace(-1.2, 1.2, 7) for y in np.linspace(-0.6, 0.6, 4)]
        chosen = np.array(cells)[rng.choice(len(cells), size=n, replace=False)].T
        jitter = rng.uniform(-0.03, 0.03, chosen.shape)
        return np.vstack((chosen + jitter, rng.uniform(-np.pi, np.pi, n)))

    goals = [poses() for _ in range((steps + WARMUP_STEPS) // GOAL_PERIOD + 2)]
    return poses(), goals


def load_simulator(package: str):
    robotarium = importlib.import_module(f"{package}.robotarium")
    barriers = importlib.import_module(f"{package}.utilities.barrier_certificates")
    controllers = importlib.import_module(f"{package}.utilities.controllers")
    return robotarium, barriers, controllers


def run_loop(sim, n: int, seed: int, steps: int) -> tuple[float, dict]:
    """Seconds per step of the timed part, and the Robotarium's error counts."""
    robotarium, barriers, controllers = sim
    ic, goals = scenario(n, seed, steps)
    with contextlib.redirect_stdout(io.StringIO()):
        r = robotarium.Robotarium(
            number_of_robots=n,
            show_figure=False,
            initial_conditions=ic,
            sim_in_real_time=False,
            skip_initialization=True,
        )
    controller = controllers.create_pose_controller_hybrid()
    certificate = barriers.create_uni_barrier_certificate_with_boundary()
    ids = np.arange(n)
    start = 0.0
    for k in range(WARMUP_STEPS + steps):
        if k == WARMUP_STEPS:
            start = time.perf_counter()
        goal = goals[k // GOAL_PERIOD]
        x = r.get_poses()
        dxu = certificate(controller(x, goal), x)
        r.set_velocities(ids, dxu)
        r.step()
    elapsed = time.perf_counter() - start
    return elapsed / steps, dict(r._errors)


@contextlib.contextmanager
def cvxopt_certificates():
    """Make the shim's certificates solve every QP with cvxopt, configured as rps does."""
    from cvxopt import matrix, sparse
    from cvxopt.solvers import qp

    import rps_shim.utilities.barrier_certificates as bc

    options = {"show_progress": False, "reltol": 1e-2, "feastol": 1e-2, "maxiters": 50}

    def solve(A, b, vhat):
        n = vhat.shape[0]
        try:
            sol = qp(
                sparse(matrix(2.0 * np.eye(n))),
                matrix(-2.0 * vhat),
                matrix(A),
                matrix(b),
                options=options,
            )
        except (ArithmeticError, ValueError):
            return None
        return np.array(sol["x"]).reshape(-1) if sol["status"] == "optimal" else None

    saved = bc.solve_least_distance_qp
    bc.solve_least_distance_qp = solve
    try:
        yield
    finally:
        bc.solve_least_distance_qp = saved


def find_rps(path: str | None):
    if path:
        if not (Path(path) / "rps" / "robotarium.py").is_file():
            raise SystemExit(f"--rps-path {path!r}: expected {path}/rps/robotarium.py")
        sys.path.insert(0, str(Path(path).resolve()))
    try:
        sim = load_simulator("rps")
    except ImportError as exc:
        return None, f"rps not importable ({exc})"
    if sim[0].__name__.startswith("rps_shim"):
        return None, "`rps` resolves to the shim alias"
    return sim, f"rps from {Path(sim[0].__file__).parent}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rps-path", default=os.environ.get("RPS_PATH"))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sizes", type=int, nargs="+", default=[5, 20])
    args = parser.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    shim = load_simulator("rps_shim")
    rps, rps_note = find_rps(args.rps_path)
    print(f"python {platform.python_version()}, numpy {np.__version__}; {rps_note}")
    if rps is None:
        print("real rps absent: the baseline is the shim with rps's cvxopt QP solve (shim+cvxopt)")

    simulators = {"shim": (shim, contextlib.nullcontext)}
    if rps is not None:
        simulators["rps"] = (rps, contextlib.nullcontext)
    else:
        simulators["shim+cvxopt"] = (shim, cvxopt_certificates)
    baseline = "rps" if rps is not None else "shim+cvxopt"

    results: dict = {}
    for n in args.sizes:
        for name, (sim, context) in simulators.items():
            with context():
                per_step = []
                for run in range(args.runs):
                    seconds, errors = run_loop(sim, n, args.seed + run, args.steps)
                    per_step.append(seconds * 1e3)
            results[(name, n)] = {"ms": statistics.median(per_step), "errors": errors}

    print(f"\n{'N':>3} {'simulator':<12} {'ms/step':>9} {'x faster':>9}  errors (last run)")
    figures: dict = {"baseline": baseline, "steps": args.steps, "runs": args.runs}
    for n in args.sizes:
        base = results[(baseline, n)]["ms"]
        for name in simulators:
            ms = results[(name, n)]["ms"]
            ratio = base / ms
            print(f"{n:>3} {name:<12} {ms:>9.4f} {ratio:>9.1f}  {results[(name, n)]['errors']}")
            figures[f"{name}_ms_per_step_n{n}"] = round(ms, 5)
        figures[f"speedup_vs_{baseline}_n{n}"] = round(base / results[("shim", n)]["ms"], 2)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
