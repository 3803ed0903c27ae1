"""``python -m rps_shim run SCRIPT.py [--headless] [--seed N] [--hardware-like] [-- ARGS...]``.

Runs a Robotarium script unchanged against the shim: ``import rps...`` resolves to ``rps_shim``
(``install_rps_alias``), the script runs as ``__main__`` with ``sys.argv = [SCRIPT, *ARGS]`` and
its own directory first on ``sys.path``; a script inside an ``rps`` package tree (rps's own
``examples/``) may import its siblings as ``rps.examples.<...>``.

``--headless``: matplotlib's Agg backend without idle redraws (``rps_shim._headless_backend``:
``draw_idle()`` does nothing, ``draw()`` and ``savefig`` render) and ``sim_in_real_time=False``
for every Robotarium the script builds; a Robotarium asked for ``show_figure=True`` still gets
its figure objects (``_fig``, ``_axes_handle``, robot patches), so scripts that draw on them run.
``--seed N`` seeds as rps's users seed rps (``np.random.seed(N)``; ``random.seed(N)``): the shim
draws from ``rps_shim.seed_like_rps(N)`` (rps's two streams, consumed in rps's order), and the
script's own ``np.random``/``random`` draws are seeded with N too, so the run is repeatable bit for
bit, and a script that skips the initialization phase and draws nothing itself (the
distance-sensor example) gets rps's very noise at the same seed. ``--shim-seed N`` seeds the
shim's own generator instead (``rps_shim.seed(N)``, what main.py's trials and the campaigns draw
from).

``RPS_SHIM_MAX_STEPS=K`` (environment) stops the script after K experiment steps of any one
Robotarium (initialization steps are not counted): the runner then prints that Robotarium's
``debug()`` report and a note on stderr, and exits 0. For smoke tests of long scripts.
``--hardware-like`` (and ``--hw KEY=VALUE`` overrides) turns on the shim's hardware-like mode for
every Robotarium the script builds (all its logic in ``rps_shim/hardware_like.py``;
docs/hardware_like.md).
"""

from __future__ import annotations

import argparse
import os
import random
import runpy
import sys

import numpy as np

from rps_shim._alias import add_fallback_root, install_rps_alias, rps_folder_of
from rps_shim._config import HEADLESS_ENV, KEEP_FIGURES, set_headless
from rps_shim._rng import seed, seed_like_rps
from rps_shim.hardware_like import add_arguments as _add_hardware_like_arguments
from rps_shim.hardware_like import enable as _enable_hardware_like
from rps_shim.hardware_like import params_from_arguments as _hardware_like_params

MAX_STEPS_ENV = "RPS_SHIM_MAX_STEPS"


class StepLimitReached(BaseException):
    """Raised by ``step()`` once a Robotarium has taken ``RPS_SHIM_MAX_STEPS`` experiment steps
    (a BaseException, so a script's own ``except Exception`` does not swallow it)."""

    def __init__(self, robotarium, steps: int) -> None:
        super().__init__(f"stopped after {steps} experiment steps ({MAX_STEPS_ENV}={steps})")
        self.robotarium = robotarium


def _max_steps() -> int | None:
    raw = os.environ.get(MAX_STEPS_ENV, "").strip()
    if not raw:
        return None
    if not raw.isdigit() or int(raw) < 1:
        raise ValueError(f"{MAX_STEPS_ENV} must be a positive integer, got {raw!r}")
    return int(raw)


