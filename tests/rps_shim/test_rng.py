"""The shim's generators: ``seed``, ``rng_scope`` and the generator each Robotarium captures."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import rps_shim
from rps_shim.robotarium import Robotarium
from rps_shim.utilities.misc import generate_random_poses


def trial(seed: int | None = None, steps: int = 60) -> dict:
    """A short run that uses every random source of a Robotarium: charger and initial poses, the
    initialization (waypoints), encoder and IMU noise, distance-sensor noise."""
    walls = np.array([[[-1.6, -1.0], [1.6, -1.0]], [[1.6, -1.0], [1.6, 1.0]]])
    r = Robotarium(
        number_of_robots=3, sim_in_real_time=False, use_distance_sensors=True, obstacles=walls
    )
    out = {"start": r.get_poses(), "init_steps": r._iteration}
    r.step()
    for _ in range(steps):
        r.get_poses()
        r.set_velocities(np.arange(3), np.tile([[0.05], [0.4]], (1, 3)))
        r.step()
    out.update(
        poses=r.get_poses(),
        encoders=r.get_encoders(),
        gyros=r.get_gyros(),
        distances=r.get_distances(),
        accelerations=r.get_accelerations(),
    )
    return out


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_seed_is_default_rng_of_the_seed():
    rps_shim.seed(12)
    np.testing.assert_array_equal(rps_shim.get_rng().random(5), np.random.default_rng(12).random(5))


def test_rng_scope_is_a_fresh_generator_for_the_block_only():
    rps_shim.seed(3)
    outer = rps_shim.get_rng()
    with rps_shim.rng_scope(7) as g:
        assert rps_shim.get_rng() is g
        np.testing.assert_array_equal(g.random(4), np.random.default_rng(7).random(4))
        with rps_shim.rng_scope(8) as inner:  # scopes nest
            assert rps_shim.get_rng() is inner
        assert rps_shim.get_rng() is g
    assert rps_shim.get_rng() is outer
    with (
        pytest.raises(ValueError, match="rng_scope: seed must be a non-negative int"),
        rps_shim.rng_scope(-2),
    ):
        pass


def test_seed_inside_a_scope_reseeds_the_scope_not_the_process():
    rps_shim.seed(1)
    outer = rps_shim.get_rng()
    with rps_shim.rng_scope(5):
        rps_shim.seed(9)
        np.testing.assert_array_equal(
            rps_shim.get_rng().random(3), np.random.default_rng(9).random(3)
        )
    assert rps_shim.get_rng() is outer


def test_a_scoped_trial_equals_a_seeded_one():
    rps_shim.seed(21)
    seeded = trial()
    rps_shim.seed(0)
    with rps_shim.rng_scope(21):
        scoped = trial()
    assert_same(seeded, scoped)


def test_a_robotarium_keeps_drawing_from_the_generator_it_was_built_with():
    # Reseeding, scoping or drawing elsewhere after construction changes nothing in its run.
    rps_shim.seed(4)
    reference = trial()

    rps_shim.seed(4)
    walls = np.array([[[-1.6, -1.0], [1.6, -1.0]], [[1.6, -1.0], [1.6, 1.0]]])
    r = Robotarium(
        number_of_robots=3, sim_in_real_time=False, use_distance_sensors=True, obstacles=walls
    )
    rps_shim.seed(99)  # a new process-wide generator
    generate_random_poses(4)  # draws from it, not from r's
    with rps_shim.rng_scope(5):
        r.get_poses()
        r.step()
        for _ in range(60):
            r.get_poses()
            r.set_velocities(np.arange(3), np.tile([[0.05], [0.4]], (1, 3)))
            r.step()
    np.testing.assert_array_equal(r.get_poses(), reference["poses"])
    np.testing.assert_array_equal(r.get_encoders(), reference["encoders"])
    np.testing.assert_array_equal(r.get_distances(), reference["distances"])
    np.testing.assert_array_equal(r.get_gyros(), reference["gyros"])


def test_concurrent_scoped_trials_in_threads_match_serial_runs():
    seeds = [0, 1, 2, 3, 4, 5]
    serial = {}
    for s in seeds:
        with rps_shim.rng_scope(s):
            serial[s] = trial(steps=200)
    results, errors = {}, []
    barrier = threading.Barrier(len(seeds))

    def work(s):
        try:
            with rps_shim.rng_scope(s):
                barrier.wait()  # all threads construct and step at the same time
                results[s] = trial(steps=200)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(s,)) for s in seeds]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for s in seeds:
        assert_same(results[s], serial[s])
    # and they are different trials, not one stream shared
    assert not np.array_equal(results[0]["start"], results[1]["start"])


def test_the_scope_is_thread_local():
    seen = {}
    with rps_shim.rng_scope(3) as mine:

        def other():
            seen["rng"] = rps_shim.get_rng()

        t = threading.Thread(target=other)
        t.start()
        t.join()
        assert rps_shim.get_rng() is mine
    assert seen["rng"] is not mine  # the other thread saw the process-wide generator


def test_seed_like_rps_is_rps_streams_and_respects_scopes():
    # np.random.seed(4) then np.random.rand() / random.seed(4) then random.random(): the same
    # numbers (legacy MT19937 and stdlib Mersenne Twister seeded alike).
    import random

    streams = rps_shim.seed_like_rps(4)
    assert rps_shim.get_rng() is streams
    assert streams.rand() == np.random.RandomState(4).rand()
    assert streams.stdlib.random() == random.Random(4).random()
    outer = rps_shim.get_rng()
    with rps_shim.rng_scope(1):
        inner = rps_shim.seed_like_rps(2)
        assert rps_shim.get_rng() is inner
    assert rps_shim.get_rng() is outer  # the scope's streams were replaced, not the process's
    for bad in (-1, None, 1.5):
        with pytest.raises(ValueError, match="seed_like_rps: seed must be a non-negative int"):
            rps_shim.seed_like_rps(bad)


def test_the_runner_seeds_rps_streams_or_the_shims_own(tmp_path, capsys):
    # --seed N: rps's streams (and the script's np.random / random seeded with N, as in a seeded
    # rps run); --shim-seed N: rps_shim.seed(N). A script prints the generator and one draw.
    from rps_shim import runner

    script = tmp_path / "draw.py"
    script.write_text(
        "import random\nimport numpy as np\nimport rps_shim\n"
        "rng = rps_shim.get_rng()\n"
        "print(type(rng).__name__, rng.random(), np.random.rand(), random.random())\n"
    )
    assert runner.main([str(script), "--seed", "5"]) == 0
    kind, shim, script_np, script_random = capsys.readouterr().out.split()
    assert kind == "RpsStreams" and float(shim) == np.random.RandomState(5).random()
    assert float(script_np) == np.random.RandomState(5).rand()
    import random

    assert float(script_random) == random.Random(5).random()
    assert runner.main([str(script), "--shim-seed", "5"]) == 0
    kind, shim, *_ = capsys.readouterr().out.split()
    assert kind == "Generator" and float(shim) == np.random.default_rng(5).random()
    assert runner.main([str(script), "--shim-seed", "-1"]) == 2
    assert "--shim-seed must be >= 0, got -1" in capsys.readouterr().err
