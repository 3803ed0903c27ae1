"""Sliding kernels for the temporal operators on sampled robustness traces (any window length).

Every kernel takes ``(T,)`` float traces and returns a ``(T,)`` trace; intervals are in SAMPLES
(``a <= b`` non-negative ints, ``b = None`` for infinity). End of signal: windows are truncated
to the signal, ``[t + a, min(t + b, T - 1)]``; a window that holds no sample gives the neutral
element (``+inf`` for min, ``-inf`` for max and until).

- :func:`window_min` / :func:`window_max`: ``out[t] = min/max r[t+a .. t+b]``, one algorithm
  for every window length ``w = b - a + 1`` (see :func:`_forward`): doubling passes for
  ``w <= T/2`` (``ceil(log2 w)`` vectorized calls, ``O(T log w)`` element operations), three
  scans for longer windows (``O(T)``); the costs meet at ``w = T/2``, so the time grows smoothly
  with ``w`` and never jumps at a width.
- A window reaching the end of the signal (``b`` past it, e.g. ``G[0,T-1]``) on a signal
  longer than ``_FILTER_MAX``: one suffix scan, ``op.accumulate`` of the reversed trace.
- Signals up to ``_FILTER_MAX`` (600) samples: G/F windows of ``w >= 2`` by one call of
  scipy's compiled O(n) sliding min/max (:func:`_compiled_filter`; the same samples selected,
  so the same values; a trace holding an exact zero takes the numpy passes, so that the sign
  of a zero is the numpy passes' too). Without scipy, the numpy passes.
- :func:`until`: the inclusive Donzé–Maler until of Lemma 3 (lem:until_conjunction),
  ``out[t] = max_{t' in [t+a, t+b]} min(r2[t'], min_{t'' in [t, t']} r1[t''])``, computed as
  ``min(G[0,a] r1, V(t + a))`` with ``V(s) = max_{k <= b-a} min(r2[s+k], min r1[s..s+k])``.
  ``V`` by doubling (:func:`_until_window`, ~``3 log2(b - a)`` passes; an unbounded window is
  one that reaches the end of the signal), or, when a cost model says it is cheaper (long
  signals, very long windows), as ``min(F[a,b] r2, shift_a(U r1 r2))`` with the unbounded until
  ``U``: for ``t'`` past ``t + b`` the term ``min(r2[t'], min r1[t..t'])`` is dominated by
  ``min(F r2, min r1[t..t+b])`` (Donzé, Ferrère, Maler, CAV 2013).
- :func:`until_unbounded`: the backward recursion ``u[s] = min(r1[s], max(r2[s], u[s+1]))``,
  ``u[T] = -inf``, evaluated as a blocked scan of clamp compositions (each step is the clamp
  ``u -> clip(u, min(r1, r2), r1)``, and clamps compose into clamps), so O(T) work in
  O(sqrt(T)) numpy calls.

Measured (``benchmarks/stl_robustness.py`` sweeps every window length on 200- and 300-sample
signals): no width costs more than twice its neighbours. numpy's ``accumulate`` is a sequential
scan (~4 ns per element), while one doubling pass is a vectorized call, which is why doubling
beats the ``O(T)`` van Herk / Gil-Werman block algorithm up to ``w = T/2``. The few work arrays
of the until kernels are reused between calls (:func:`_scratch`): at 10^5 samples a fresh
array's page faults cost more than the arithmetic done on it.
"""

from __future__ import annotations

import math
import threading

import numpy as np

try:  # the function np.count_nonzero calls, without its Python wrapper (~0.3 us a call)
    from numpy._core.multiarray import count_nonzero as _count_nonzero
except ImportError:  # pragma: no cover - numpy < 2
    _count_nonzero = np.count_nonzero

__all__ = ["until", "until_unbounded", "window_max", "window_min"]

_SHIFT_MAX = 8  # until: windows up to this width use shifted element-wise min/max
_PINGPONG_MIN = 512  # [samples] doubling alternates two arrays from here on (measured faster)


_SCRATCH = threading.local()


