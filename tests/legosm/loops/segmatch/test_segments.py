"""Segmenters and the segment map: clusters, duplicates, and segments that follow pose corrections."""
import numpy as np

from legosm.config import SegMatchConfig
from legosm.lie import se3_exp
from legosm.loops.segmatch.clustering import cluster_points, normals_and_curvature
from legosm.loops.segmatch.segments import SegmentMap
from legosm.types import Keyframe, se3_inverse, transform_points


def _grid(a, b, step=0.1):
    u, v = np.meshgrid(np.arange(0, a + 1e-9, step), np.arange(0, b + 1e-9, step))
    return u.ravel(), v.ravel()


def _box_surface(size, origin, step=0.1):
    """Points on the four vertical faces and the top of an axis-aligned box."""
    sx, sy, sz = size
    faces = []
    u, v = _grid(sx, sz, step)
    faces += [np.c_[u, np.zeros_like(u), v], np.c_[u, np.full_like(u, sy), v]]
    u, v = _grid(sy, sz, step)
    faces += [np.c_[np.zeros_like(u), u, v], np.c_[np.full_like(u, sx), u, v]]
    u, v = _grid(sx, sy, step)
    faces += [np.c_[u, v, np.full_like(u, sz)]]
    return np.unique(np.round(np.concatenate(faces), 6), axis=0) + origin


def test_euclidean_joins_touching_surfaces_and_smoothness_splits_them_at_creases():
    box = _box_surface((2.0, 1.5, 1.2), (0, 0, 0))
    far = _box_surface((1.0, 1.0, 1.0), (5, 0, 0))
    xyz = np.concatenate([box, far])
    lab, n = cluster_points(xyz, tolerance_m=0.2, min_points=50, max_points=10**6, method="euclidean")
    assert n == 2 and len(set(lab[:len(box)])) == 1
    lab, n = cluster_points(xyz, tolerance_m=0.2, min_points=50, max_points=10**6, method="smoothness")
    assert n >= 8  # five faces of the big box (the smaller box's faces: some below min_points)
    big = np.bincount(lab[lab >= 0])
    assert big.max() < len(box) / 2  # no segment spans a crease


def test_size_limits_and_normals():
    plane = np.c_[_grid(3.0, 3.0)[0], _grid(3.0, 3.0)[1], np.zeros(31 * 31)]
    lab, n = cluster_points(plane, tolerance_m=0.2, min_points=100, max_points=500, method="euclidean")
    assert n == 0 and np.all(lab == -1)  # 961 points > max_points
    from scipy.spatial import cKDTree

    normal, curv = normals_and_curvature(plane, cKDTree(plane).query_pairs(0.2, output_type="ndarray"))
    assert np.allclose(np.abs(normal[:, 2]), 1.0) and np.all(curv < 1e-9)


def _keyframes(n, cloud_world, step=0.3):
    kfs = []
    for k in range(n):
        T = np.eye(4)
        T[0, 3] = step * k
        kfs.append(Keyframe(id=k, scan_index=k, stamp=float(k), T_world_lidar=T, corner=np.zeros((0, 3), np.float32),
                            surf=np.zeros((0, 3), np.float32),
                            points=transform_points(se3_inverse(T), cloud_world).astype(np.float32)))
    return kfs


def test_segment_map_merges_duplicates_and_follows_corrections():
    # Boxes placed on voxel centres (0.05 offsets), so the 0.1 m voxel grid keeps their lattice.
    a, b = _box_surface((0.6, 0.6, 1.0), (3.05, 2.05, 0.05)), _box_surface((0.8, 0.4, 1.5), (-1.95, -1.95, 0.05))
    world = np.concatenate([a, b])
    kfs = _keyframes(12, world)
    smap = SegmentMap(SegMatchConfig(segmenter="euclidean", segmentation_interval_m=0.5, min_points=50))
    batches = [smap.segment(kfs[:i + 1]) for i in range(len(kfs)) if smap.due(kfs[:i + 1])]
    assert len(batches) >= 5 and all(len(b) == 2 for b in batches)
    assert len(smap) == 2, "re-segmenting the same boxes must not add segments"
    c0 = smap.world_centroids(kfs)
    assert np.allclose(np.sort(c0[:, 0]), [b[:, 0].mean(), a[:, 0].mean()], atol=0.02)
    # A loop correction moves every keyframe: the stored segments move with their anchors.
    T_fix = se3_exp(np.array([0.5, -0.2, 0.0, 0.0, 0.0, 0.1]))
    for kf in kfs:
        kf.T_world_lidar = T_fix @ kf.T_world_lidar
    assert np.allclose(smap.world_centroids(kfs), transform_points(T_fix, c0), atol=1e-9)
