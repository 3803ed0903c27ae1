"""OA of Eq. (25) at hand-computed points."""

from __future__ import annotations

import numpy as np
import pytest

from stl_cbf.errors import ScenarioError
from stl_cbf.maze.obstacle_avoidance import obstacle_avoidance

SO = np.array([[0.2, 0.2], [-1.0, 0.6]])  # two static centres
OBS = np.array([[1.0, -0.6], [1.4, 0.8]])  # two moving obstacles


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        # static: ||(0.6,0.2)-(0.2,0.2)||_inf - 0.2 = 0.2; moving: ||(0.6,0.2)-(1.0,-0.6)|| =
        # sqrt(0.16+0.64) = 0.894427 - 0.18 = 0.714427; min = 0.2
        ((0.6, 0.2), 0.2),
        # inside the static cell at (0.2, 0.2): inf-norm 0.05 - 0.2 = -0.15
        ((0.25, 0.2), -0.15),
        # on the static cell's border: 0.2 - 0.2 = 0
        ((0.4, 0.35), 0.0),
        # next to obstacle (1.0,-0.6): distance 0.1 - 0.18 = -0.08 (static: |(1.1,-0.6)-(0.2,0.2)|
        # _inf = 0.9 -> 0.7)
        ((1.1, -0.6), -0.08),
        # 3-4-5 triangle from (1.4,0.8): (1.4-0.3, 0.8-0.4) -> 0.5 - 0.18 = 0.32; static
        # |(1.1,0.4)-(0.2,0.2)|_inf = 0.9 -> 0.7; other obstacle |(0.1, 1.0)| = 1.005 -> 0.825
        ((1.1, 0.4), 0.32),
    ],
)
def test_oa_at_hand_computed_points(point, expected):
    assert obstacle_avoidance(np.array(point), SO, OBS) == pytest.approx(expected, abs=1e-12)


def test_vectorized_matches_pointwise_and_poses_are_accepted():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1.6, -1, -3], [1.6, 1, 3], size=(7, 5, 3))
    out = obstacle_avoidance(pts, SO, OBS)
    assert out.shape == (7, 5)
    for idx in np.ndindex(7, 5):
        assert out[idx] == obstacle_avoidance(pts[idx][:2], SO, OBS)


def test_per_point_obstacle_sets_broadcast():
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    obs = np.array([[[0.3, 0.4]], [[1.0, 0.5]]])  # one obstacle per point: 0.5 and 0.5 away
    np.testing.assert_allclose(obstacle_avoidance(pts, np.zeros((0, 2)), obs), [0.32, 0.32])


def test_no_obstacles_is_inf_and_bad_shapes_raise():
    assert obstacle_avoidance(np.zeros(2), np.zeros((0, 2)), None) == np.inf
    with pytest.raises(ScenarioError):
        obstacle_avoidance(np.zeros(1), SO, OBS)
    with pytest.raises(ScenarioError):
        obstacle_avoidance(np.zeros(2), SO, np.zeros((2, 3)))
    # centres given as poses (S, 3) or flattened (2S,) were silently re-cut into pairs
    with pytest.raises(ScenarioError, match=r"static_centers of shape \(2, 3\)"):
        obstacle_avoidance(np.zeros(2), np.zeros((2, 3)), OBS)
    with pytest.raises(ScenarioError, match=r"static_centers of shape \(4,\)"):
        obstacle_avoidance(np.zeros(2), SO.ravel(), OBS)
    with pytest.raises(ScenarioError, match=r"obstacles of shape \(4,\)"):
        obstacle_avoidance(np.zeros(2), SO, OBS.ravel())
    # one obstacle as a (2,) point is still fine: the same as (1, 2)
    assert obstacle_avoidance(np.zeros(2), SO, OBS[0]) == obstacle_avoidance(
        np.zeros(2), SO, OBS[:1]
    )


def test_matches_the_loop_reference():
    from ._reference import oa_point, oa_window

    rng = np.random.default_rng(3)
    pts = rng.uniform([-1.6, -1], [1.6, 1], size=(50, 2))
    out = obstacle_avoidance(pts, SO, OBS)
    for p, v in zip(pts, out, strict=True):
        assert v == pytest.approx(oa_point(p, SO, OBS), abs=1e-12)
    assert oa_window(pts, SO, OBS) == pytest.approx(out.min(), abs=1e-12)
