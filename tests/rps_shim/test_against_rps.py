"""Cross-check against the real rps 2.1.0, when a checkout is available (RPS_PATH=DIR).

``DIR/rps`` must be rps 2.1.0's package (e.g. ``git archive b23069e`` of
robotarium/robotarium_python_simulator); it is put on ``sys.path`` for this module only and never
installed. Without RPS_PATH every test here is skipped. rps's QPs are solved by cvxopt at 1e-2;
for the comparisons that involve a barrier certificate its tolerances are tightened (1e-10), so
that both simulators solve the same QP to high accuracy.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

# Import every shim module first: importing barrier_certificates sets cvxopt's global options
# (as rps does), which must not undo the tightening below.
import rps_shim.robotarium
import rps_shim.utilities.barrier_certificates
import rps_shim.utilities.controllers
import rps_shim.utilities.transformations  # noqa: F401

RPS_PATH = os.environ.get("RPS_PATH")
pytestmark = pytest.mark.skipif(
    not (RPS_PATH and (Path(RPS_PATH) / "rps" / "robotarium.py").is_file()),
    reason="set RPS_PATH to a checkout of rps 2.1.0 to cross-check against it",
)


@pytest.fixture(scope="module")
def rps():
    sys.path.insert(0, str(Path(RPS_PATH).resolve()))
    try:
        modules = {
            name: importlib.import_module(f"rps.{name}")
            for name in (
                "robotarium",
                "utilities.barrier_certificates",
                "utilities.controllers",
                "utilities.transformations",
                "utilities.misc",
            )
        }
    finally:
        sys.path.pop(0)
    assert not modules["robotarium"].__name__.startswith("rps_shim")
    yield modules
    for name in [m for m in sys.modules if m == "rps" or m.startswith("rps.")]:
        del sys.modules[name]  # leave no real rps behind for the rest of the session


@pytest.fixture
def tight_cvxopt():
    from cvxopt import solvers

    saved = dict(solvers.options)
    solvers.options.update(reltol=1e-10, feastol=1e-10, abstol=1e-10, maxiters=200)
    yield
    solvers.options.clear()
    solvers.options.update(saved)


def shim(name):
    return importlib.import_module(f"rps_shim.{name}")


def random_case(rng, n):
    spread = np.array([[1.4], [0.85], [np.pi]])
    x = rng.uniform(-1, 1, (3, n)) * spread
    goal = rng.uniform(-1, 1, (3, n)) * spread
    dxu = rng.uniform(-1, 1, (2, n)) * [[0.3], [3.0]]
    dxi = rng.uniform(-0.3, 0.3, (2, n))
    return x, goal, dxu, dxi


def test_controllers_and_transformations_match_rps(rps):
    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(1, 16))  # beyond 8: the vectorised paths (controllers._SMALL)
        x, goal, _, dxi = random_case(rng, n)
        for module, factory, args in [
            ("controllers", "create_pose_controller_hybrid", (x, goal)),
            ("controllers", "create_pose_controller_clf", (x, goal)),
            ("controllers", "create_pose_parking_controller_hybrid", (x, goal)),
            ("controllers", "create_pose_parking_controller_clf", (x, goal)),
            ("controllers", "create_si_position_controller", (x[:2], goal[:2])),
            ("controllers", "create_uni_position_controller", (x, goal[:2])),
            ("transformations", "create_si_to_uni_dynamics", (dxi, x)),
            ("transformations", "create_si_to_uni_dynamics_with_backwards_motion", (dxi, x)),
        ]:
            ours = getattr(shim(f"utilities.{module}"), factory)()(*args)
            theirs = getattr(rps[f"utilities.{module}"], factory)()(*args)
            np.testing.assert_allclose(ours, theirs, atol=1e-12, err_msg=factory)


def test_barrier_certificates_match_rps_with_tight_tolerances(rps, tight_cvxopt):
    rng = np.random.default_rng(1)
    ours_bc, theirs_bc = (
        shim("utilities.barrier_certificates"),
        rps["utilities.barrier_certificates"],
    )
    compared = 0
    for _ in range(40):
        n = int(rng.integers(2, 7))
        x, _, dxu, dxi = random_case(rng, n)
        for factory, args in [
            ("create_si_barrier_certificate", (dxi, x)),
            ("create_si_barrier_certificate_with_boundary", (dxi, x)),
            ("create_uni_barrier_certificate", (dxu, x)),
            ("create_uni_barrier_certificate_with_boundary", (dxu, x)),
        ]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a failed solve is detected below
                theirs = getattr(theirs_bc, factory)()(*args)
                ours = getattr(ours_bc, factory)()(*args)
            if np.all(theirs == 0) != np.all(ours == 0):
                continue  # one solver declared failure (cvxopt at 1e-10 sometimes stalls)
            np.testing.assert_allclose(ours, theirs, atol=2e-5, err_msg=factory)
            compared += 1
    assert compared > 120


def test_robotarium_run_and_report_match_rps(rps):
    rng = np.random.default_rng(2)
    outputs = []
    for sim in (shim("robotarium"), rps["robotarium"]):
        ic = np.array([[0.0, 0.2, 1.55, -0.5], [0.0, 0.0, 0.0, 0.9], [0.0, np.pi, 0.3, 2.0]])
        commands = rng.uniform(-1, 1, (60, 2, 4)) * [[0.35], [4.0]]
        rng = np.random.default_rng(2)  # same commands for both
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            r = sim.Robotarium(
                number_of_robots=4,
                initial_conditions=ic,
                sim_in_real_time=False,
                skip_initialization=True,
            )
            poses = []
            for command in commands:
                poses.append(r.get_poses())
                r.set_velocities(np.arange(4), command)
                r.step()
            r.debug()
        outputs.append((np.array(poses), dict(r._errors), out.getvalue()))
    (ours, our_errors, our_text), (theirs, their_errors, their_text) = outputs
    np.testing.assert_allclose(ours, theirs, atol=1e-12)
    assert our_errors == their_errors and our_errors.get("exceeded_actuator_limits", 0) > 0
    assert our_text == their_text


def test_initialization_matches_rps_from_the_same_chargers(rps, tight_cvxopt, monkeypatch):
    chargers = np.array(
        [[-1.236, 0.309, 1.236], [-0.945, 0.945, -0.945], [np.pi / 2, -np.pi / 2, np.pi / 2]]
    )
    ic = np.array([[-0.6, 0.0, 0.7], [0.3, -0.2, 0.4], [0.0, 1.0, -2.0]])
    results = []
    for module in (shim("robotarium"), rps["robotarium"]):
        monkeypatch.setattr(module, "generate_initial_poses", lambda *a, **k: chargers.copy())
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            r = module.Robotarium(number_of_robots=3, initial_conditions=ic, sim_in_real_time=False)
        results.append((r._iteration, r.get_poses(), out.getvalue()))
    (our_steps, our_poses, our_text), (their_steps, their_poses, their_text) = results
    assert our_steps == their_steps
    np.testing.assert_allclose(our_poses, their_poses, atol=1e-6)
    assert our_text == their_text
