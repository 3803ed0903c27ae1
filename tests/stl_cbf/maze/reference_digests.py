"""SHA-256 digests of the paper_fig3 campaign's trials: the bit-identity reference, per platform.

``tests/stl_cbf/maze/data/paper_fig3_digests.json`` pins, per trial of
``experiments/configs/paper_fig3.toml``, the digest of every recorded array that the controller
computes (poses, commands, h, rho, ...; not the wall-time fields). ``test_reference_digests.py``
reruns trials through the campaign worker (``experiments.worker.execute_trial``) and compares.

Bit identity is a property of a platform, not of the code alone: the numpy build, the SIMD
kernels it dispatches to on this CPU (``numpy.lib.introspect.opt_func_info``: on an AVX512 CPU,
float64 sin/cos/arctan2/power are SVML kernels that round differently from the C library) and
OpenBLAS's kernels. The fixture therefore holds entries, each with its trials' digests and the
platforms it was verified on (:func:`platform`, keyed on :data:`KEY`); the test compares with
the entry listing this platform and skips where none does. A change that is meant
to alter trajectories (e.g. a simulator fix) regenerates the entry, and the commit says why:

    python -m tests.stl_cbf.maze.reference_digests --write   # this platform's entry, ~4 min
    python -m tests.stl_cbf.maze.reference_digests --check   # compare, exit 1 on a change

``--write`` adds this platform to the entry with the same digests if there is one, else writes
a new entry for it (replacing this platform's old one); other platforms' entries stay.
``--check`` compares with this platform's entry, or without one, reports how many trials agree
with each entry on poses, commands and the other fields.
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import io
import json
import platform as _platform
import sys
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).resolve().parent / "data" / "paper_fig3_digests.json"
CONFIG = "paper_fig3"
#: Pinned one by one: what the issue's bit-identity criterion names.
FIELDS = ("poses", "commands")
#: Pinned together in one digest ("others"): every other field the controller computes, except
#: the wall time ``compute_time`` and ``oa`` (below).
OTHER_FIELDS = (
    "u_nominal",
    "h",
    "path_distance",
    "filter_status",
    "basing",
    "rho",
    "query",
    "rho_active",
    "signal_time",
    "reference",
)


def digest(array: np.ndarray) -> str:
    """sha256 of an array's dtype, shape and bytes (C order), with -0.0 read as +0.0.

    The sign of a zero is not a result: rps maps a zero command to +0 (``np.dot``), the shim's
    vectorised form once gave -0 for the same command, and both drive the robot the same way.
    """
    a = np.ascontiguousarray(array)
    if a.dtype.kind == "f":
        a = a + 0.0  # IEEE 754: -0.0 + 0.0 == +0.0; every other value (NaN included) unchanged
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def tasks():
    """The paper_fig3 campaign's trial tasks (seeds from the campaign seed, as the runner)."""
    from experiments.config import load_config
    from experiments.runner import trial_seeds
    from experiments.worker import TrialTask

    config = load_config(CONFIG)
    seed = config.campaign.seed
    overrides = config.trial.overrides
    return [
        TrialTask(k, *trial_seeds(seed, k), overrides=overrides)
        for k in range(config.campaign.trials)
    ]


def trial_digests(task) -> dict[str, object]:
    """Run one trial through the campaign worker; its steps, goal flag and field digests."""
    from experiments.worker import execute_trial

    outcome = execute_trial(task)
    if not outcome.ok:
        raise RuntimeError(f"trial {task.index} failed: {outcome.error}")
    return record_digests(task, outcome.npz)


def record_digests(task, npz: bytes) -> dict[str, object]:
    """A trial's fixture row from its saved record (the .npz bytes the campaign writes)."""
    with np.load(io.BytesIO(npz), allow_pickle=False) as data:
        meta = json.loads(str(data["metadata"][()]))
        out: dict[str, object] = {
            "index": task.index,
            "env_seed": task.env_seed,
            "steps": int(data["poses"].shape[0]),
            "goal_reached": bool(meta["goal_reached"]),
        }
        digests = {name: digest(data[name]) for name in FIELDS}
        combined = hashlib.sha256()
        for name in OTHER_FIELDS:
            combined.update(digest(data[name]).encode())
        digests["others"] = combined.hexdigest()
        out["digests"] = digests
        # OA is a monitor, not a control input: pinned by its minimum and sum, to 1e-12 m (one
        # evaluation of Eq. (25) may differ in the last bit between
        # math.hypot and the vectorized numpy form)
        out["oa"] = [float(np.min(data["oa"])), float(np.sum(data["oa"]))]
    return out


def same(want: dict | None, got: dict) -> bool:
    """Whether a rerun trial matches its saved entry (digests exactly, OA to 1e-12 m)."""
    if want is None:
        return False
    exact = {k: v for k, v in want.items() if k != "oa"}
    if exact != {k: v for k, v in got.items() if k != "oa"}:
        return False
    return all(
        abs(a - b) <= 1e-12 * max(1.0, abs(a)) for a, b in zip(want["oa"], got["oa"], strict=True)
    )


#: What a platform's bit identity is keyed on (:func:`platform`): the numpy version, numpy's
#: SIMD level and the OpenBLAS kernels (small matrix products round differently with FMA:
#: ``OPENBLAS_CORETYPE=Nehalem`` changes trial 97's poses on a Haswell-kernel machine). The
#: libc it records is for the reader.
KEY = ("numpy", "simd", "openblas_core")