def _scratch(slot: int, n: int) -> np.ndarray:
    """A reusable ``(n,)`` work array (per thread, per slot); never returned to callers.

    Fresh arrays of 10^5 floats cost more in page faults than the arithmetic done on them, so
    the few temporaries of the kernels are kept between calls (at most 4 arrays of the longest
    signal seen so far).
    """
    bufs = getattr(_SCRATCH, "bufs", None)
    if bufs is None:
        bufs = _SCRATCH.bufs = [np.empty(0) for _ in range(4)]
    if bufs[slot].shape[0] < n:
        bufs[slot] = np.empty(n)
    return bufs[slot][:n]


def _forward(r: np.ndarray, w: int, op: np.ufunc, out: np.ndarray) -> np.ndarray:
    """``out[i] = op-reduce r[i .. min(i + w - 1, T - 1)]`` for ``w >= 1``; ``out`` is ``(T,)``.

    ``w <= T / 2``: doubling, ``m_{2s}[i] = op(m_s[i], m_s[i + s])`` in place (each pass one
    vectorized call over the signal), then one pass joining two overlapping power-of-two windows:
    ``ceil(log2 w)`` passes. ``w > T / 2``: every full window contains the middle ``[T - w,
    w - 1]``, so ``out[i] = op(S[i], P[i + w - 1])`` with ``S`` the suffix scan of ``r[:T - w]``
    and ``P`` the prefix scan of ``r[T - w:]``, and the truncated windows are the suffix scan of
    ``r[T - w:]``: three scans whose total length falls from ``1.5 T`` to ``T`` as ``w`` grows to
    ``T``. The two costs meet at ``w = T / 2`` (measured), so no window length is a cliff.
    """
    T = r.shape[0]
    m0 = T - w
    if 2 * w <= T:
        shifts = _shifts(w)
        if T < _PINGPONG_MIN or not shifts:
            # in place: numpy copies the overlapping input, cheap at this size
            out[:] = r
            for s in shifts:
                op(out[: T - s], out[s:], out=out[: T - s])
            return out
        # long signals: alternate between out and a kept work array (no copy of the input, no
        # fresh pages), so that the last pass writes into out
        bufs = (out, _scratch(3, T))
        src = r
        for i, s in enumerate(shifts):
            dst = bufs[(len(shifts) - 1 - i) % 2]
            op(src[: T - s], src[s:], out=dst[: T - s])
            dst[T - s :] = src[T - s :]
            src = dst
        return out
    if m0 <= 0:
        op.accumulate(r[::-1], out=out[::-1])
        return out
    tail = out[m0:]
    op.accumulate(r[m0:][::-1], out=tail[::-1])  # truncated windows: suffix scan of r[m0:]
    head = out[:m0]
    op.accumulate(r[:m0][::-1], out=head[::-1])  # S: suffix scan of r[:m0]
    pre = op.accumulate(r[m0 : T - 1])  # P[j] = op r[m0 .. m0 + j]
    op(head, pre[w - 1 - m0 :], out=head)  # window [i, i + w - 1] = S[i] op P[i + w - 1 - m0]
    return out


def _shifts(w: int) -> list[int]:
    """The doubling passes' shifts for a window of ``w`` samples: 1, 2, 4, ... while they double
    the covered width, then the rest (``ceil(log2 w)`` shifts, each ``< w``)."""
    shifts = []
    span = 1
    while 2 * span <= w:
        shifts.append(span)
        span *= 2
    if span < w:
        shifts.append(w - span)
    return shifts


_PLAN_MAX = 4096  # [samples] signals up to this length use kept plans (_doubling_plan)
_PLANS_KEPT = 32  # plans kept per thread (each holds two arrays of n + w floats)
_PLANS = threading.local()


def _kept(key: tuple, build) -> tuple:
    """The plan kept under ``key`` for this thread, built by ``build()`` on first use (at most
    ``_PLANS_KEPT`` plans are kept: the cache is emptied when full)."""
    plans = getattr(_PLANS, "plans", None)
    if plans is None:
        plans = _PLANS.plans = {}
    plan = plans.get(key)
    if plan is None:
        plan = build()
        if len(plans) >= _PLANS_KEPT:
            plans.clear()
        plans[key] = plan
    return plan


