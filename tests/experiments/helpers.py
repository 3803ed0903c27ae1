"""Shared settings of the experiments tests: the quick config with very short trials."""

from __future__ import annotations

from pathlib import Path

from experiments.config import load_config

ROOT = Path(__file__).resolve().parents[2]
TRIALS = 4
# Very short trials keep the suite fast; the pipeline is the same as paper_fig3's.
QUICK = ["trial.duration=1.0", f"campaign.trials={TRIALS}"]


def quick_config(*extra: str):
    """The shipped quick config with the test overrides (and ``extra`` ones) applied."""
    return load_config("quick", [*QUICK, *extra])


class SignalOnceThenRun:
    """Pool function for the worker-fault tests: the first call for trial 1 sends ``signum`` to
    its own process (SIGKILL: a dying worker; SIGSTOP: a hung one that never answers) after
    leaving the marker file; every other call runs the real trial.

    Args:
        marker: File created just before the signal (so it happens once); holds the pid.
        signum: The signal.
    """

    def __init__(self, marker: Path, signum: int) -> None:
        self.marker = Path(marker)
        self.signum = signum

    def __call__(self, task):
        import os

        from experiments.worker import execute_trial

        if task.index == 1 and not self.marker.exists():
            self.marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), self.signum)
        return execute_trial(task)


class AlwaysDieOn:
    """Pool function: trial ``index`` SIGKILLs its worker every time; the others run for real."""

    def __init__(self, index: int) -> None:
        self.index = index

    def __call__(self, task):
        import os
        import signal

        from experiments.worker import execute_trial

        if task.index == self.index:
            os.kill(os.getpid(), signal.SIGKILL)
        return execute_trial(task)


class HangOnceOnDask:
    """Dask trial function for the worker-overrun tests: the first time trial 1 gets its turn
    (after ``announce_start``, i.e. inside the trial), it hangs where its worker cannot stop it:
    ``"sigstop"`` stops the whole worker process, ``"c-call"`` sleeps in one long C call
    (``time.sleep``: no bytecode boundary for the worker's asynchronous deadline exception).
    Every other call runs the real trial.

    Args:
        marker: File created when the hang starts (so it happens once); holds the pid.
        how: ``"sigstop"`` or ``"c-call"``.
    """

    def __init__(self, marker: Path, how: str) -> None:
        self.marker = Path(marker)
        self.how = how

    def __call__(self, task):
        import os
        import signal
        import time

        import stl_cbf.maze.trial as trial_module
        from experiments.worker import execute_trial

        if task.index != 1 or self.marker.exists():
            return execute_trial(task)
        real = trial_module.run_trial

        def hang(params, bindings, **kw):
            trial_module.run_trial = real
            self.marker.write_text(str(os.getpid()))
            time.sleep(1.0)  # the worker's start event reaches the scheduler
            if self.how == "sigstop":
                os.kill(os.getpid(), signal.SIGSTOP)
            time.sleep(3600)
            raise AssertionError("the hung trial was not stopped")

        trial_module.run_trial = hang
        return execute_trial(task)
