"""KnnIndex against brute force: the same neighbours, sorted, with the distance bound and small clouds."""
from __future__ import annotations

import numpy as np

from legosm.knn import KnnIndex


def test_equals_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-20.0, 20.0, size=(3000, 3))
    q = rng.uniform(-25.0, 25.0, size=(500, 3))
    d, idx = KnnIndex(pts).query(q, 8)
    full = np.linalg.norm(q[:, None] - pts[None], axis=2)
    ref = np.sort(full, axis=1)[:, :8]
    np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.take_along_axis(full, idx, axis=1), ref, rtol=0, atol=1e-9)


def test_distance_bound_small_clouds_and_empty():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    d, idx = KnnIndex(pts).query(np.array([[0.2, 0.0, 0.0]]), 5, max_distance=1.0)
    assert d.shape == (1, 3)  # at most N neighbours
    np.testing.assert_allclose(d[0, :2], [0.2, 0.8])
    assert np.isinf(d[0, 2]) and idx[0, 2] == 3 and list(idx[0, :2]) == [0, 1]
    d, idx = KnnIndex(np.zeros((0, 3))).query(np.ones((2, 3)), 4)
    assert d.shape == (2, 0) and idx.shape == (2, 0)
