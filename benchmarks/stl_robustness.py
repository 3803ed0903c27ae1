"""Robustness traces of four STL formulas: stl_cbf against sentil, rtamt and stlpy, in one run.

Formulas, dt = 1 s, signals x, y ~ N(0, 1) (seeded), n = 1e3, 1e4, 1e5 samples:

    (a) G[0,n-1](x > 0.1)
    (b) F[0,10](G[0,5](x > 0) & y < 1)
    (c) (x > 0) U[2,8] (y > 0.5)
    (d) G[0,100] F[0,20](x > 0.2)

Part 1, end to end (what a user pays for one spec on one trace): stl_cbf builds the formula
(predicates included: ``LinearPredicate``, ``Always``, ...) and computes
``robustness_trace(Signal)``; sentil parses the text and computes ``robustness_signal(Trace)``
(both signals built once, outside the timing). Warm-up, then the median of ``--runs`` runs,
interleaved round robin over peers and formulas so that bursts of load from other
processes hit every case a little (one size at a time, so that no small case runs cache-cold
after a large one). sentil's until needs phi on [t, t') like rtamt's, ours on
[t, t'], so (c) is given to sentil as ``(x > 0) U[2,8] ((x > 0) & (y > 0.5))``, the same
robustness. Agreement: max |ours - peer| (equal infinities count as 0).

Part 2, construction alone: building the formula from Python, predicates included
(``BUILD_SOURCE``: ``LinearPredicate``, ``Always``, ...; n = 1e3 for (a)), 200 constructions per
timed batch (CPU time of the thread, so that preemption by other jobs on a loaded machine is
not counted), median over interleaved batches; also ``stl_cbf.parse`` of the text, sentil's and
mstlo's parsers. With ``--baseline-checkout PATH`` the same ``BUILD_SOURCE`` is timed on another
checkout's stl_cbf in a worker process, and ours (and the floor) in a worker process of this
checkout, the batches timed inside the workers and interleaved; "x cheaper" is the median over
the rounds of baseline / ours of the same round (paired, so that load that slows one process for
a while shows in a few rounds, not in the result); issue 10's target (construction >= 10x
cheaper) is against the commit it was filed at: ``git worktree add /tmp/old 84bd80c``, then
``--baseline-checkout /tmp/old``. "floor" is ``BUILD_SOURCE`` on stand-in classes with the same
signatures and empty ``__init__`` bodies (``FLOOR_SOURCE``): CPython's cost of the calls alone,
so "x at floor" (the baseline over the floor) is the most any implementation of the checks
could reach.

Part 3, short signals and every window length: ``G[0,w-1](x > 0.1)`` end to end on 200- and
300-sample traces, for every w = 1 .. T + 1, stl_cbf and sentil interleaved; reported: the
worst ratio to sentil and the worst "spike" ``t(w) / max(t(w-1), t(w+1))``.

Part 4 (slow peers, optional): rtamt 0.4 (discrete-time offline ``evaluate``, parse excluded)
and stlpy 0.3 (one time point per call, per-point time x n, on the points where the window fits
inside the signal), as before; a peer is skipped at a size when the time extrapolated from the
previous size exceeds ``--cap`` seconds.

A peer that is not installed is skipped with a line saying so.

Targets (issue 10): at n = 1e3 each formula end to end >= 2x faster than sentil; at n = 1e5
>= 5x; on 200-300-sample signals, every window length at least sentil's speed and no spike > 2;
construction >= 10x cheaper than at 84bd80c.

    python benchmarks/stl_robustness.py [--quick] [--runs 31] [--cap 60] [--no-slow-peers]
        [--baseline-checkout PATH]

The last line printed is one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from stl_cbf import (  # noqa: E402
    Always,
    Formula,
    LinearPredicate,
    Signal,
    parse,
)

TARGET_1E3 = 2.0  # x sentil at n = 1e3
TARGET_1E5 = 5.0  # x sentil at n = 1e5
TARGET_SHORT = 1.0  # x sentil on 200-300 samples, any window
TARGET_SPIKE = 2.0  # max t(w) / max(t(w-1), t(w+1))
TARGET_BUILD = 10.0  # construction, x cheaper than the baseline checkout
KEYS = ("a", "b", "c", "d")


# The constructions timed, as source: run here and, with --baseline-checkout, by a worker
# process that imports another checkout's stl_cbf (the same code timed on both sides).
BUILD_SOURCE = """
from stl_cbf import Always, And, Eventually, LinearPredicate, Until


