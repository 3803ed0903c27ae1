"""Microseconds per call of each CBF-filter backend on the unicycle tube CBF (issue 3).

Cases: a unicycle near a straight-line expert (0.1 m/s, 41 samples at 0.25 s), rho = 0.1, L = 1,
Q = diag(1, 1, 0) (Eq. (eq:example_barrier_filter)), random offsets (up to 1.5 tube radii), random
headings and random nominal commands; alpha(h) = 2 h; input set = the paper's box & the GRITSbot
wheel limit. One call = ``CBFFilter.filter_tube`` (tube evaluation + filter), as the trial loop
does.

Targets: closed form <= 20 us, cvxpy (DPP + Clarabel) <= 1.5 ms. Each figure is the median over
runs of (time per pass / cases), after a warm-up pass, in CPU time of this process
(``time.process_time``: robust to other jobs on a shared machine); wall-clock medians are printed
too. Ratios are against cvxpy, and a machine baseline (a 3-vector numpy dot product) is measured
in the same run.

Usage: python benchmarks/filter.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stl_cbf import (
    BoxInputSet,
    CBFFilter,
    ExpertTube,
    FilterStatus,
    Unicycle,
    WheelSpeedLimit,
)

SEED = 0
BACKENDS = ("closed_form", "cvxopt", "cvxpy")
MODES = ("project", "qp")


def make_cases(count: int, seed: int = SEED):
    """(tube, [(x (3,), t [s], u_nominal (2,)), ...]) with a fixed seed."""
    rng = np.random.default_rng(seed)
    k = np.arange(41)[:, None] * 0.25
    expert = np.hstack([0.1 * k, 0.02 * k, np.zeros_like(k)])
    tube = ExpertTube(expert, dt=0.25, rho=0.1, lipschitz=1.0, Q=np.diag([1.0, 1.0, 0.0]))
    cases = []
    for _ in range(count):
        t = rng.uniform(0.0, 10.0)
        s, _ = tube.reference(t)
        r, phi = 0.15 * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        x = np.array([s[0] + r * math.cos(phi), s[1] + r * math.sin(phi), rng.uniform(-3, 3)])
        u_nominal = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-2.0, 2.0)])
        cases.append((x, t, u_nominal))
    return tube, cases


def time_backend(filt: CBFFilter, tube, cases, runs: int) -> tuple[float, float]:
    """Median (CPU, wall) microseconds per call over ``runs`` passes, after a warm-up pass."""
    for x, t, u in cases:
        filt.filter_tube(x, t, u, tube)
    cpu, wall = [], []
    for _ in range(runs):
        start_cpu, start_wall = time.process_time(), time.perf_counter()
        for x, t, u in cases:
            filt.filter_tube(x, t, u, tube)
        cpu.append((time.process_time() - start_cpu) / len(cases) * 1e6)
        wall.append((time.perf_counter() - start_wall) / len(cases) * 1e6)
    return statistics.median(cpu), statistics.median(wall)


def time_baseline(runs: int) -> float:
    """Median microseconds of one ``np.dot`` on 3-vectors (machine-speed reference)."""
    a, b = np.ones(3), np.arange(3.0)
    samples = []
    for _ in range(runs):
        start = time.process_time()
        for _ in range(20000):
            np.dot(a, b)
        samples.append((time.process_time() - start) / 20000 * 1e6)
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases and runs")
    args = parser.parse_args(argv)
    fast_cases, slow_cases, runs = (300, 60, 3) if args.quick else (3000, 400, 7)
    U = BoxInputSet.paper() & WheelSpeedLimit()
    tube, cases = make_cases(fast_cases)
    baseline = time_baseline(runs)
    figures: dict[str, float] = {"np_dot_us": round(baseline, 3)}
    rows = []
    for mode in MODES:
        statuses = {s.name: 0 for s in FilterStatus}
        for x, t, u in cases:
            res = CBFFilter(Unicycle(), input_set=U, mode=mode).filter_tube(x, t, u, tube)
            statuses[res.status.name] += 1
        for backend in BACKENDS:
            filt = CBFFilter(Unicycle(), input_set=U, mode=mode, backend=backend)
            subset = cases if backend == "closed_form" else cases[:slow_cases]
            median, wall = time_backend(filt, tube, subset, runs)
            figures[f"{backend}_{mode}_us"] = round(median, 2)
            rows.append((mode, backend, len(subset), median, wall, statuses))
    print(f"machine baseline: np.dot on 3-vectors = {baseline:.3f} us CPU (same run)")
    print(f"{'mode':8} {'backend':12} {'cases':>6} {'CPU us':>10} {'wall us':>10} {'vs cvxpy':>9}")
    for mode, backend, count, median, wall, _ in rows:
        speedup = figures[f"cvxpy_{mode}_us"] / median
        print(f"{mode:8} {backend:12} {count:6d} {median:10.2f} {wall:10.2f} {speedup:8.1f}x")
    for mode, _, _, _, _, statuses in rows[:: len(BACKENDS)]:
        print(f"statuses ({mode}): " + ", ".join(f"{k} {v}" for k, v in statuses.items()))
    figures["closed_form_target_us"] = 20.0
    figures["cvxpy_target_us"] = 1500.0
    figures["closed_form_meets_target"] = all(figures[f"closed_form_{m}_us"] <= 20.0 for m in MODES)
    # the target is per QP: "project" mode solves two problems per call (halfspace, projection)
    for m in MODES:
        figures[f"cvxpy_{m}_meets_target"] = figures[f"cvxpy_{m}_us"] <= 1500.0
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