def _simd_found() -> str:
    """numpy's dispatch targets this CPU supports: ``np.show_runtime()``'s "found" list."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)) or "none"


def _openblas_core() -> str:
    """The OpenBLAS kernel family in use (``OPENBLAS_CORETYPE`` overrides it), or "unknown"."""
    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    for path in sorted(libs.glob("libscipy_openblas*.so*")):
        lib = ctypes.CDLL(str(path))
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename"):
            if hasattr(lib, name):
                getter = getattr(lib, name)
                getter.restype = ctypes.c_char_p
                return getter().decode()
    return "unknown"


def platform() -> dict[str, str]:
    """This machine's platform record; bit identity is keyed on its :data:`KEY` fields."""
    libc = " ".join(_platform.libc_ver()).strip()
    return {
        "numpy": np.__version__,
        "simd": _simd_found(),
        "libc": libc or "unknown",
        "openblas_core": _openblas_core(),
    }


def key(record: dict[str, str]) -> dict[str, str]:
    """The fields of a platform record that bit identity is keyed on."""
    return {name: record.get(name) for name in KEY}


def load_fixture() -> dict[str, object]:
    """The saved reference."""
    return json.loads(FIXTURE.read_text(encoding="utf-8"))


def entry_for(fixture: dict[str, object], record: dict[str, str]) -> dict[str, object] | None:
    """The entry verified on the platform ``record`` (same :data:`KEY`), or None."""
    for entry in fixture["entries"]:
        if any(key(p) == key(record) for p in entry["platforms"]):
            return entry
    return None


def how_to_add(record: dict[str, str]) -> str:
    """The sentence that says how to give the platform ``record`` its own entry."""
    return (
        f"no reference digests for this platform {key(record)}: run "
        "`python -m tests.stl_cbf.maze.reference_digests --check` (how many trials agree with "
        "each saved entry), then `--write` to add this platform's entry (or this platform to "
        "an entry with the same digests) and commit it with the --check output"
    )


def agreement(entry: dict[str, object], results: list[dict]) -> dict[str, int]:
    """Per field (steps, each digest), how many of ``results`` agree with ``entry``'s trials."""
    saved = {t["index"]: t for t in entry["trials"]}
    counts = dict.fromkeys(["steps", *FIELDS, "others"], 0)
    for got in results:
        want = saved.get(got["index"])
        if want is None:
            continue
        counts["steps"] += want["steps"] == got["steps"]
        for name in (*FIELDS, "others"):
            counts[name] += want["digests"][name] == got["digests"][name]
    return counts


def _write(fixture: dict[str, object], results: list[dict], record: dict[str, str]) -> str:
    """Put ``results`` into ``fixture`` for the platform ``record``; returns what was done.

    The platform leaves the entry it was listed in; it joins an entry whose trials all agree
    with ``results`` (:func:`same`), else gets a new one. An entry left with no platform is
    dropped unless it is marked ``"keep"`` (a record of a platform that cannot rerun it).
    """
    for entry in fixture["entries"]:
        entry["platforms"] = [p for p in entry["platforms"] if key(p) != key(record)]
    twin = next(
        (
            e
            for e in fixture["entries"]
            if len(e["trials"]) == len(results) and all(map(same, e["trials"], results))
        ),
        None,
    )
    if twin is not None:
        twin["platforms"].append(record)
        done = f"added this platform to entry {twin['label']!r} (the same digests)"
    else:
        label = (
            f"numpy {record['numpy']}, SIMD {record['simd']}, OpenBLAS {record['openblas_core']}"
        )
        fixture["entries"].append({"label": label, "platforms": [record], "trials": results})
        done = f"wrote the entry {label!r}"
    fixture["entries"] = [e for e in fixture["entries"] if e["platforms"] or e.get("keep")]
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    FIXTURE.write_text(json.dumps(fixture, indent=1) + "\n", encoding="utf-8")
    return done


def main(argv: list[str] | None = None) -> int:
    """Regenerate (``--write``) or check (``--check``) this platform's entry; ``--trials N``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="rerun all trials, write the entry")
    mode.add_argument("--check", action="store_true", help="rerun, compare, exit 1 on a change")
    parser.add_argument("--trials", type=int, default=None, help="only the first N (--check)")
    args = parser.parse_args(argv)
    todo = tasks()
    if args.trials is not None:
        if args.write:
            parser.error("--trials is for --check only: the fixture always holds every trial")
        todo = todo[: args.trials]
    record = platform()
    print(f"platform: {record}")
    results = [trial_digests(t) for t in todo]
    fixture = load_fixture()
    if args.write:
        print(f"{_write(fixture, results, record)} in {FIXTURE} ({len(results)} trials)")
        return 0
    entry = entry_for(fixture, record)
    if entry is None:
        for other in fixture["entries"]:
            print(f"entry {other['label']!r}: {agreement(other, results)} of {len(results)}")
        print(how_to_add(record))
        return 1
    saved = {t["index"]: t for t in entry["trials"]}
    bad = [r["index"] for r in results if not same(saved.get(r["index"]), r)]
    print(f"entry {entry['label']!r}: {agreement(entry, results)} of {len(results)} agree")
    print(f"{len(results) - len(bad)}/{len(results)} trials identical; differing: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