def build(key, n):
    if key == "a":
        return Always(LinearPredicate([1.0, 0.0], 0.1, name="x_gt"), 0, n - 1, unit="samples")
    if key == "b":
        x_pos = LinearPredicate([1.0, 0.0], 0.0, name="x_pos")
        y_lt1 = LinearPredicate([0.0, -1.0], -1.0, name="y_lt1")  # robustness 1 - y
        return Eventually(And(Always(x_pos, 0, 5, unit="samples"), y_lt1), 0, 10, unit="samples")
    if key == "c":
        x_pos = LinearPredicate([1.0, 0.0], 0.0, name="x_pos")
        return Until(x_pos, LinearPredicate([0.0, 1.0], 0.5, name="y_gt"), 2, 8, unit="samples")
    x_gt2 = LinearPredicate([1.0, 0.0], 0.2, name="x_gt2")
    return Always(Eventually(x_gt2, 0, 20, unit="samples"), 0, 100, unit="samples")


_SIGNALS = {}


def batch_trace(key, n, reps, seed):
    # CPU seconds of reps x (build + whole robustness trace) on the benchmark's n-sample signal
    # (the first one drawn from the seed, as in main)
    import time

    import numpy as np
    from stl_cbf import Signal

    sig = _SIGNALS.get((n, seed))
    if sig is None:
        sig = _SIGNALS[(n, seed)] = Signal(np.random.default_rng(seed).normal(size=(n, 2)), 1.0)
    build(key, n).robustness_trace(sig)  # warm (kernel imports, kept arrays)
    start = time.thread_time()
    for _ in range(reps):
        build(key, n).robustness_trace(sig)
    return time.thread_time() - start


def batch(key, n, reps):
    import time

    start = time.thread_time()  # CPU time of this thread: preemption by other jobs is not in it
    for _ in range(reps):
        build(key, n)
    return time.thread_time() - start
"""
_BUILD: dict = {}
exec(compile(BUILD_SOURCE, "<stl_robustness build>", "exec"), _BUILD)

# The floor of any construction in CPython: BUILD_SOURCE's calls on classes with the same
# signatures and empty __init__ bodies (no check, no field set). Reported next to ours so that
# "x cheaper" can be read against the most any implementation of the checks could reach.
FLOOR_SOURCE = """
class Formula:
    __slots__ = ()


class LinearPredicate(Formula):
    __slots__ = ()

    def __init__(self, a, b=0.0, dims=None, name=None):
        pass


class _Temporal(Formula):
    __slots__ = ()

    def __init__(self, child, a=0.0, b=None, unit="seconds"):
        pass


class Always(_Temporal):
    __slots__ = ()


class Eventually(_Temporal):
    __slots__ = ()


class And(Formula):
    __slots__ = ()

    def __init__(self, *children):
        pass


class Until(Formula):
    __slots__ = ()

    def __init__(self, left, right, a=0.0, b=None, unit="seconds"):
        pass
"""
_FLOOR: dict = {}
# the floor's classes and BUILD_SOURCE's functions on them (no stl_cbf import)
FLOOR_BUILD_SOURCE = FLOOR_SOURCE + BUILD_SOURCE.replace(
    "from stl_cbf import Always, And, Eventually, LinearPredicate, Until", ""
)
exec(compile(FLOOR_BUILD_SOURCE, "<stl_robustness floor build>", "exec"), _FLOOR)

# The worker: imports stl_cbf from the checkout given as argv[1] (nothing else on the path
# first), reads BUILD_SOURCE and the floor's source (one escaped line each), then answers each
# line "key n reps" (or "floor key n reps", "trace key n reps seed") with the seconds of one
# batch, measured inside.
WORKER_SOURCE = """
import sys
sys.path.insert(0, sys.argv[1])
ns, floor = {}, {}
exec(compile(sys.stdin.readline().encode().decode("unicode_escape"), "<build>", "exec"), ns)
exec(compile(sys.stdin.readline().encode().decode("unicode_escape"), "<floor>", "exec"), floor)
import stl_cbf
print(stl_cbf.__file__, flush=True)
for line in sys.stdin:
    words = line.split()
    if words[0] == "trace":
        out = ns["batch_trace"](words[1], int(words[2]), int(words[3]), int(words[4]))
    elif words[0] == "floor":
        out = floor["batch"](words[1], int(words[2]), int(words[3]))
    else:
        out = ns["batch"](words[0], int(words[1]), int(words[2]))
    print(repr(out), flush=True)
