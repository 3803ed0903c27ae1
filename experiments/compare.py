"""Bit-for-bit comparison of trial results, leaving out what is wall-clock timing.

A TrialRecord holds two timing quantities that differ between any two runs of the same trial:
the per-step ``compute_time`` and ``metadata["wall_time"]``. Everything else (poses, commands,
h, OA, rho, ..., the rest of the metadata) is a result, and must be bit-identical for the same
campaign seed and trial index, whatever the worker count or interruptions.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

#: Per-step fields that are wall-clock timings, not results.
TIMING_FIELDS = ("compute_time",)
#: Metadata keys that are wall-clock timings, not results.
TIMING_METADATA = ("wall_time",)


def result_arrays(record) -> dict[str, np.ndarray]:
    """The result arrays of a record (every per-step field except the timings), by name."""
    from stl_cbf.maze.record import STEP_FIELDS

    return {
        name: np.asarray(getattr(record, name)) for name in STEP_FIELDS if name not in TIMING_FIELDS
    }


def result_metadata(record) -> dict:
    """The record's metadata without the timing keys."""
    return {k: v for k, v in record.metadata.items() if k not in TIMING_METADATA}


def result_digest(record) -> str:
    """SHA-256 of a record's results: every result array's name, dtype, shape and raw bytes, then
    the metadata JSON (sorted keys). Equal digests <=> bit-identical results."""
    digest = hashlib.sha256()
    for name, array in result_arrays(record).items():
        array = np.ascontiguousarray(array)
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    digest.update(json.dumps(result_metadata(record), sort_keys=True, allow_nan=True).encode())
    return digest.hexdigest()


def differences(a, b) -> list[str]:
    """Human-readable list of the result fields in which two records differ (empty if identical)."""
    out = []
    arrays_a, arrays_b = result_arrays(a), result_arrays(b)
    for name, x in arrays_a.items():
        y = arrays_b[name]
        if x.dtype != y.dtype or x.shape != y.shape:
            out.append(f"{name}: {x.dtype}{x.shape} vs {y.dtype}{y.shape}")
        elif x.tobytes() != y.tobytes():
            out.append(f"{name}: values differ")
    meta_a, meta_b = result_metadata(a), result_metadata(b)
    for key in sorted(set(meta_a) | set(meta_b)):
        if json.dumps(meta_a.get(key), sort_keys=True) != json.dumps(
            meta_b.get(key), sort_keys=True
        ):
            out.append(f"metadata[{key!r}] differs")
    return out
