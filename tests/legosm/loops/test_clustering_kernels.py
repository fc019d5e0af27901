"""SegMatch clustering's union-find gives scipy's connected-component labels exactly."""
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from legosm.loops.segmatch.clustering import _components


@pytest.mark.parametrize("seed", range(6))
def test_union_find_labels_equal_scipy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    pairs = rng.integers(0, n, size=(int(rng.integers(0, 3 * n)), 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, ref = connected_components(graph, directed=False)
    assert np.array_equal(_components(n, pairs.astype(np.int64).reshape(-1, 2)), ref)