"""


def ours(key: str, n: int) -> Formula:
    """The formula, predicates included (what part 1 and 2 time)."""
    return _BUILD["build"](key, n)


class BaselineWorker:
    """A checkout's stl_cbf in a worker process, timing :data:`BUILD_SOURCE`'s batches (and the
    floor's, :data:`FLOOR_BUILD_SOURCE`).

    The times are measured inside the worker (the pipe is not timed), one batch per request, so
    that the parent can interleave the batches of two workers: the baseline checkout's and this
    one's, so that both are timed in the same kind of process.
    """

    def __init__(self, checkout: Path) -> None:
        import subprocess

        if not (checkout / "stl_cbf" / "__init__.py").is_file():
            raise SystemExit(f"--baseline-checkout {checkout}: no stl_cbf/__init__.py there")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER_SOURCE, str(checkout)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=str(checkout),
        )
        self._send(BUILD_SOURCE.encode("unicode_escape").decode())
        self._send(FLOOR_BUILD_SOURCE.encode("unicode_escape").decode())
        self.module = self.proc.stdout.readline().strip()
        if not self.module.startswith(str(checkout)):
            raise SystemExit(f"baseline worker imported {self.module!r}, not from {checkout}")

    def _send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def batch(self, key: str, n: int, reps: int) -> float:
        self._send(f"{key} {n} {reps}")
        return float(self.proc.stdout.readline())

    def floor_batch(self, key: str, n: int, reps: int) -> float:
        self._send(f"floor {key} {n} {reps}")
        return float(self.proc.stdout.readline())

    def batch_trace(self, key: str, n: int, reps: int, seed: int) -> float:
        self._send(f"trace {key} {n} {reps} {seed}")
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


PREDICATES = {
    "x_gt": LinearPredicate([1.0, 0.0], 0.1),
    "x_pos": LinearPredicate([1.0, 0.0], 0.0),
    "y_lt1": LinearPredicate([0.0, -1.0], -1.0),
    "y_gt": LinearPredicate([0.0, 1.0], 0.5),
    "x_gt2": LinearPredicate([1.0, 0.0], 0.2),
}


def ours_text(key: str, n: int) -> str:
    return {
        "a": f"G[0,{n - 1} samples](x_gt)",
        "b": "F[0,10 samples](G[0,5 samples](x_pos) & y_lt1)",
        "c": "x_pos U[2,8 samples] y_gt",
        "d": "G[0,100 samples](F[0,20 samples](x_gt2))",
    }[key]


def sentil_text(key: str, n: int) -> str:
    return {
        "a": f"G[0,{n - 1}](x > 0.1)",
        "b": "F[0,10](G[0,5](x > 0) & y < 1)",
        "c": "(x > 0) U[2,8] ((x > 0) & (y > 0.5))",
        "d": "G[0,100](F[0,20](x > 0.2))",
    }[key]


def mstlo_text(key: str, n: int) -> str:
    return {
        "a": f"G[0, {n - 1}](x > 0.1)",
        "b": "F[0, 10](G[0, 5](x > 0) && y < 1)",
        "c": "(x > 0) U[2, 8] ((x > 0) && (y > 0.5))",
        "d": "G[0, 100](F[0, 20](x > 0.2))",
    }[key]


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


def _interleaved(cases: dict[str, Callable[[], object]], runs: int) -> dict[str, float]:
    """Median seconds of each case, runs interleaved round robin after one warm-up each."""
    for fn in cases.values():
        fn()
    samples: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(runs):
        for k, fn in cases.items():
            start = time.perf_counter()
            fn()
            samples[k].append(time.perf_counter() - start)
    return {k: statistics.median(v) for k, v in samples.items()}


def _import(name: str, skipped: list[str]):
    try:
        return __import__(name)
    except ImportError:
        skipped.append(f"{name}: not installed (pip install {name.replace('_', '-')})")
        print(f"skipped peer {name}: not installed")
        return None


def _sentil_trace(sentil, sig: Signal):
    tr = sentil.Trace.indexed(len(sig))
    tr.add_signal("x", np.ascontiguousarray(sig.values[:, 0]))
    tr.add_signal("y", np.ascontiguousarray(sig.values[:, 1]))
    return tr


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


def end_to_end(sizes, signals, sentil, runs: int) -> list[dict]:
    """Part 1: build + trace, stl_cbf and sentil interleaved."""
    traces = {n: _sentil_trace(sentil, signals[n]) for n in sizes} if sentil else {}
    med: dict[str, float] = {}
    for n in sizes:  # one size at a time: a 1e5 run just before would leave a 1e3 case cache-cold
        sig = signals[n]
        cases: dict[str, Callable[[], object]] = {}
        for key in KEYS:
            cases[f"ours {key} {n}"] = lambda key=key, n=n, sig=sig: ours(key, n).robustness_trace(
                sig
            )
            if sentil:
                txt, tr = sentil_text(key, n), traces[n]
                cases[f"sentil {key} {n}"] = lambda txt=txt, tr=tr: sentil.parse(
                    txt
                ).robustness_signal(tr)
        med.update(_interleaved(cases, runs))
    rows = []
    for key in KEYS:
        for n in sizes:
            row = {"formula": key, "n": n, "ours_ms": med[f"ours {key} {n}"] * 1e3}
            if sentil:
                mine = ours(key, n).robustness_trace(signals[n])
                theirs = np.asarray(sentil.parse(sentil_text(key, n)).robustness_signal(traces[n]))
                row["sentil_ms"] = med[f"sentil {key} {n}"] * 1e3
                row["x_sentil"] = row["sentil_ms"] / row["ours_ms"]
                row["sentil_diff"] = _max_diff(mine, theirs)
            rows.append(row)
    return rows


TRACE_REPS = 20  # build + trace batches (with a baseline): each is 0.03-1 ms


def construction(
    sentil, mstlo, runs: int, baseline: BaselineWorker | None, seed: int = 0
) -> tuple[dict, dict]:
    """Part 2: microseconds to build each formula (n = 1e3 for (a)), one batch per case and run,
    interleaved round robin.

    With a baseline checkout, ours and the floor are timed in a worker process of this checkout
    too (the same kind of process as the baseline's), and each "x cheaper" is the median over
    the rounds of the ratio of the two batches timed next to each other in that round (a burst
    of load, or a slower core for one process, moves both or shows in one round only).

    Returns:
        ``(us, ratios)``: median microseconds per construction of each case, and the paired
        ratios ``{"cheaper", "at_floor", "trace": {key: baseline / ours}}`` (empty without a
        baseline).
    """
    n = 1_000
    reps = 200  # one timed batch = reps constructions (each is a few microseconds)
    timers: dict[str, Callable[[], float]] = {}
    mine = BaselineWorker(ROOT) if baseline is not None else None

    def timed(fn: Callable[[], object]) -> Callable[[], float]:
        def run() -> float:
            start = time.thread_time()  # CPU time, as in BUILD_SOURCE's batch
            for _ in range(reps):
                fn()
            return time.thread_time() - start

        return run

    try:
        for key in KEYS:
            if mine is None:
                timers[f"ours {key}"] = lambda key=key: _BUILD["batch"](key, n, reps)
                timers[f"floor {key}"] = lambda key=key: _FLOOR["batch"](key, n, reps)
            else:
                timers[f"ours {key}"] = lambda key=key: mine.batch(key, n, reps)
                timers[f"baseline {key}"] = lambda key=key: baseline.batch(key, n, reps)
                timers[f"floor {key}"] = lambda key=key: mine.floor_batch(key, n, reps)
                # build + whole trace at n = 1e3 (what a first evaluation of a new formula costs)
                timers[f"ours+trace {key}"] = lambda key=key: mine.batch_trace(
                    key, n, TRACE_REPS, seed
                )
                timers[f"baseline+trace {key}"] = lambda key=key: baseline.batch_trace(
                    key, n, TRACE_REPS, seed
                )
            timers[f"parse {key}"] = timed(lambda key=key: parse(ours_text(key, n), PREDICATES))
            if sentil:
                timers[f"sentil {key}"] = timed(lambda key=key: sentil.parse(sentil_text(key, n)))
            if mstlo:
                timers[f"mstlo {key}"] = timed(
                    lambda key=key: mstlo.parse_formula(mstlo_text(key, n))
                )
        for fn in timers.values():  # warm-up
            fn()
        samples: dict[str, list[float]] = {k: [] for k in timers}
        for _ in range(max(7, runs // 2)):
            for k, fn in timers.items():
                samples[k].append(fn())
    finally:
        if mine is not None:
            mine.close()
    out: dict[str, dict[str, float]] = {}
    for k, v in samples.items():
        who, key = k.split()
        per = TRACE_REPS if who.endswith("+trace") else reps
        out.setdefault(who, {})[key] = round(statistics.median(v) / per * 1e6, 2)
    ratios: dict[str, dict[str, float]] = {}
    if baseline is not None:
        for name, num, den in (
            ("cheaper", "baseline", "ours"),
            ("at_floor", "baseline", "floor"),
            ("trace", "baseline+trace", "ours+trace"),
        ):
            ratios[name] = {
                key: round(
                    statistics.median(
                        b / o
                        for b, o in zip(
                            samples[f"{num} {key}"], samples[f"{den} {key}"], strict=True
                        )
                    ),
                    2,
                )
                for key in KEYS
            }
    return out, ratios


def short_signals(sentil, runs: int, seed: int) -> dict:
    """Part 3: G[0,w-1](x > 0.1) end to end for every w on 200- and 300-sample signals."""
    rng = np.random.default_rng(seed + 1)
    result: dict = {}
    for T in (200, 300):
        sig = Signal(rng.normal(size=(T, 2)), dt=1.0)
        tr = _sentil_trace(sentil, sig) if sentil else None
        widths = list(range(1, T + 2))
        cases: dict[str, Callable[[], object]] = {}
        for w in widths:
            cases[f"ours {w}"] = lambda w=w, sig=sig: Always(
                LinearPredicate([1.0, 0.0], 0.1), 0, w - 1, unit="samples"
            ).robustness_trace(sig)
            if sentil:
                txt = f"G[0,{w - 1}](x > 0.1)"
                cases[f"sentil {w}"] = lambda txt=txt, tr=tr: sentil.parse(txt).robustness_signal(
                    tr
                )
        med = _interleaved(cases, max(7, runs // 2))
        t_ours = np.array([med[f"ours {w}"] for w in widths])
        spikes = [
            t_ours[i]
            / max(t_ours[i - 1] if i > 0 else 0.0, t_ours[i + 1] if i + 1 < len(widths) else 0.0)
            for i in range(len(widths))
        ]
        worst_spike = int(np.argmax(spikes))
        entry = {
            "ours_us_min": round(float(t_ours.min()) * 1e6, 1),
            "ours_us_max": round(float(t_ours.max()) * 1e6, 1),
            "max_spike": round(float(spikes[worst_spike]), 2),
            "max_spike_w": widths[worst_spike],
        }
        if sentil:
            t_sentil = np.array([med[f"sentil {w}"] for w in widths])
            ratio = t_sentil / t_ours
            worst = int(np.argmin(ratio))
            entry.update(
                {
                    "sentil_us_min": round(float(t_sentil.min()) * 1e6, 1),
                    "sentil_us_max": round(float(t_sentil.max()) * 1e6, 1),
                    "min_x_sentil": round(float(ratio[worst]), 2),
                    "min_x_sentil_w": widths[worst],
                    "median_x_sentil": round(float(np.median(ratio)), 2),
                }
            )
        result[str(T)] = entry
    return result


def slow_peers(sizes, signals, rows, args, skipped: list[str]) -> None:
    """Part 4: rtamt and stlpy, fewer runs, extrapolation cap."""
    have = {"rtamt": False, "stlpy": False}
    for name in have:
        try:
            __import__(name)
            have[name] = True
        except ImportError:
            skipped.append(f"{name}: not installed")
            print(f"skipped peer {name}: not installed")
    peer_max_n = 10_000 if args.quick else max(sizes)
    last: dict[tuple[str, str], tuple[int, float]] = {}
    for row in rows:
        key, n = row["formula"], row["n"]
        sig = signals[n]
        phi = ours(key, n)
        trace = phi.robustness_trace(sig)
        horizon = int(phi.horizon_samples(1.0))
        for peer, available in have.items():
            if not available:
                continue
            if n > peer_max_n:
                skipped.append(f"{peer} ({key}) n={n}: --quick")
                continue
            prev = last.get((peer, key))
            if prev is not None:
                # rtamt's timed windows cost O(n w), stlpy's O(n w) per trace; (a) has w = n
                predicted = prev[1] * (n / prev[0]) ** (2 if key == "a" else 1)
                if predicted > args.cap:
                    skipped.append(f"{peer} ({key}) n={n}: predicted {predicted:.0f} s > cap")
                    last[(peer, key)] = (n, predicted)
                    continue
            runs = 3 if n <= 1_000 else 1
            if peer == "rtamt":
                secs, vals = _rtamt(key, sig, runs)
                diff = _max_diff(trace, vals)
            else:
                secs, vals, points = _stlpy(key, sig, horizon, runs)
                diff = _max_diff(trace[:points], vals)
            last[(peer, key)] = (n, secs)
            row[f"{peer}_ms"] = secs * 1e3
            row[f"x_{peer}"] = secs / (row["ours_ms"] / 1e3)
            row[f"{peer}_diff"] = diff


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; prints tables, then one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="slow peers only up to n = 1e4")
    parser.add_argument("--runs", type=int, default=31, help="timed runs per case (median)")
    parser.add_argument("--cap", type=float, default=60.0, help="slow-peer time cap [s] per call")
    parser.add_argument("--no-slow-peers", action="store_true", help="skip rtamt and stlpy")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--baseline-checkout",
        type=Path,
        default=None,
        help="another checkout of this repository (e.g. `git worktree add /tmp/old 84bd80c`): "
        "its formula construction is timed in a worker process, interleaved with ours",
    )
    args = parser.parse_args(argv)

    sizes = [1_000, 10_000, 100_000]
    rng = np.random.default_rng(args.seed)
    signals = {n: Signal(rng.normal(size=(n, 2)), dt=1.0) for n in sizes}
    skipped: list[str] = []
    sentil = _import("sentil", skipped)
    mstlo = _import("mstlo_python", skipped)

    # started first, so that a wrong path fails at once (the worker waits idle until part 2)
    baseline = BaselineWorker(args.baseline_checkout) if args.baseline_checkout else None
    rows = end_to_end(sizes, signals, sentil, args.runs)
    try:
        build, ratios = construction(sentil, mstlo, args.runs, baseline, args.seed)
    finally:
        if baseline is not None:
            baseline.close()
    short = short_signals(sentil, args.runs, args.seed)
    if not args.no_slow_peers:
        slow_peers(sizes, signals, rows, args, skipped)

    print(f"\nPart 1: build + whole trace, dt = 1, median of {args.runs} interleaved runs [ms]")
    print(f"{'':3} {'n':>7} {'ours':>9} {'sentil':>9} {'x sentil':>9} {'diff':>8}", end="")
    print(f" {'rtamt':>10} {'x':>7} {'stlpy':>10} {'x':>7}")
    for r in rows:

        def cell(k: str, fmt: str, r: dict = r) -> str:
            return format(r[k], fmt) if k in r else format("-", fmt.split(".")[0].rstrip("f"))

        print(
            f"({r['formula']}) {r['n']:7d} {r['ours_ms']:9.3f} {cell('sentil_ms', '9.3f')} "
            f"{cell('x_sentil', '9.2f')} {cell('sentil_diff', '8.1e')} {cell('rtamt_ms', '10.1f')} "
            f"{cell('x_rtamt', '7.0f')} {cell('stlpy_ms', '10.1f')} {cell('x_stlpy', '7.0f')}"
        )
    for key in KEYS:
        print(f"({key}) {ours(key, 100_000)}")
    print("\nPart 2: construction [us] (ours: formula + predicates; parse: stl_cbf.parse)")
    if baseline is not None:
        print(f"baseline: {baseline.module}")
    cheaper = ratios.get("cheaper")
    cheaper_trace = ratios.get("trace")
    at_floor = ratios.get("at_floor")
    shown = [who for who in build if not who.endswith("+trace")]
    print(
        f"{'':3} "
        + " ".join(f"{who:>8}" for who in shown)
        + (" x cheaper x at floor" if cheaper else "")
    )
    for key in KEYS:
        print(
            f"({key}) "
            + " ".join(f"{build[who][key]:8.2f}" for who in shown)
            + (f" {cheaper[key]:9.2f} {at_floor[key]:10.2f}" if cheaper and at_floor else "")
        )
    if cheaper_trace:
        print("build + whole trace at n = 1e3 [us, CPU time]: ours / baseline, x cheaper")
        for key in KEYS:
            print(
                f"({key}) {build['ours+trace'][key]:8.1f} {build['baseline+trace'][key]:8.1f}"
                f" {cheaper_trace[key]:9.2f}"
            )
    print("\nPart 3: G[0,w-1](x > 0.1) end to end, every w = 1 .. T+1 [us]")
    for T, e in short.items():
        line = (
            f"T = {T}: ours {e['ours_us_min']}-{e['ours_us_max']} us, worst spike "
            f"{e['max_spike']} at w = {e['max_spike_w']}"
        )
        if "min_x_sentil" in e:
            line += (
                f"; sentil {e['sentil_us_min']}-{e['sentil_us_max']} us; x sentil: median "
                f"{e['median_x_sentil']}, worst {e['min_x_sentil']} at w = {e['min_x_sentil_w']}"
            )
        print(line)
    if skipped:
        print("skipped: " + "; ".join(skipped))
    print("stlpy times are per-point times x n (it evaluates t = 0 .. n-1-horizon only)")

    def at(n: int, k: str) -> dict[str, float]:
        return {r["formula"]: round(r[k], 3) for r in rows if r["n"] == n and k in r}

    x1, x5 = at(1_000, "x_sentil"), at(100_000, "x_sentil")
    figures = {
        "benchmark": "stl_robustness",
        "runs": args.runs,
        "ours_ms": {str(n): at(n, "ours_ms") for n in sizes},
        "sentil_ms": {str(n): at(n, "sentil_ms") for n in sizes} if sentil else None,
        "x_sentil": {str(n): at(n, "x_sentil") for n in sizes} if sentil else None,
        "sentil_max_abs_diff": max(r["sentil_diff"] for r in rows) if sentil else None,
        "construction_us": build,
        "construction_x_cheaper_than_baseline": cheaper,
        "construction_floor_x_cheaper_than_baseline": at_floor,
        "build_trace_1e3_x_cheaper_than_baseline": cheaper_trace,
        "baseline_checkout": str(args.baseline_checkout) if args.baseline_checkout else None,
        "target_construction_met": all(v >= TARGET_BUILD for v in cheaper.values())
        if cheaper
        else None,
        "short_signals": short,
        "x_rtamt_1e5": at(100_000, "x_rtamt"),
        "target_1e3_met": all(v >= TARGET_1E3 for v in x1.values()) if x1 else None,
        "target_1e5_met": all(v >= TARGET_1E5 for v in x5.values()) if x5 else None,
        "target_short_met": all(e["min_x_sentil"] >= TARGET_SHORT for e in short.values())
        if sentil
        else None,
        "target_spike_met": all(e["max_spike"] <= TARGET_SPIKE for e in short.values()),
        "skipped": skipped,
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
