"""The spec psi of Eq. (23) equals the case split of Eq. (28)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stl_cbf.maze.environment import MazeEnvironment, generate_environment
from stl_cbf.maze.spec import Q_MAZE, build_spec, maze_signal

from ._reference import case_split_robustness

ENVS = [generate_environment(s) for s in range(20)]
SPECS = [build_spec(env) for env in ENVS]


@st.composite
def maze_case(draw):
    i = draw(st.integers(0, len(ENVS) - 1))
    dt = draw(st.sampled_from([0.05, 0.1, 0.5, 1.0, 2.5]))
    extra = draw(st.integers(0, 3))  # samples beyond the 10 s horizon must not matter
    t = round(10.0 / dt) + 1 + extra
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    values = np.column_stack(
        [rng.uniform(-1.6, 1.6, t), rng.uniform(-1.0, 1.0, t), rng.uniform(-np.pi, np.pi, t)]
    )
    if draw(st.booleans()):  # smooth signals too, not only white noise
        values[:, :2] = values[0, :2] + np.cumsum(rng.normal(0, 0.02, (t, 2)), axis=0)
    x0 = values[0] if draw(st.booleans()) else rng.uniform([-1.6, -1.0], [1.6, 1.0])
    m = draw(st.integers(0, 4))
    obstacles = rng.uniform([-1.6, -1.0], [1.6, 1.0], size=(m, 2))
    basing = draw(st.booleans())
    return i, values, dt, x0, obstacles, basing


@given(maze_case())
def test_formula_equals_case_split(case):
    i, values, dt, x0, obstacles, basing = case
    env, spec = ENVS[i], SPECS[i]
    sig = maze_signal(env, values, dt, x0, obstacles, basing)
    expected = case_split_robustness(env, values, dt, x0, obstacles, basing)
    assert spec.robustness(sig, 0) == pytest.approx(expected, abs=1e-12)


@given(maze_case(), st.integers(0, 2**32 - 1))
def test_robustness_is_1_lipschitz_in_the_q_norm_on_0_10(case, seed):
    # |rho(s, 0) - rho(z, 0)| <= 1 * max_{t in [0, 10]} ||s(t) - z(t)||_Q  (Section V)
    i, values, dt, x0, obstacles, basing = case
    env, spec = ENVS[i], SPECS[i]
    rng = np.random.default_rng(seed)
    z = values + rng.normal(0, 0.05, values.shape) * rng.uniform(0, 1)
    z[:, 2] += rng.normal(0, 3.0, len(z))  # the heading is free: Q gives it weight 0
    s_sig = maze_signal(env, values, dt, x0, obstacles, basing)
    z_sig = maze_signal(env, z, dt, x0, obstacles, basing)
    k_end = round(10.0 / dt)
    d = values[: k_end + 1] - z[: k_end + 1]
    norm = np.max(np.sqrt(np.einsum("ti,ij,tj->t", d, Q_MAZE, d)))
    assert abs(spec.robustness(s_sig, 0) - spec.robustness(z_sig, 0)) <= norm + 1e-12


def test_lipschitz_bound_is_1_on_window_0_10():
    bound = SPECS[0].lipschitz_bound(Q_MAZE)
    assert bound.constant == 1.0
    assert tuple(bound.window) == (0.0, 10.0)
    sampled = SPECS[0].lipschitz_bound(Q_MAZE, dt=0.05)
    assert tuple(sampled.window_samples) == (0, 200)


def test_structure_and_text():
    text = str(SPECS[0])
    assert text == (
        "(B | (F[10,10](dP_G >= 0) & G[0,10](OA >= 0))) & (~B | (F[10,10](dP_H >= 0) & "
        "G[0,10](OA >= 0)))"
    )
    assert SPECS[0].horizon == 10.0


def test_basing_switches_the_goal_set_by_hand():
    # One static cell (3, 4) (centre (-0.2, 0.8)), goal G = (5, 2) (centre (0.6, 0)), no moving
    # obstacles. The signal moves from x0 = (-0.2, 0) (centre of (3, 2)) to (0.1, 0) in 10 s.
    env = MazeEnvironment(
        static_cells=((3, 4),), obstacle_start_cells=(), ego_start_cell=(3, 2), goal_cells=((5, 2),)
    )
    spec = build_spec(env)
    t = np.linspace(0.0, 1.0, 201)
    values = np.column_stack([-0.2 + 0.3 * t, np.zeros_like(t), np.zeros_like(t)])
    # OA: Chebyshev distance to (-0.2, 0.8) is 0.8 along y = 0, minus 0.2 -> 0.6.
    # G: P0 = 0.8, P(end) = 0.5 -> ΔP_G = 0.3; Φ(G) = min(0.3, 0.6) = 0.3.
    # H: home cells (0, 0) and (0, 4) are both 5 moves and sqrt(1.2^2 + 0.8^2) m away: the tie
    # goes to the smaller index, (0, 0), centre (-1.4, -0.8). P0 = sqrt(1.44 + 0.64) = 1.442221,
    # P(end) = sqrt(1.5^2 + 0.8^2) = 1.7 -> Φ(H) = 1.442221 - 1.7 = -0.257779.
    rho_g = spec.robustness(maze_signal(env, values, 0.05, values[0], None, False), 0)
    rho_h = spec.robustness(maze_signal(env, values, 0.05, values[0], None, True), 0)
    assert rho_g == pytest.approx(0.3, abs=1e-12)
    assert rho_h == pytest.approx(np.sqrt(2.08) - 1.7, abs=1e-12)