def _doubling_plan(n: int, w: int, op: np.ufunc, neutral: float) -> tuple:
    """The doubling passes of :func:`_forward` for ``(n, w)``, with their arrays and views made
    once (per thread) and kept: ``(head, passes, last)``.

    Two work arrays of ``n + w`` entries whose tails hold the neutral element, so that a pass
    is one call, ``dst[:n] = op(src[:n], src[s : s + n])``: the entries past the signal end are
    neutral, which is the truncated window's rule (``op(v, neutral) = v`` exactly). ``head`` is
    where the input goes, ``passes`` all but the last pass as ``(src, shifted src, (dst,))`` views,
    ``last`` the last pass's two inputs (it writes into the caller's output), or ``None`` for
    ``w = 1``. At a few hundred samples a numpy call costs ~0.3 us with ready views and
    ~0.6 us with the slices made at each call, which is most of the evaluation.
    """

    def build() -> tuple:
        bufs = (np.full(n + w, neutral), np.full(n + w, neutral))
        passes = []
        src = 0
        for s in _shifts(w):
            # the output as a 1-tuple: numpy parses out=(z,) ~40 ns faster than out=z
            passes.append((bufs[src][:n], bufs[src][s : s + n], (bufs[1 - src][:n],)))
            src = 1 - src
        last = passes.pop()[:2] if passes else None
        return (bufs[0][:n], tuple(passes), last)

    return _kept((n, w, op), build)


_FILTER_MAX = 600  # [samples] windows on signals up to this length use the compiled filter
_FILTER: list = []  # [kernel or None], filled on first use (importing scipy.ndimage costs ~0.5 s)


