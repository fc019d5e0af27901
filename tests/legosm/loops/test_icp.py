"""The shared ICP check: point-to-plane refinement, its observability, the drift budget."""
import numpy as np
from scipy.spatial import cKDTree

from legosm.lie import pose_distance, se3_exp
from legosm.loops.icp import _normals, point_to_plane_icp


def _plane(origin, u, v, nu, nv, step=0.1):
    a, b = np.meshgrid(np.arange(nu) * step, np.arange(nv) * step)
    return origin + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v


def _corridor(length=20.0, with_features=True):
    ex, ey, ez = np.eye(3)
    n = int(length / 0.1)
    parts = [_plane([0, -1, 0], ex, ez, n, 30), _plane([0, 1, 0], ex, ez, n, 30),
             _plane([0, -1, 0], ex, ey, n, 20), _plane([0, -1, 3], ex, ey, n, 20)]
    if with_features:  # door frames / cabinets: faces across the corridor
        for x in (3.3, 8.1, 14.6):
            parts.append(_plane([x, -1, 0], ey, ez, 4, 20))
            parts.append(_plane([x, 0.6, 0], ey, ez, 4, 20))
    return np.concatenate(parts)


def test_point_to_plane_recovers_a_transform_in_a_featured_corridor():
    target = _corridor()
    T_true = se3_exp(np.array([0.3, -0.1, 0.05, 0.01, -0.01, 0.05]))
    source = (target[::3] - T_true[:3, 3]) @ T_true[:3, :3]  # T_true maps the source onto the target
    tree = cKDTree(target)
    normals = _normals(target, tree)
    T = np.eye(4)
    for dist in (1.0, 0.3):
        T, obs = point_to_plane_icp(source, target, normals, T, dist, tree=tree)
    dm, dd = pose_distance(T, T_true)
    assert dm < 1e-3 and dd < 0.01
    assert obs > 0.02


def test_a_plain_corridor_is_unobservable_along_its_axis():
    target = _corridor(with_features=False)
    tree = cKDTree(target)
    normals = _normals(target, tree)
    T, obs = point_to_plane_icp(target[::3] + [0.5, 0, 0], target, normals, np.eye(4), 1.0, tree=tree)
    assert obs < 1e-3  # nothing pins x: the default gate (0.045) rejects such a loop
    assert point_to_plane_icp(target[:5], target, normals, np.eye(4), 1e-6)[0] is None  # < 6 correspondences
