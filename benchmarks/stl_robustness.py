"""Robustness traces of four STL formulas: stl_cbf against rtamt and stlpy, measured in one run.

Formulas (issue 3), dt = 1 s, signals x, y ~ N(0, 1) (seeded), n = 1e3, 1e4, 1e5 samples:

    (a) G[0,n-1](x > 0.1)
    (b) F[0,10](G[0,5](x > 0) & y < 1)
    (c) (x > 0) U[2,8] (y > 0.5)
    (d) G[0,100] F[0,20](x > 0.2)

What is timed: the whole robustness trace (every t = 0..n-1) from a ready signal, predicates
included. stl_cbf: ``formula.robustness_trace(Signal)``, warm-up then the median of ``--runs``
(interleaved over all formulas and sizes, all before the peers allocate their Python lists).
rtamt 0.4 (discrete-time offline, ``StlDiscreteTimeSpecification.evaluate``; parse excluded),
median of fewer runs (1 at n >= 1e4). rtamt's until needs phi on [t, t'), ours on [t, t'], so (c)
is given to rtamt as ``(x > 0) until[2,8] ((x > 0) and (y > 0.5))``, the same robustness.
stlpy 0.3 evaluates one time point per call on a tree expanded over the window and needs the
window inside the signal: it is timed on the points ``t = 0 .. n-1-horizon`` (only t = 0 for
(a)) and its per-point time is scaled to n points; (c) uses ``min(G[0,2] phi, stlpy(phi U (phi
& psi)))`` (stlpy's until needs phi on [t+a, t')). A peer is skipped at a size when the time
extrapolated from the previous size exceeds ``--cap`` seconds (reported). Agreement: max |ours -
peer| over the compared points (equal infinities count as 0).

Targets at n = 1e5: <= ~6 ms per formula (2x faster than sentil's 12.7 / 15.3 / 17 / 14 ms,
measured for issue 3 on another machine; quoted, not re-measured), >= 100x faster than rtamt on
(b)-(d).

    python benchmarks/stl_robustness.py [--quick] [--runs 21] [--cap 60]

The last line printed is one JSON object with the figures.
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

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from stl_cbf import (  # noqa: E402
    Always,
    And,
    Eventually,
    Formula,
    LinearPredicate,
    Signal,
    Until,
)

SENTIL_MS = {"a": 12.7, "b": 15.3, "c": 17.0, "d": 14.0}  # [ms] at n = 1e5, quoted in issue 3
TARGET_MS = 6.0  # [ms] at n = 1e5 per formula
TARGET_RTAMT_SPEEDUP = 100.0  # on (b)-(d) at n = 1e5

X_GT = LinearPredicate([1.0, 0.0], 0.1, name="x > 0.1")  # robustness x - 0.1
X_POS = LinearPredicate([1.0, 0.0], 0.0, name="x > 0")
Y_LT1 = LinearPredicate([0.0, -1.0], -1.0, name="y < 1")  # robustness 1 - y
Y_GT = LinearPredicate([0.0, 1.0], 0.5, name="y > 0.5")
X_GT2 = LinearPredicate([1.0, 0.0], 0.2, name="x > 0.2")


def ours(key: str, n: int) -> Formula:
    if key == "a":
        return Always(X_GT, 0, n - 1, unit="samples")
    if key == "b":
        return Eventually(And(Always(X_POS, 0, 5, unit="samples"), Y_LT1), 0, 10, unit="samples")
    if key == "c":
        return Until(X_POS, Y_GT, 2, 8, unit="samples")
    return Always(Eventually(X_GT2, 0, 20, unit="samples"), 0, 100, unit="samples")


def rtamt_text(key: str, n: int) -> str:
    return {
        "a": f"always[0,{n - 1}](x > 0.1)",
        "b": "eventually[0,10]((always[0,5](x > 0)) and (y < 1))",
        "c": "(x > 0) until[2,8] ((x > 0) and (y > 0.5))",
        "d": "always[0,100](eventually[0,20](x > 0.2))",
    }[key]


def stlpy_formula(key: str, n: int):
    from stlpy.STL import LinearPredicate as P

    x_gt, x_pos = P([1.0, 0.0], 0.1), P([1.0, 0.0], 0.0)
    y_lt1, y_gt, x_gt2 = P([0.0, -1.0], -1.0), P([0.0, 1.0], 0.5), P([1.0, 0.0], 0.2)
    if key == "a":
        return x_gt.always(0, n - 1)
    if key == "b":
        return (x_pos.always(0, 5) & y_lt1).eventually(0, 10)
    if key == "c":
        return x_pos.always(0, 2) & x_pos.until(x_pos & y_gt, 2, 8)
    return x_gt2.eventually(0, 20).always(0, 100)


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    with np.errstate(invalid="ignore"):  # inf - inf where both are the same infinity
        d = np.where(same, 0.0, np.abs(a - b))
    return float(np.max(d)) if d.size else 0.0


def _rtamt(key: str, sig: Signal, runs: int) -> tuple[float, np.ndarray]:
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = rtamt_text(key, len(sig))
    spec.parse()
    data = {
        "time": list(range(len(sig))),
        "x": sig.values[:, 0].tolist(),
        "y": sig.values[:, 1].tolist(),
    }
    times = []
    out = None
    for _ in range(max(1, runs)):
        start = time.perf_counter()
        out = spec.evaluate(data)
        times.append(time.perf_counter() - start)
    return statistics.median(times), np.array([v for _, v in out], dtype=float)


def _stlpy(key: str, sig: Signal, horizon: int, runs: int) -> tuple[float, np.ndarray, int]:
    f = stlpy_formula(key, len(sig))
    y = np.ascontiguousarray(sig.values.T)
    points = max(0, len(sig) - horizon)
    times = []
    vals = np.empty(points)
    for _ in range(max(1, runs)):
        start = time.perf_counter()
        for t in range(points):
            vals[t] = float(np.ravel(f.robustness(y, t))[0])
        times.append(time.perf_counter() - start)
    per_point = statistics.median(times) / max(points, 1)
    return per_point * len(sig), vals, points


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; prints a table, then one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="peers only up to n = 1e4")
    parser.add_argument("--runs", type=int, default=31, help="timed runs of stl_cbf (median)")
    parser.add_argument("--cap", type=float, default=60.0, help="per-peer time cap [s] per call")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    sizes = [1_000, 10_000, 100_000]
    keys = ["a", "b", "c", "d"]
    peer_max_n = 10_000 if args.quick else max(sizes)
    rng = np.random.default_rng(args.seed)
    signals = {n: Signal(rng.normal(size=(n, 2)), dt=1.0) for n in sizes}
    try:
        import rtamt  # noqa: F401

        have_rtamt = True
    except ImportError:
        have_rtamt = False
    try:
        import stlpy  # noqa: F401

        have_stlpy = True
    except ImportError:
        have_stlpy = False

    rows = []
    skipped: list[str] = []
    last: dict[tuple[str, str], tuple[int, float]] = {}  # (peer, key) -> (n, seconds)
    # stl_cbf first, for every formula and size, before the peers fill the heap; the runs are
    # interleaved (round robin over formulas and sizes) so that a burst of load from other
    # processes hits every case a little instead of one case entirely
    cases = [(key, n, ours(key, n), signals[n]) for key in keys for n in sizes]
    samples: dict[tuple[str, int], list[float]] = {(key, n): [] for key, n, _, _ in cases}
    values = {(key, n): phi.robustness_trace(sig) for key, n, phi, sig in cases}  # warm-up
    for _ in range(args.runs):
        for key, n, phi, sig in cases:
            start = time.perf_counter()
            phi.robustness_trace(sig)
            samples[key, n].append(time.perf_counter() - start)
    timed = {case: (statistics.median(samples[case]), values[case]) for case in samples}
    for key in keys:
        for n in sizes:
            sig = signals[n]
            phi = ours(key, n)
            t_ours, trace = timed[key, n]
            row = {"formula": key, "n": n, "ours_ms": t_ours * 1e3, "str": str(phi)}
            horizon = int(phi.horizon_samples(1.0))
            for peer, available in (("rtamt", have_rtamt), ("stlpy", have_stlpy)):
                if not available:
                    continue
                if n > peer_max_n:
                    skipped.append(f"{peer} ({key}) n={n}: --quick")
                    continue
                prev = last.get((peer, key))
                if prev is not None:
                    # rtamt's timed windows cost O(n w), stlpy's O(n w) per trace; (a) has w = n
                    growth = (n / prev[0]) ** (2 if key == "a" else 1)
                    predicted = prev[1] * growth
                    if predicted > args.cap:
                        skipped.append(f"{peer} ({key}) n={n}: predicted {predicted:.0f} s > cap")
                        last[(peer, key)] = (n, predicted)
                        continue
                runs = 3 if n <= 1_000 else 1
                if peer == "rtamt":
                    secs, vals = _rtamt(key, sig, runs)
                    diff = _max_diff(trace, vals)
                    points = n
                else:
                    secs, vals, points = _stlpy(key, sig, horizon, runs)
                    diff = _max_diff(trace[:points], vals)
                last[(peer, key)] = (n, secs)
                row[f"{peer}_ms"] = secs * 1e3
                row[f"{peer}_ratio"] = secs / t_ours
                row[f"{peer}_diff"] = diff
                row[f"{peer}_points"] = points
            rows.append(row)

    print(f"stl_cbf robustness traces, dt = 1, median of {args.runs} runs (peers: fewer, see doc)")
    header = f"{'':3} {'n':>7} {'ours ms':>9} {'rtamt ms':>10} {'x':>8} {'diff':>8}"
    header += f" {'stlpy ms':>10} {'x':>8} {'diff':>8}"
    print(header)
    for r in rows:

        def cell(peer: str, r: dict = r) -> str:
            if f"{peer}_ms" not in r:
                return f"{'-':>10} {'-':>8} {'-':>8}"
            return f"{r[f'{peer}_ms']:10.1f} {r[f'{peer}_ratio']:8.0f} {r[f'{peer}_diff']:8.1e}"

        print(f"({r['formula']}) {r['n']:7d} {r['ours_ms']:9.3f} {cell('rtamt')} {cell('stlpy')}")
    for key in keys:
        print(f"({key}) {ours(key, 100_000)}")
    if skipped:
        print("skipped: " + "; ".join(skipped))
    print("stlpy times are per-point times x n (it evaluates t = 0 .. n-1-horizon only)")

    at_max = {r["formula"]: r for r in rows if r["n"] == max(sizes)}
    ours_ms = {k: round(at_max[k]["ours_ms"], 4) for k in keys}
    rtamt_x = {k: round(at_max[k]["rtamt_ratio"], 1) for k in keys if "rtamt_ratio" in at_max[k]}
    figures = {
        "benchmark": "stl_robustness",
        "n": max(sizes),
        "ours_ms": ours_ms,
        "sentil_ms_quoted": SENTIL_MS,
        "speedup_vs_sentil": {k: round(SENTIL_MS[k] / ours_ms[k], 2) for k in keys},
        "rtamt_ms": {k: round(at_max[k]["rtamt_ms"], 1) for k in keys if "rtamt_ms" in at_max[k]},
        "speedup_vs_rtamt": rtamt_x,
        "stlpy_ms": {k: round(at_max[k]["stlpy_ms"], 1) for k in keys if "stlpy_ms" in at_max[k]},
        "max_abs_diff": max(
            [r.get("rtamt_diff", 0.0) for r in rows] + [r.get("stlpy_diff", 0.0) for r in rows]
        ),
        "all_ms": {f"{r['formula']}@{r['n']}": round(r["ours_ms"], 4) for r in rows},
        "target_ms_met": all(v <= TARGET_MS for v in ours_ms.values()),
        "target_rtamt_met": all(rtamt_x.get(k, math.inf) >= TARGET_RTAMT_SPEEDUP for k in "bcd")
        if rtamt_x
        else None,
        "skipped": skipped,
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