def _compiled_filter():
    """scipy's compiled O(n) sliding min/max (``scipy.ndimage``'s MINLIST kernel), or ``None``.

    ``min_or_max_filter1d`` is the kernel behind ``scipy.ndimage.minimum_filter1d`` and
    ``maximum_filter1d``, whose argument handling alone costs ~10 us, more than the whole
    window on a few hundred samples; it is called here with the arguments those functions
    pass (a 1-D float input, a float output of the same length, axis 0, mode ``constant``
    (code 4) with the neutral element as ``cval``, ``origin = -(w // 2)`` so that output ``i``
    covers ``r[i .. i + w - 1]``). It is checked once against the numpy passes (below), also
    written over its own input, in place and shifted (the kernel copies its input line into a
    buffer first); if
    scipy is missing, the name moved, or the check fails, ``None`` (the numpy passes run).
    """
    if not _FILTER:
        kernel = None
        try:
            from scipy.ndimage import _nd_image

            candidate = _nd_image.min_or_max_filter1d
            r = np.array([3.0, -1.0, 2.0, 5.0, -4.0, 0.5, 1.0, 7.0])
            for w in (2, 3, 4, 7, 8):
                for minimum, op, neutral in ((1, np.minimum, math.inf), (0, np.maximum, -math.inf)):
                    got = np.empty(r.shape[0])
                    candidate(r, w, 0, got, 4, neutral, -(w // 2), minimum)
                    ref = np.empty(r.shape[0])
                    _forward(r, w, op, ref)
                    same = r.copy()  # written over its own input, also shifted (G[a,b])
                    candidate(same, w, 0, same, 4, neutral, -(w // 2), minimum)
                    shifted = np.concatenate((r[:1], r))
                    candidate(shifted[1:], w, 0, shifted[:-1], 4, neutral, -(w // 2), minimum)
                    if (
                        not got.tobytes()
                        == ref.tobytes()
                        == same.tobytes()
                        == shifted[:-1].tobytes()
                    ):
                        raise ValueError("scipy's min_or_max_filter1d disagrees")
            kernel = candidate
        except Exception:  # any failure means: use the numpy passes
            kernel = None
        _FILTER.append(kernel)
    return _FILTER[0]


def _window(
    r: np.ndarray, a: int, b: int | None, op: np.ufunc, neutral: float, fresh: bool = False
) -> np.ndarray:
    """G/F window of ``r`` over ``[t + a, t + b]`` (see :func:`window_min`); ``fresh``: ``r`` is
    the caller's own work array, which the result may overwrite (a formula node's operand
    trace), so that no output array is made."""
    T = r.shape[0]
    if a >= T:
        out = r if fresh else np.empty(T)
        out.fill(neutral)
        return out
    n = T - a
    w = T if b is None else b - a + 1
    if w >= n and n > _FILTER_MAX:
        # every window runs to the end of the signal: the suffix scan of r[a:], one call (the
        # plain path's own operation, _forward with m0 <= 0); numpy buffers the overlap when
        # the scan writes over its input. Not on short signals, where the compiled filter below
        # is as fast and, unlike accumulate's code path, warm when windows of several lengths
        # are evaluated in turn (measured: a first accumulate after other work costs ~15 us)
        # Written over r, numpy first copies the overlapping input; into a new array up to
        # _PLAN_MAX samples (measured ~5% faster at 1000; at 10^5 the new array's page faults
        # cost more than the copy)
        out = r if fresh and n > _PLAN_MAX else np.empty(T)
        if a:
            op.accumulate(r[a:][::-1], out=out[:n][::-1])
            out[n:] = neutral
        else:  # the same scan without the two views of the whole trace (~0.1 us each)
            op.accumulate(r[::-1], out=out[::-1])
        return out
    if w >= 2 and n <= _FILTER_MAX and _count_nonzero(r) == T:
        # Short signals: one compiled O(n) call instead of ~log2(w) numpy calls or a scan. The
        # result is the same selection of samples; only a window holding both +0.0 and -0.0
        # could pick the other zero than the numpy passes, so a trace with a zero (rare: an
        # exact zero of a predicate) takes the numpy passes, and the result is the same to the
        # bit. The kernel copies its input line into its own buffer first, so it may write
        # over its input (checked in _compiled_filter).
        kernel = _FILTER[0] if _FILTER else _compiled_filter()
        if kernel is not None:
            out = r if fresh else np.empty(T)
            dst = out if a == 0 else out[:n]
            if w > n:
                w = n
            kernel(r[a:] if a else r, w, 0, dst, 4, neutral, -(w // 2), op is np.minimum)
            if a:
                out[n:] = neutral
            return out
    out = r if fresh and n <= _PLAN_MAX else np.empty(T)  # the plans copy r before writing
    if 2 * w <= n and n <= _PLAN_MAX:
        # the doubling passes of _forward, on kept arrays and views (same pairs, same values)
        plans = getattr(_PLANS, "plans", None)  # _kept's lookup first, without its call
        plan = None if plans is None else plans.get((n, w, op))
        head, passes, last = plan if plan is not None else _doubling_plan(n, w, op, neutral)
        dst = out if a == 0 else out[:n]
        if last is None:
            dst[...] = r[a:] if a else r
        else:
            head[...] = r[a:] if a else r
            for x, y, z in passes:
                op(x, y, out=z)
            op(last[0], last[1], out=dst)
        if a:
            out[n:] = neutral
        return out
    if n <= _PLAN_MAX and w < n:
        # the three scans of _forward on kept arrays and views (same scans, same values)
        G, OUT, ops = _scan_plan(n, w, op)
        G[...] = r[a:] if a else r
        for kind, x, y, z in ops:
            if kind is None:
                op.accumulate(x, out=z)
            else:
                op(x, y, out=z)
        if a:
            out[:n] = OUT
            out[n:] = neutral
        else:
            out[...] = OUT
        return out
    _forward(r[a:], w, op, out[:n])
    out[n:] = neutral
    return out


def _scan_plan(n: int, w: int, op: np.ufunc) -> tuple:
    """The three scans of :func:`_forward` for ``n / 2 < w < n``, on kept arrays: ``(G, OUT,
    ops)``; the caller copies the input into ``G``, runs ``ops`` (``(None, x, _, out)`` is
    ``op.accumulate(x, out=out)``, else ``op(x, y, out=out)``) and reads ``OUT``."""

    def build() -> tuple:
        G, OUT, PRE = np.empty(n), np.empty(n), np.empty(n)
        m0 = n - w
        tail, head = OUT[m0:], OUT[:m0]
        pre = PRE[: n - 1 - m0]
        ops = (
            (None, G[m0:][::-1], None, tail[::-1]),  # truncated windows: suffix scan of r[m0:]
            (None, G[:m0][::-1], None, head[::-1]),  # S: suffix scan of r[:m0]
            (None, G[m0 : n - 1], None, pre),  # P[j] = op r[m0 .. m0 + j]
            (op, head, pre[w - 1 - m0 :], head),  # window [i, i + w - 1] = S[i] op P[i+w-1-m0]
        )
        return (G, OUT, ops)

    return _kept(("scan", n, w, op), build)


def doubling_plan(n: int, w: int, op: np.ufunc, neutral: float) -> tuple | None:
    """The kept doubling plan ``(head, passes, last)`` that :func:`_window` would run for a
    ``[0, w - 1]`` window on ``n`` samples, or ``None`` if it would run another path.

    For a caller that writes the operand's trace straight into ``head`` (a formula node whose
    child can write its result into a given array, see ``Formula._into``): then the passes
    ``op(x, y, out=z)`` and the last one, ``op(*last, out=dst)``, give the window into ``dst``
    with the same operations as :func:`_window` (same values, to the bit), without the copy of
    the operand into ``head``. Only where the result cannot depend on the data: signals longer
    than ``_FILTER_MAX`` (shorter ones may take the compiled filter, chosen from the samples).
    """
    if _FILTER_MAX < n <= _PLAN_MAX and w >= 2 and 2 * w <= n:
        plans = getattr(_PLANS, "plans", None)
        plan = None if plans is None else plans.get((n, w, op))
        return plan if plan is not None else _doubling_plan(n, w, op, neutral)
    return None


def suffix_input(n: int) -> np.ndarray | None:
    """A kept ``(n,)`` array (per thread) for the operand of a window that reaches the end of
    an ``n``-sample signal, where :func:`_window` runs one suffix scan into a new array
    (``_FILTER_MAX < n <= _PLAN_MAX``), else ``None``; see :func:`doubling_plan`."""
    if _FILTER_MAX < n <= _PLAN_MAX:
        plans = getattr(_PLANS, "plans", None)
        kept = None if plans is None else plans.get(("suffix", n))
        if kept is None:
            kept = _kept(("suffix", n), lambda: (np.empty(n),))
        return kept[0]
    return None


def window_min(r: np.ndarray, a: int, b: int | None) -> np.ndarray:
    """``out[t] = min r[t+a .. min(t+b, T-1)]`` (``+inf`` if ``t + a > T - 1``); G[a,b].

    Args:
        r: ``(T,)`` robustness trace of the operand.
        a: window start [samples], ``>= 0``.
        b: window end [samples], ``>= a``, or ``None`` for infinity.

    Returns:
        ``(T,)`` trace.
    """
    return _window(np.asarray(r, dtype=float), a, b, np.minimum, math.inf)


def window_max(r: np.ndarray, a: int, b: int | None) -> np.ndarray:
    """``out[t] = max r[t+a .. min(t+b, T-1)]`` (``-inf`` if ``t + a > T - 1``); F[a,b].

    Args:
        r: ``(T,)`` robustness trace of the operand.
        a: window start [samples], ``>= 0``.
        b: window end [samples], ``>= a``, or ``None`` for infinity.

    Returns:
        ``(T,)`` trace.
    """
    return _window(np.asarray(r, dtype=float), a, b, np.maximum, -math.inf)


def until_unbounded(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Unbounded inclusive until from each sample: ``max_{t' >= s} min(r2[t'], min r1[s..t'])``.

    Args:
        r1: ``(T,)`` trace of the left operand (must hold on ``[s, t']``).
        r2: ``(T,)`` trace of the right operand (must hold at ``t'``).

    Returns:
        ``(T,)`` trace; equals the backward recursion ``u[s] = min(r1[s], max(r2[s], u[s+1]))``
        with ``u[T] = -inf``.
    """
    r1 = np.asarray(r1, dtype=float)
    r2 = np.asarray(r2, dtype=float)
    T = r1.shape[0]
    if T == 0:
        return np.empty(0)
    B = max(1, math.isqrt(T))
    nb = -(-T // B)
    full = T // B
    # Step s is the clamp u -> clip(u, lo[s], hi[s]) with lo = min(r1, r2), hi = r1. Layout
    # (B, nb): row j = position j of every block; padding steps are the identity clamp.
    LO = _scratch(0, nb * B).reshape(B, nb)
    HI = _scratch(1, nb * B).reshape(B, nb)
    lo_t, hi_t = LO.T, HI.T  # (nb, B) views: row = block
    np.minimum(r1[: full * B].reshape(full, B), r2[: full * B].reshape(full, B), out=lo_t[:full])
    hi_t[:full] = r1[: full * B].reshape(full, B)
    if full < nb:
        rem = T - full * B
        np.minimum(r1[full * B :], r2[full * B :], out=lo_t[full, :rem])
        hi_t[full, :rem] = r1[full * B :]
        lo_t[full, rem:] = -math.inf
        hi_t[full, rem:] = math.inf
    # Suffix compositions inside every block at once, F_j = f_j o F_{j+1}, as clamps [LO_j, HI_j]:
    # LO_j = clip(LO_{j+1}, lo_j, hi_j) and HI_j = max(min(HI_{j+1}, hi_j), LO_j) (equal to
    # clip(HI_{j+1}, lo_j, hi_j) because LO_{j+1} <= HI_{j+1}).
    tmp = np.empty(nb)
    for j in range(B - 2, -1, -1):
        np.minimum(LO[j + 1], HI[j], out=tmp)
        np.maximum(tmp, LO[j], out=LO[j])
        np.minimum(HI[j + 1], HI[j], out=HI[j])
        np.maximum(HI[j], LO[j], out=HI[j])
    # Value entering each block from the right: u at the first sample of the next block.
    lo0 = LO[0].tolist()
    hi0 = HI[0].tolist()
    enter = [-math.inf] * nb
    u_next = -math.inf
    for blk in range(nb - 1, -1, -1):
        enter[blk] = u_next
        u_next = min(max(u_next, lo0[blk]), hi0[blk])
    np.maximum(LO, np.asarray(enter)[None, :], out=LO)
    np.minimum(LO, HI, out=LO)
    out = np.empty(T)
    out[: full * B].reshape(full, B)[...] = lo_t[:full]
    if full < nb:
        out[full * B :] = lo_t[full, : T - full * B]
    return out


def _short_until_is_cheaper(n: int, L: int) -> bool:
    """Cost model [numpy calls, each ~1 us + 0.4 ns per element] of the two bounded untils."""
    call = 1.0 + 0.0004 * n
    short = (3 * L.bit_length() + 4) * call  # _until_window
    B = max(1, math.isqrt(n))
    long = 4 * B * (1.0 + 0.0004 * B) + (L.bit_length() + 8) * call  # blocked scan + F window
    return short <= long


def _until_window_ops(
    r1: np.ndarray,
    r2: np.ndarray,
    L: int,
    u: np.ndarray,
    M: np.ndarray,
    tmp: np.ndarray,
    m_q: np.ndarray,
) -> list[tuple]:
    """The passes of :func:`_until_window` as ``(op, x, y, out)`` on views of the given arrays
    (``op`` ``None``: copy ``x`` into ``out``); run by :func:`_run_ops`."""
    n = r1.shape[0]
    mn, mx = np.minimum, np.maximum
    ops: list[tuple] = [(mn, r1, r2, u)]  # U_1
    if L == 1:
        return ops
    top = 1 << (L.bit_length() - 1)
    rem = L - top
    q = 1 << (rem.bit_length() - 1) if rem else 0
    ops.append((None, r1, None, M))  # M_1
    span = 1
    while True:
        if span == q:
            ops.append((None, M, None, m_q))
        if span == top:
            break
        m = n - span
        if m > 0:
            ops.append((mn, M[:m], u[span:], tmp[:m]))
            ops.append((mx, u[:m], tmp[:m], u[:m]))
            ops.append((mn, M[:m], M[span:], M[:m]))
        span *= 2
    if rem:
        m = n - rem
        if m > 0:
            if rem > q:  # M_rem[s] = min(M_Q[s], M_Q[s + rem - q]), truncated at the end
                d = rem - q
                ops.append((mn, m_q[: n - d], m_q[d:], m_q[: n - d]))
            ops.append((mn, m_q[:m], u[rem:], tmp[:m]))
            ops.append((mx, u[:m], tmp[:m], u[:m]))
    return ops


def _run_ops(ops: list[tuple] | tuple) -> None:
    for op, x, y, z in ops:
        if op is None:
            z[...] = x
        else:
            op(x, y, out=z)


def _until_window(r1: np.ndarray, r2: np.ndarray, L: int, u: np.ndarray) -> np.ndarray:
    """``u[s] = max_{k < L} min(r2[s+k], min r1[s..s+k])`` (truncated at the end), by doubling.

    With ``U_P`` that quantity for windows of ``P`` samples and ``M_P[s] = min r1[s..s+P-1]``:
    ``U_2P[s] = max(U_P[s], min(M_P[s], U_P[s+P]))`` (the second half must hold ``phi`` on the
    whole first half), and for ``L = P + rem`` with ``rem < P`` two overlapping halves suffice,
    ``U_L[s] = max(U_P[s], min(M_rem[s], U_P[s+rem]))`` (``max`` does not mind the overlap;
    ``M_rem`` joins two overlapping power-of-two minima). About ``3 log2 L`` passes.

    Args:
        r1, r2: ``(n,)`` traces from the window start on.
        L: window length in samples, ``>= 1``.
        u: ``(n,)`` output.
    """
    n = r1.shape[0]
    _run_ops(_until_window_ops(r1, r2, L, u, _scratch(0, n), _scratch(1, n), _scratch(2, n)))
    return u


def _until_plan(T: int, a: int, L: int) -> tuple:
    """Kept arrays and passes of a short bounded until on ``T`` samples (``_short_until`` case,
    ``T <= _PLAN_MAX``): ``(R1, R2, U, ops)``; the caller copies the operands into ``R1``,
    ``R2``, runs ``ops`` and reads ``U`` (``n = T - a`` entries). The same passes as
    :func:`_until_window` and :func:`until`'s ``G[0,a]`` part, in the same order."""

    def build() -> tuple:
        n = T - a
        R1, R2 = np.empty(T), np.empty(T)
        U, M, tmp, m_q, run = (np.empty(n) for _ in range(5))
        ops = _until_window_ops(R1[a:], R2[a:], L, U, M, tmp, m_q)
        if a > 0:
            if a + 1 <= _SHIFT_MAX:
                ops.append((None, R1[:n], None, run))
                for j in range(1, a + 1):
                    ops.append((np.minimum, run, R1[j : j + n], run))
                ops.append((np.minimum, U, run, U))
            else:
                ops.append(("G", a, n, U))
        return (R1, R2, U, tuple(ops))

    return _kept(("until", T, a, L), build)


def until(r1: np.ndarray, r2: np.ndarray, a: int, b: int | None) -> np.ndarray:
    """Inclusive Donzé–Maler until on samples, ``phi U[a,b] psi`` (lem:until_conjunction).

    ``out[t] = max_{t' in [t+a, min(t+b, T-1)]} min(r2[t'], min_{t'' in [t, t']} r1[t''])``,
    ``-inf`` when ``t + a > T - 1``.

    Args:
        r1: ``(T,)`` trace of ``phi``.
        r2: ``(T,)`` trace of ``psi``.
        a: window start [samples], ``>= 0``.
        b: window end [samples], ``>= a``, or ``None`` for infinity.

    Returns:
        ``(T,)`` trace.
    """
    r1 = np.asarray(r1, dtype=float)
    r2 = np.asarray(r2, dtype=float)
    T = r1.shape[0]
    out = np.empty(T)
    if a >= T:
        out.fill(-math.inf)
        return out
    n = T - a  # samples t with t + a <= T - 1; the rest have no t' left
    out[n:] = -math.inf
    u = out[:n]
    w = None if b is None else b - a
    L = n if w is None else min(w + 1, n)  # window length; unbounded = to the end of the signal
    if _short_until_is_cheaper(n, L):
        if T <= _PLAN_MAX:
            R1, R2, U, ops = _until_plan(T, a, L)
            R1[...] = r1
            R2[...] = r2
            for op, x, y, z in ops:
                if op is None:
                    z[...] = x
                elif op == "G":  # G[0,a] r1 for a long a: the window kernel
                    np.minimum(z, window_min(r1, 0, x)[:y], out=z)
                else:
                    op(x, y, out=z)
            u[...] = U
            return out
        _until_window(r1[a:], r2[a:], L, u)
    else:
        u[:] = until_unbounded(r1[a:], r2[a:])
        if w is not None:
            np.minimum(u, window_max(r2[a:], 0, w), out=u)
    run = _scratch(0, n)
    if a > 0:
        # G[0,a] r1 at t < n: min r1[t .. t+a], always inside the signal.
        if a + 1 <= _SHIFT_MAX:
            run[:] = r1[:n]
            for j in range(1, a + 1):
                np.minimum(run, r1[j : j + n], out=run)
            np.minimum(u, run, out=u)
        else:
            np.minimum(u, window_min(r1, 0, a)[:n], out=u)
    return out
