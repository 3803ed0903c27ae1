"""Cost of one maze expert query (BFS + expert signal + spec robustness), Section V.

The expert is re-queried every 0.25 s in a trial (~240 queries per 60 s trial), so the campaign's
compute budget depends on it. Queries are drawn as a trial sees them (random environments, the
ego anywhere safe, the moving obstacles on the cells' centre lines).

Baseline, measured in the same run: evaluating the spec's robustness alone on the query's signal
(the floor any planner pays). Prints a table, then one JSON line.

    python benchmarks/expert_query.py [--queries 400] [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stl_cbf.maze.environment import generate_environment
from stl_cbf.maze.expert import ExpertPlanner
from tests.stl_cbf.maze._states import draw_state  # the states test_expert.py checks


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=400)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    cases = []
    for i in range(args.queries):
        env = generate_environment(i % 100)
        planner = ExpertPlanner(env)
        x0, obs = draw_state(env, rng)
        cases.append((planner, x0, obs, bool(rng.integers(2))))
    results = [p.query(x0, obs, b) for p, x0, obs, b in cases]  # warm-up
    signals = [(q.spec, q.signal) for q in results]

    def per_query(fn, items) -> list[float]:
        out = []
        for item in items:
            t0 = time.perf_counter()
            fn(item)
            out.append(time.perf_counter() - t0)
        return out

    query_runs, spec_runs = [], []
    for _ in range(args.runs):
        query_runs.append(per_query(lambda c: c[0].query(c[1], c[2], c[3]), cases))
        spec_runs.append(per_query(lambda s: s[0].robustness(s[1], 0), signals))
    # per query: the best of the runs (noise from other processes only adds), then the median
    q_best = np.min(np.array(query_runs), axis=0) * 1e3  # [ms]
    s_best = np.min(np.array(spec_runs), axis=0) * 1e3
    figures = {
        "query_median_ms": float(np.median(q_best)),
        "query_p99_ms": float(np.quantile(q_best, 0.99)),
        "spec_only_median_ms": float(np.median(s_best)),
        "ratio_query_to_spec": float(np.median(q_best) / np.median(s_best)),
        "queries": len(cases),
        "feasible_fraction": float(np.mean([q.feasible for q in results])),
        "rho_min": float(min(q.rho for q in results if q.feasible)),
        "rho_median": float(np.median([q.rho for q in results if q.feasible])),
    }
    print(f"{'what':<28}{'median [ms]':>12}{'p99 [ms]':>10}")
    print(
        f"{'expert query (total)':<28}{figures['query_median_ms']:>12.3f}"
        f"{figures['query_p99_ms']:>10.3f}"
    )
    print(
        f"{'spec robustness only':<28}{figures['spec_only_median_ms']:>12.3f}"
        f"{float(np.quantile(s_best, 0.99)):>10.3f}"
    )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
