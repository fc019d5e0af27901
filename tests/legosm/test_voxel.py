"""legosm.voxel's numba kernels give the bytes of the numpy formulation (np.unique + np.bincount)."""
import numpy as np
import pytest

from legosm.voxel import voxel_centroids, voxel_downsample, voxel_keys


def _keys_ref(xyz, leaf):
    ijk = np.floor(np.asarray(xyz, dtype=np.float64) / leaf).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    return (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]


def _downsample_ref(xyz, leaf, *extra, keys=None):
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    keys = _keys_ref(xyz, leaf) if keys is None else keys
    uniq, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)

    def mean(v):
        v = np.asarray(v, dtype=np.float64)
        flat = v.reshape(len(v), -1)
        out = np.empty((len(uniq), flat.shape[1]))
        for c in range(flat.shape[1]):
            out[:, c] = np.bincount(inv, weights=flat[:, c], minlength=len(uniq)) / counts
        return out.reshape((len(uniq),) + v.shape[1:])

    return (mean(xyz), *[mean(e) for e in extra]) if extra else mean(xyz)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("leaf", [0.05, 0.2, 1.0])
def test_same_bytes_as_numpy(seed, leaf):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 20000))
    # surfaces and clusters, negative coordinates, points exactly on voxel borders, duplicates
    xyz = np.concatenate([rng.normal(0, 8, size=(n, 3)), np.round(rng.uniform(-5, 5, size=(n // 3, 3)) / leaf) * leaf])
    xyz = np.concatenate([xyz, xyz[: n // 10]])
    extra1, extra2 = rng.normal(size=len(xyz)), rng.normal(size=(len(xyz), 2))
    assert np.array_equal(voxel_keys(xyz, leaf), _keys_ref(xyz, leaf))
    got = voxel_downsample(xyz, leaf, extra1, extra2)
    ref = _downsample_ref(xyz, leaf, extra1, extra2)
    for g, r in zip(got, ref):
        assert g.shape == r.shape and g.tobytes() == r.tobytes()
    keys = rng.integers(-50, 50, size=len(xyz)) * 1000003  # caller-given keys (any int64, negative too)
    uk, cent = voxel_centroids(xyz, keys)
    assert np.array_equal(uk, np.unique(keys)) and cent.tobytes() == _downsample_ref(xyz, leaf, keys=keys).tobytes()


def test_single_point_and_empty():
    one = np.array([[1.25, -3.5, 0.0]])
    assert voxel_downsample(one, 0.5).tobytes() == one.tobytes()
    assert voxel_downsample(np.zeros((0, 3)), 0.5).shape == (0, 3) and voxel_keys(np.zeros((0, 3)), 1.0).shape == (0,)


def test_centroids_with_their_keys_equal_unique_and_downsample():
    rng = np.random.default_rng(7)
    xyz = rng.normal(0, 4, size=(5000, 3))
    keys = _keys_ref(xyz, 0.3)
    uk, cent = voxel_centroids(xyz, keys)
    assert np.array_equal(uk, np.unique(keys)) and cent.tobytes() == _downsample_ref(xyz, 0.3, keys=keys).tobytes()
