"""Input sets with m > 2 inputs: construction, support() and one filter call, without vertex lists.

Sets: [-1, 1]^m cut by three random halfspaces a . u <= b (a standard normal, b uniform in
[0.1, 1.1], seed 0): 2m + 3 rows, C(2m + 3, m) row subsets for the vertex enumeration (84, 330,
5005, 75582 at m = 3, 4, 6, 8).

"new" is the path of a set with more than ``InputSet.ENUMERATE_SUBSETS`` (10^4) row subsets,
forced at every size (``ENUMERATE_SUBSETS = 0``); "default lists" says which path
``PolytopeInputSet(A, b)`` takes by default (1: it lists the vertices, i.e. the baseline's
support and filter figures are its own).

* construct: the new path (two HiGHS LPs, 2m simplex runs for the landmark
  vertices); baseline: the same with its vertex list forced (``.vertices``: the enumeration the
  construction ran before), and the enumeration alone.
* support: ``U.support(a)`` for 50 random directions (the simplex method on vertices); baseline:
  max over the listed vertices (``np.max(V @ a)``, the support function before).
* filter: ``CBFFilter(SingleIntegrator(m), input_set=U, mode="qp")`` (closed form) on 50 random
  cases (u_nom in [-1.5, 1.5]^m, L_g h standard normal, h in [-1, 0.5]; the JSON counts the
  RELAXED cases and the u_nom outside U); baseline: the same filter on a copy of U whose
  support() is the vertex maximum.

Each figure is the median over runs (after a warm-up run) of CPU time of this process
(``time.process_time``, robust to other jobs on a shared machine), per set, per direction or per
call. Ratios are baseline / new (> 1: the new path is faster). The last line is one JSON object of
the figures.

Usage: python benchmarks/input_sets.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stl_cbf import CBFFilter, PolytopeInputSet, SingleIntegrator

SEED = 0
DIMENSIONS = (3, 4, 6, 8)
DIRECTIONS = 50
CASES = 50


class Simplex(PolytopeInputSet):
    """The path of a set with more than ``ENUMERATE_SUBSETS`` row subsets, at every size."""

    ENUMERATE_SUBSETS = 0


class VertexSupport(PolytopeInputSet):
    """The baseline: support() and support_point() read the vertex list (listed on creation)."""

    def __init__(self, A: np.ndarray, b: np.ndarray) -> None:
        super().__init__(A, b)
        _ = self.vertices

    def support(self, a) -> float:
        return float(np.max(self.vertices @ np.asarray(a, dtype=float)))

    def support_point(self, a) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        return self.vertices[int(np.argmax(self.vertices @ a))]


def polytope(m: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """(A (2m + 3, m), b (2m + 3,)) of [-1, 1]^m cut by three random halfspaces."""
    rng = np.random.default_rng(seed + m)
    A = np.vstack([np.eye(m), -np.eye(m), rng.normal(size=(3, m))])
    b = np.concatenate([np.ones(2 * m), 0.1 + rng.uniform(0.0, 1.0, 3)])
    return A, b


def cpu_median(work, runs: int) -> float:
    """Median CPU seconds of work() over ``runs`` runs after one warm-up run."""
    work()
    samples = []
    for _ in range(runs):
        start = time.process_time()
        work()
        samples.append(time.process_time() - start)
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 runs instead of 7")
    args = parser.parse_args(argv)
    runs = 3 if args.quick else 7
    figures: dict[str, float | int] = {"seed": SEED, "runs": runs}
    rows = []
    for m in DIMENSIONS:
        A, b = polytope(m)
        rng = np.random.default_rng(SEED + 100 + m)
        directions = rng.normal(size=(DIRECTIONS, m))
        cases = [
            (rng.uniform(-1.5, 1.5, m), rng.normal(size=m), float(rng.uniform(-1.0, 0.5)))
            for _ in range(CASES)
        ]
        new = Simplex(A, b)
        old = VertexSupport(A, b)
        # the answers agree (the benchmark times equal work)
        gap = max(abs(new.support(a) - old.support(a)) for a in directions)
        filters = {
            name: CBFFilter(SingleIntegrator(m), input_set=U, mode="qp")
            for name, U in (("new", new), ("old", old))
        }
        outputs = {
            name: [f.filter(np.zeros(m), w, h, lg, 0.0) for w, lg, h in cases]
            for name, f in filters.items()
        }
        u_gap = max(
            float(np.max(np.abs(p.u - q.u))) for p, q in zip(*outputs.values(), strict=True)
        )
        status_mismatches = sum(
            p.status is not q.status for p, q in zip(*outputs.values(), strict=True)
        )
        relaxed = sum(r.status.name == "RELAXED" for r in outputs["new"])
        outside = sum(not new.contains(w) for w, _, _ in cases)

        t_new = cpu_median(lambda A=A, b=b: Simplex(A, b), runs)
        t_forced = cpu_median(lambda A=A, b=b: Simplex(A, b).vertices, runs)
        t_enum = cpu_median(new._enumerate_vertices, runs)
        s_new = cpu_median(lambda U=new, D=directions: [U.support(a) for a in D], runs)
        s_old = cpu_median(lambda U=old, D=directions: [U.support(a) for a in D], runs)
        f_new, f_old = (
            cpu_median(
                lambda f=filters[name], m=m, C=cases: [
                    f.filter(np.zeros(m), w, h, lg, 0.0) for w, lg, h in C
                ],
                runs,
            )
            for name in ("new", "old")
        )
        s_new, s_old = s_new / DIRECTIONS, s_old / DIRECTIONS
        f_new, f_old = f_new / CASES, f_old / CASES
        total_new = t_new + s_new + f_new
        total_old = t_forced + s_old + f_old
        row = {
            "rows": len(A),
            "default_lists_vertices": int(PolytopeInputSet(A, b)._listed),
            "construct_ms": t_new * 1e3,
            "construct_forced_ms": t_forced * 1e3,
            "enumeration_ms": t_enum * 1e3,
            "construct_ratio": t_forced / t_new,
            "support_us": s_new * 1e6,
            "support_vertices_us": s_old * 1e6,
            "support_ratio": s_old / s_new,
            "filter_us": f_new * 1e6,
            "filter_vertices_us": f_old * 1e6,
            "filter_ratio": f_old / f_new,
            "total_ms": total_new * 1e3,
            "total_vertices_ms": total_old * 1e3,
            "total_ratio": total_old / total_new,
            "support_gap": gap,
            "u_gap": u_gap,
            "status_mismatches": status_mismatches,
            "relaxed_cases": relaxed,
            "u_nominal_outside_U": outside,
        }
        rows.append((m, row))
        for key, value in row.items():
            figures[f"m{m}_{key}"] = value if isinstance(value, int) else float(f"{value:.4g}")

    print(
        f"{'m':>2} {'rows':>4} | {'construct ms':>12} {'forced ms':>10} {'enum ms':>9} "
        f"{'ratio':>7} | {'support us':>10} {'vertices us':>11} {'ratio':>6} | {'filter us':>9} "
        f"{'vertices us':>11} {'ratio':>6} | {'total ratio':>11} | default lists"
    )
    for m, r in rows:
        print(
            f"{m:2d} {r['rows']:4d} | {r['construct_ms']:12.2f} {r['construct_forced_ms']:10.2f} "
            f"{r['enumeration_ms']:9.2f} {r['construct_ratio']:6.1f}x | {r['support_us']:10.1f} "
            f"{r['support_vertices_us']:11.1f} {r['support_ratio']:5.2f}x | {r['filter_us']:9.1f} "
            f"{r['filter_vertices_us']:11.1f} {r['filter_ratio']:5.2f}x | {r['total_ratio']:10.1f}x"
            f" | {'yes' if r['default_lists_vertices'] else 'no'}"
        )
    worst_support = max(r["support_gap"] for _, r in rows)
    worst_u = max(r["u_gap"] for _, r in rows)
    print(
        f"largest |support - vertex maximum| {worst_support:.3g}; "
        f"largest |u - u_vertices| {worst_u:.3g}"
    )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
