"""Bit identity: the paper_fig3 campaign reproduces the saved per-trial digests of this platform.

The fixture (``data/paper_fig3_digests.json``, written by
``python -m tests.stl_cbf.maze.reference_digests --write``) holds one entry per set of digests,
each listing the platforms (numpy version, numpy's SIMD level) it was verified on: one ulp of a
SIMD kernel can flip a later branch of a trial, so the trajectories are compared on the
platforms an entry names and the test skips elsewhere, saying how to add one. With every
addition on, the trials must give the same poses, commands and every other computed array bit
for bit. Four fast trials always run; all 145 are marked ``slow``.
"""

from __future__ import annotations

import contextlib
import io
import re
import warnings

import numpy as np
import pytest

from tests.stl_cbf.maze import reference_digests as ref

FIXTURE = ref.load_fixture()
PLATFORM = ref.platform()
ENTRY = ref.entry_for(FIXTURE, PLATFORM)
SAVED = {t["index"]: t for t in ENTRY["trials"]} if ENTRY is not None else {}
THIS_PLATFORM = pytest.mark.skipif(ENTRY is None, reason=ref.how_to_add(PLATFORM))
TASKS = ref.tasks()
#: Short trials that exercise the stages (from the trials' ``counts`` metadata): 28 (92 steps),
#: 43 (keep-course twice), 8 (turn-first three times), 97 (an infeasible query, a hold, the
#: obstacles' yield rule, turn-first and keep-course).
FAST = (28, 43, 8, 97)


@pytest.mark.parametrize("entry", FIXTURE["entries"], ids=lambda e: e["label"])
def test_every_entry_covers_the_campaign(entry):
    saved = {t["index"]: t for t in entry["trials"]}
    assert sorted(saved) == list(range(len(TASKS))) == list(range(145))
    assert all(saved[t.index]["env_seed"] == t.env_seed for t in TASKS)


def test_entries_name_their_platforms():
    """Each platform is listed once, with every key field; an entry without one is kept on
    purpose (a record of a platform that cannot rerun it) and says where it came from."""
    keys = [ref.key(p) for e in FIXTURE["entries"] for p in e["platforms"]]
    assert all(None not in k.values() for k in keys)
    assert len({tuple(k.items()) for k in keys}) == len(keys)
    for entry in FIXTURE["entries"]:
        assert entry["platforms"] or (entry.get("keep") and entry.get("recorded_on"))


def test_platform_record_is_what_numpy_reports():
    """The key's SIMD level is np.show_runtime()'s "found" list, the numpy its version."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # show_runtime warns when threadpoolctl is missing
        np.show_runtime()
    found = re.search(r"'found': \[([^\]]*)\]", buffer.getvalue())
    assert found is not None, buffer.getvalue()
    names = re.findall(r"'([^']+)'", found.group(1))
    assert PLATFORM["simd"] == (" ".join(names) or "none")
    assert PLATFORM["numpy"] == np.__version__
    assert set(ref.KEY) <= set(PLATFORM)


def _check(index: int) -> None:
    got = ref.trial_digests(TASKS[index])
    want = SAVED[index]
    assert got["steps"] == want["steps"], f"trial {index}: step count changed"
    for name, value in want["digests"].items():
        assert got["digests"][name] == value, f"trial {index}: {name} changed"
    assert got["goal_reached"] == want["goal_reached"]
    assert ref.same(want, got), f"trial {index}: OA changed by more than 1e-12 m"


@THIS_PLATFORM
@pytest.mark.parametrize("index", FAST)
def test_fast_trials_bit_identical(index):
    _check(index)


@THIS_PLATFORM
@pytest.mark.slow
@pytest.mark.parametrize("index", range(145))
def test_every_trial_bit_identical(index):
    _check(index)


def _row(index: int, poses: str) -> dict:
    return {
        "index": index,
        "env_seed": index,
        "steps": 10,
        "goal_reached": True,
        "digests": {"poses": poses, "commands": "c", "others": "o"},
        "oa": [0.1, 1.0],
    }


def test_write_lists_a_platform_once_and_joins_an_entry_with_the_same_digests(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(ref, "FIXTURE", tmp_path / "digests.json")
    a = {"numpy": "9.9", "simd": "X86_V3", "openblas_core": "Haswell", "libc": "glibc 2.36"}
    b = {**a, "simd": "X86_V3 X86_V4", "openblas_core": "SkylakeX"}
    kept = {"label": "old", "keep": True, "recorded_on": {}, "platforms": [], "trials": []}
    fixture = {"entries": [kept]}
    ref._write(fixture, [_row(0, "p"), _row(1, "q")], a)
    # the same digests on b: one entry for both platforms
    ref._write(fixture, [_row(0, "p"), _row(1, "q")], b)
    assert [len(e["platforms"]) for e in fixture["entries"]] == [0, 2]
    assert ref.entry_for(fixture, b) is fixture["entries"][1]
    # b's trajectories change: b moves to a new entry, a keeps the old one
    ref._write(fixture, [_row(0, "p"), _row(1, "r")], b)
    assert [e["platforms"] for e in fixture["entries"]] == [[], [a], [b]]
    # a changes the same way: a joins b's entry, the entry no platform lists is dropped,
    # the one marked "keep" stays; the file holds what the dict holds
    ref._write(fixture, [_row(0, "p"), _row(1, "r")], a)
    assert [e["platforms"] for e in fixture["entries"]] == [[], [b, a]]
    assert ref.json.loads(ref.FIXTURE.read_text()) == fixture
    assert ref.entry_for(fixture, {**a, "openblas_core": "Nehalem"}) is None
