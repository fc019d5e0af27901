"""Statistical outlier removal (legosm.maps.outliers.sor_inliers, open3d's SOR) with planted outliers."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.maps.outliers import sor_inliers


def _wall():
    """A 10 m x 3 m planar wall (the y = 0 plane), 0.05 m grid: 201 x 61 points."""
    a, b = np.meshgrid(np.arange(201) * 0.05, np.arange(61) * 0.05, indexing="ij")
    return np.column_stack([a.ravel(), np.zeros(a.size), b.ravel()])


def _planted(rng, n=30):
    """n points 0.5-2 m from the wall rectangle and at least 0.5 m from each other."""
    out = []
    while len(out) < n:
        p = np.array([rng.uniform(-1, 11), rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 2.0), rng.uniform(-1, 4)])
        nearest_on_wall = np.array([np.clip(p[0], 0, 10), 0.0, np.clip(p[2], 0, 3)])
        if not 0.5 <= np.linalg.norm(p - nearest_on_wall) <= 2.0:
            continue
        if out and np.min(np.linalg.norm(np.asarray(out) - p, axis=1)) < 0.5:
            continue
        out.append(p)
    return np.asarray(out)


@pytest.fixture(scope="module")
def wall_and_planted():
    wall, planted = _wall(), _planted(np.random.default_rng(7))
    return wall, planted, sor_inliers(np.concatenate([wall, planted]), 15, 0.2)


def test_sor_removes_every_planted_outlier(wall_and_planted):
    """All 30 isolated points (0.5-2 m from the wall and each other) are removed."""
    wall, planted, keep = wall_and_planted
    assert keep.shape == (len(wall) + len(planted),) and keep.dtype == bool
    assert not keep[len(wall):].any()


def test_sor_keeps_the_dense_wall(wall_and_planted):
    """>= 60 % of the wall survives k = 15, eps = 0.2. Measured: 12249 of 12261 (99.9 %); only border points go.

    (On this exact grid every interior point has the same mean neighbour distance, and the planted
    points inflate the standard deviation, so the aggressive eps = 0.2 removes only border points.)
    """
    wall, _, keep = wall_and_planted
    kept = keep[:len(wall)]
    assert kept.mean() >= 0.60
    interior = (wall[:, 0] > 0.2) & (wall[:, 0] < 9.8) & (wall[:, 2] > 0.2) & (wall[:, 2] < 2.8)
    assert kept[interior].all()


def test_fewer_than_k_plus_one_points_are_all_kept():
    """With <= k points SOR is skipped: even a point 100 m away is kept; with k + 1 points it is removed."""
    rng = np.random.default_rng(1)
    cluster = rng.uniform(0, 0.1, (14, 3))
    far = np.array([[100.0, 0.0, 0.0]])
    assert sor_inliers(np.concatenate([cluster, far]), 15, 0.2).all()
    assert sor_inliers(np.zeros((0, 3)), 15, 0.2).shape == (0,)
    keep = sor_inliers(np.concatenate([cluster, rng.uniform(0, 0.1, (1, 3)), far]), 15, 0.2)
    assert keep[:15].all() and not keep[15]


def test_range_normalised_sor_keeps_a_far_sparse_wall_and_still_drops_planted_outliers():
    """A near wall (0.05 m spacing, 2 m from the sensor) and a far wall sampled 10 times more sparsely (20 m away,
    as a LiDAR samples it): plain SOR at the paper's eps drops the far wall; judged against the spacing expected
    at its range, it stays, and the planted points still go."""
    near = _wall() + [0.0, 2.0, 0.0]
    a, b = np.meshgrid(np.arange(41) * 0.5, np.arange(13) * 0.5 / 2, indexing="ij")
    far = np.column_stack([a.ravel() - 5.0, np.full(a.size, 20.0), b.ravel()])
    planted = _planted(np.random.default_rng(3), 20) + [0.0, 2.0, 0.0]
    xyz = np.concatenate([near, far, planted])
    origins = np.array([[5.0, 0.0, 1.0]])
    plain = sor_inliers(xyz, 15, 0.2)
    assert plain[len(near):len(near) + len(far)].mean() < 0.2  # plain SOR takes the far wall for noise
    keep = sor_inliers(xyz, 15, 2.0, origins=origins)
    assert keep[:len(near)].mean() > 0.99 and keep[len(near):len(near) + len(far)].mean() > 0.97
    assert not keep[len(near) + len(far):].any()
