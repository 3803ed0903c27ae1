"""Atomic writes (a failing writer leaves nothing) and the progress bar's text and ETA."""

from __future__ import annotations

import io

import pytest

from experiments.progress import ProgressBar, format_duration
from experiments.storage import (
    atomic_write_json,
    atomic_write_text,
    atomic_write_with,
    remove_stale_temporaries,
)


def test_atomic_write_replaces_whole_file(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "first")
    atomic_write_text(target, "second")
    assert target.read_text() == "second"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_writer_that_dies_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "r.npz"
    atomic_write_text(target, "complete")

    def dies(handle):
        handle.write(b"half")
        raise KeyboardInterrupt  # e.g. Ctrl-C in the middle of np.savez

    with pytest.raises(KeyboardInterrupt):
        atomic_write_with(target, dies)
    assert target.read_text() == "complete"
    assert [p.name for p in tmp_path.iterdir()] == ["r.npz"]


def test_stale_temporaries_are_removed(tmp_path):
    (tmp_path / ".tmp-abc.npz").write_bytes(b"half")
    atomic_write_json(tmp_path / "ok.json", {"b": 1, "a": [1, 2]})
    assert remove_stale_temporaries(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.json"]
    # Deterministic bytes: sorted keys, indented.
    assert (tmp_path / "ok.json").read_text() == '{\n  "a": [\n    1,\n    2\n  ],\n  "b": 1\n}\n'


@pytest.mark.parametrize(
    ("seconds", "text"),
    [(0, "0s"), (59.4, "59s"), (75.3, "1m15s"), (3600, "1h00m"), (float("nan"), "?"), (-1, "?")],
)
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_progress_counts_failures_and_estimates_eta_from_this_session():
    clock, out = FakeClock(), io.StringIO()
    bar = ProgressBar(
        10, already_done=2, already_failed=1, stream=out, label="c", width=10, clock=clock
    )
    assert "2/10 (2 resumed)" in bar.text() and "failures 1" in bar.text() and "ETA ?" in bar.text()
    clock.now += 4.0
    bar.update()
    bar.update(failed=True)  # 2 trials in 4 s this session -> 2 s each, 6 left -> ETA 12 s
    assert bar.done == 4 and bar.failed == 2
    assert bar.eta() == pytest.approx(12.0)
    assert "[####......] 4/10" in bar.text() and "ETA 12s" in bar.text()


def test_progress_on_a_pipe_prints_one_line_per_tenth():
    out = io.StringIO()  # not a TTY
    bar = ProgressBar(20, stream=out, clock=FakeClock())
    for _ in range(20):
        bar.update()
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 11  # 0/20, then every 2 trials (a tenth) up to 20/20
    assert lines[-1].startswith("trials [") and " 20/20 " in lines[-1]


def test_atomic_files_get_the_usual_permissions(tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "p.txt", "x")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644  # 0666 & ~022, not mkstemp's 0600