def _limit_steps(limit: int):
    """Make every shim Robotarium raise ``StepLimitReached`` after ``limit`` experiment steps;
    returns the function that undoes it."""
    from rps_shim.robotarium import Robotarium

    original = Robotarium.step

    def step(self):
        original(self)
        if not self.initializing:
            self._runner_steps = getattr(self, "_runner_steps", 0) + 1
            if self._runner_steps >= limit:
                raise StepLimitReached(self, limit)

    Robotarium.step = step
    return lambda: setattr(Robotarium, "step", original)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rps_shim run",
        description="Run a Robotarium (rps 2.1.0) script against the local shim.",
    )
    parser.add_argument("script", help="path of the Robotarium script (e.g. main.py)")
    parser.add_argument(
        "--headless",
        action="store_true",
        help="no real-time pacing and no rendering (Agg backend; figure objects are kept)",
    )
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed rps's streams as np.random.seed(N) and random.seed(N) would",
    )
    seeds.add_argument(
        "--shim-seed",
        type=int,
        default=None,
        metavar="N",
        help="rps_shim.seed(N) instead: the shim's own generator (as main.py and campaigns)",
    )
    _add_hardware_like_arguments(parser)  # --hardware-like, --hw KEY=VALUE (hardware_like.py)
    parser.epilog = "Arguments after a lone -- are passed to the script as sys.argv[1:]."
    return parser


def split_script_args(argv: list[str] | None) -> tuple[list[str], list[str]]:
    """``(own arguments, script arguments)``: ``argv`` (default ``sys.argv[1:]``) cut at the
    first lone ``--``; the script's part is empty without one."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        return argv, []
    cut = argv.index("--")
    return argv[:cut], argv[cut + 1 :]


def main(argv: list[str] | None = None) -> int:
    """Run the script; returns 0, its SystemExit code, or 2 for bad arguments (an uncaught
    exception in the script propagates, with its traceback)."""
    argv, script_args = split_script_args(argv)
    args = _parser().parse_args(argv)
    script = os.path.abspath(args.script)
    if not os.path.isfile(script):
        what = "is a folder, not a script" if os.path.isdir(script) else "no such script"
        print(f"rps_shim run: {args.script!r}: {what}; give the .py file", file=sys.stderr)
        return 2
    if args.seed is not None:
        if args.seed < 0:
            print(f"rps_shim run: --seed must be >= 0, got {args.seed}", file=sys.stderr)
            return 2
        seed_like_rps(args.seed)
        random.seed(args.seed)  # the script's own draws, as in a seeded rps run
        np.random.seed(args.seed)
    if args.shim_seed is not None:
        if args.shim_seed < 0:
            print(f"rps_shim run: --shim-seed must be >= 0, got {args.shim_seed}", file=sys.stderr)
            return 2
        seed(args.shim_seed)
    try:
        limit = _max_steps()
        hardware_like = _hardware_like_params(args)
    except (TypeError, ValueError) as exc:
        print(f"rps_shim run: {exc}", file=sys.stderr)
        return 2
    if hardware_like is not None:
        _enable_hardware_like(hardware_like)
    if args.headless:
        set_headless(True, keep_figures=True)
        os.environ[HEADLESS_ENV] = KEEP_FIGURES  # also for subprocesses the script starts
        from rps_shim._headless_backend import BACKEND

        os.environ["MPLBACKEND"] = BACKEND  # Agg without idle redraws
        if "matplotlib" in sys.modules:
            import matplotlib

            matplotlib.use(BACKEND)
    install_rps_alias()
    rps_folder = rps_folder_of(script)
    if rps_folder is not None:
        add_fallback_root(rps_folder)
    undo = _limit_steps(limit) if limit is not None else None

    saved_argv, saved_path = sys.argv[:], sys.path[:]
    sys.argv = [script, *script_args]
    sys.path.insert(0, os.path.dirname(script))
    try:
        runpy.run_path(script, run_name="__main__")
    except StepLimitReached as stop:
        stop.robotarium.debug()
        print(f"rps_shim run: {stop}", file=sys.stderr)
        return 0
    except SystemExit as exc:
        code = exc.code
        if code is None:
            return 0
        if isinstance(code, int):
            return code
        print(code, file=sys.stderr)
        return 1
    finally:
        sys.argv, sys.path[:] = saved_argv, saved_path
        if undo is not None:
            undo()
    return 0
