"""Microseconds per call of each CBF-filter backend: the unicycle tube CBF, and tube + 4 discs.

Cases: a unicycle near a straight-line expert (0.1 m/s, 41 samples at 0.25 s), rho = 0.1, L = 1,
Q = diag(1, 1, 0) (Eq. (29)), random offsets (up to 1.5 tube radii), random
headings and random nominal commands; alpha(h) = 2 h; input set = the paper's box & the GRITSbot
wheel limit. One call = ``CBFFilter.filter_tube`` (tube evaluation + filter), as the trial loop
does.

Multi-constraint case (SafetyFilter, issue 10): the same cases with the tube (alpha = 2) and four
disc barriers (radius 0.05 m, alpha = 1) 0.12 m beside the expert at t = 2, 4, 6, 8 s, R = I,
U = box & wheels, mode "qp"; one call = ``SafetyFilter.filter`` (barrier evaluation + QP). Its
baseline is the single-tube closed-form CBFFilter on the same cases, timed in the same run.

Targets: closed form <= 20 us, cvxpy (DPP + Clarabel) <= 1.5 ms; tube + 4 discs: numpy <= 50 us,
cvxopt <= 2 ms, cvxpy <= 1.5 ms. Each figure is the median over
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
    DiscBarrier,
    ExpertTube,
    FilterStatus,
    SafetyFilter,
    TubeBarrier,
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


MULTI_BACKENDS = ("numpy", "cvxopt", "cvxpy")
MULTI_TARGETS_US = {"numpy": 50.0, "cvxopt": 2000.0, "cvxpy": 1500.0}


def multi_filter(tube, backend: str, U) -> SafetyFilter:
    """The tube + 4 discs SafetyFilter of the module docstring."""
    discs = []
    for i, t in enumerate((2.0, 4.0, 6.0, 8.0)):
        s, _ = tube.reference(t)
        side = 0.12 if i % 2 == 0 else -0.12  # [m], alternating sides of the expert
        discs.append(DiscBarrier([s[0], s[1] + side], 0.05, alpha=1.0, name=f"disc{i}"))
    barriers = [TubeBarrier(tube, name="tube"), *discs]
    return SafetyFilter(Unicycle(), barriers, input_set=U, mode="qp", backend=backend)


def time_multi(filt: SafetyFilter, cases, runs: int) -> tuple[float, float]:
    """Median (CPU, wall) microseconds per ``filt.filter`` call, after a warm-up pass."""
    for x, t, u in cases:
        filt.filter(x, t, u)
    cpu, wall = [], []
    for _ in range(runs):
        start_cpu, start_wall = time.process_time(), time.perf_counter()
        for x, t, u in cases:
            filt.filter(x, t, u)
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
    # -- tube + 4 discs (SafetyFilter); baseline: the closed-form single-tube CBFFilter
    legacy = CBFFilter(Unicycle(), input_set=U, mode="qp")
    base_us, _ = time_backend(legacy, tube, cases, runs)
    figures["multi_baseline_closed_form_qp_us"] = round(base_us, 2)
    statuses = {s.name: 0 for s in FilterStatus}
    moved = 0
    numpy_filter = multi_filter(tube, "numpy", U)
    for x, t, u in cases:
        res = numpy_filter.filter(x, t, u)
        statuses[res.status.name] += 1
        moved += bool(np.any(res.u != u))
    print()
    print("tube + 4 discs, SafetyFilter mode qp (baseline: closed-form CBFFilter, tube only, qp)")
    print(f"{'backend':8} {'cases':>6} {'CPU us':>10} {'wall us':>10} {'vs base':>8} {'target':>8}")
    print(f"{'baseline':8} {len(cases):6d} {base_us:10.2f} {'':>10} {1.0:7.1f}x")
    for backend in MULTI_BACKENDS:
        filt = multi_filter(tube, backend, U)
        subset = cases if backend == "numpy" else cases[:slow_cases]
        median, wall = time_multi(filt, subset, runs)
        target = MULTI_TARGETS_US[backend]
        figures[f"multi_{backend}_us"] = round(median, 2)
        figures[f"multi_{backend}_vs_baseline"] = round(median / base_us, 2)
        figures[f"multi_{backend}_target_us"] = target
        figures[f"multi_{backend}_meets_target"] = median <= target
        ratio = median / base_us
        print(
            f"{backend:8} {len(subset):6d} {median:10.2f} {wall:10.2f} {ratio:7.1f}x {target:8.0f}"
        )
    # the numpy backend on the calls whose hard rows are feasible, and on the RELAXED ones (two
    # exact solves: the least-squares violation with 5 slacks, then the QP)
    by_status = {"feasible": [], "relaxed": []}
    for case in cases:
        res = numpy_filter.filter(*case)
        by_status["relaxed" if res.status is FilterStatus.RELAXED else "feasible"].append(case)
    for label, subset in by_status.items():
        if subset:
            median, wall = time_multi(numpy_filter, subset, runs)
            figures[f"multi_numpy_{label}_us"] = round(median, 2)
            ratio = median / base_us
            print(
                f"{'numpy':8} {len(subset):6d} {median:10.2f} {wall:10.2f} {ratio:7.1f}x  {label}"
            )
    print(
        "statuses: "
        + ", ".join(f"{k} {v}" for k, v in statuses.items())
        + f"; u != u_nom in {moved} of {len(cases)} calls"
    )
    figures["multi_calls_changed"] = moved
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
