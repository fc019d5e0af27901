"""EuclideanLoopDetector and pcl_fitness on a synthetic loop corridor with known poses."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from legosm.config import EuclideanLoopConfig, LoopConfig
from legosm.loops import EuclideanLoopDetector, LoopClosure, LoopDetector, make_detectors, pcl_fitness
from legosm.types import Keyframe, se3, se3_inverse, transform_points

SPACING_M = 0.1  # sampling of the environment surfaces
VIEW_RADIUS_M = 20.0
POINTS_PER_KEYFRAME = 2500
OUTER = (40.0, 30.0)  # outer walls: x in [0, 40], y in [0, 30]
WIDTH = 6.0  # corridor width; the centre line is the rectangle (3, 3) - (37, 27)
HEIGHT = 4.0


def _plane(origin, u, v, len_u, len_v, rng=None):
    """Points origin + a u + b v, a in [0, len_u], b in [0, len_v]: uniform random at 1 / SPACING_M^2 per m^2
    (no lattice that could lock onto the voxel grid), or with rng None a regular grid of step SPACING_M."""
    if rng is None:
        A, B = np.meshgrid(np.arange(0.0, len_u + 1e-9, SPACING_M), np.arange(0.0, len_v + 1e-9, SPACING_M),
                           indexing="ij")
        A, B = A.ravel(), B.ravel()
    else:
        n = int(len_u * len_v / SPACING_M**2)
        A, B = rng.uniform(0, len_u, n), rng.uniform(0, len_v, n)
    return np.asarray(origin) + A.reshape(-1, 1) * np.asarray(u) + B.reshape(-1, 1) * np.asarray(v)


def _box(rng, x0, y0, sx, sy, sz):
    """The four sides and the top of a box standing on the floor."""
    ex, ey, ez = np.eye(3)
    return np.concatenate([
        _plane((x0, y0, 0), ex, ez, sx, sz, rng), _plane((x0, y0 + sy, 0), ex, ez, sx, sz, rng),
        _plane((x0, y0, 0), ey, ez, sy, sz, rng), _plane((x0 + sx, y0, 0), ey, ez, sy, sz, rng),
        _plane((x0, y0, sz), ex, ey, sx, sy, rng)])


def _pillar(rng, x, y, r=0.3):
    n = int(2 * np.pi * r * HEIGHT / SPACING_M**2)
    ang, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, HEIGHT, n)
    return np.stack([x + r * np.cos(ang), y + r * np.sin(ang), z], axis=1)


def _environment(rng) -> np.ndarray:
    """A rectangular loop corridor with floor, walls, pillars and boxes; (N, 3) world points."""
    ex, ey, ez = np.eye(3)
    X, Y = OUTER
    ix0, iy0, ix1, iy1 = WIDTH, WIDTH, X - WIDTH, Y - WIDTH
    walls = [((0, 0, 0), ex, X), ((0, Y, 0), ex, X), ((0, 0, 0), ey, Y), ((X, 0, 0), ey, Y),  # outer
             ((ix0, iy0, 0), ex, ix1 - ix0), ((ix0, iy1, 0), ex, ix1 - ix0),  # inner
             ((ix0, iy0, 0), ey, iy1 - iy0), ((ix1, iy0, 0), ey, iy1 - iy0)]
    parts = [_plane(o, u, ez, length, HEIGHT, rng) for o, u, length in walls]
    floor = _plane((0, 0, 0), ex, ey, X, Y, rng)
    inner = (floor[:, 0] > ix0) & (floor[:, 0] < ix1) & (floor[:, 1] > iy0) & (floor[:, 1] < iy1)
    parts.append(floor[~inner])
    parts += [_pillar(rng, x, y) for x, y in [(1.0, 8.0), (12.0, 1.0), (20.0, 5.2), (38.8, 15.0), (25.0, 28.5),
                                              (5.0, 20.0)]]
    parts += [_box(rng, *b) for b in [(0.2, 0.3, 1.2, 0.8, 1.0), (8.0, 4.6, 1.0, 1.0, 1.5), (34.0, 0.5, 2.0, 1.0, 0.8),
                                      (38.0, 26.0, 1.5, 1.5, 2.0), (14.0, 24.5, 1.0, 0.8, 1.2),
                                      (1.0, 14.0, 0.8, 2.0, 1.0)]]
    return np.concatenate(parts)


def _centre_line_poses(step_m=1.0) -> np.ndarray:
    """T_world_lidar every ``step_m`` counter-clockwise along the centre line, lidar 1 m above the floor."""
    corners = np.array([[3.0, 3.0], [37.0, 3.0], [37.0, 27.0], [3.0, 27.0], [3.0, 3.0]])
    out = []
    for a, b in zip(corners[:-1], corners[1:]):
        seg = b - a
        n = int(round(np.linalg.norm(seg) / step_m))
        yaw = np.arctan2(seg[1], seg[0])
        R = Rotation.from_euler("z", yaw).as_matrix()
        for i in range(n):
            out.append(se3(R, [*(a + seg * i / n), 1.0]))
    return np.array(out)


def _keyframe(k, stamp, T_true, T_est, env, env_tree, rng) -> Keyframe:
    """A keyframe seen from the true pose (random subset within the view radius, 1 cm noise), posed at T_est."""
    idx = np.asarray(env_tree.query_ball_point(T_true[:3, 3], VIEW_RADIUS_M))
    idx = rng.choice(idx, size=min(POINTS_PER_KEYFRAME, len(idx)), replace=False)
    body = transform_points(se3_inverse(T_true), env[idx]) + rng.normal(0.0, 0.01, (len(idx), 3))
    body = body.astype(np.float32)
    n_corner = len(body) // 10
    return Keyframe(id=k, scan_index=3 * k, stamp=stamp, T_world_lidar=T_est.copy(),
                    corner=body[:n_corner], surf=body[n_corner:])


DRIFT = se3(Rotation.from_euler("z", np.deg2rad(2.0)).as_matrix(), [0.4, -0.3, 0.0])  # body frame: 0.5 m, 2 deg
START = 104  # the path starts mid-side at (3, 15), so the first pass covers both sides of the corner (3, 3)


@pytest.fixture(scope="module")
def loop_scene():
    """Keyframes 1 m / 1 s apart: once around the loop from (3, 15), on past (3, 15) to (4, 3), then the
    query 0.54 m from keyframe 13 (first pass at (4, 3)), posed with a drift of DRIFT."""
    rng = np.random.default_rng(7)
    env = _environment(rng)
    tree = cKDTree(env)
    line = _centre_line_poses()
    poses = np.concatenate([line[START:], line[:START], line[START:], line[:2]])  # 116 + 14 keyframes
    kfs = [_keyframe(k, float(k), T, T, env, tree, rng) for k, T in enumerate(poses)]
    T_true_q = se3(poses[13][:3, :3], poses[13][:3, 3] + [0.5, 0.2, 0.0])
    T_est_q = T_true_q @ DRIFT
    q = len(kfs)
    kfs.append(_keyframe(q, float(q), T_true_q, T_est_q, env, tree, rng))
    return dict(keyframes=kfs, poses=poses, T_true_q=T_true_q)


def _angle_deg(R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def test_detects_the_loop_and_recovers_the_true_relative_pose(loop_scene):
    kfs, poses, T_true_q = loop_scene["keyframes"], loop_scene["poses"], loop_scene["T_true_q"]
    det = EuclideanLoopDetector(EuclideanLoopConfig())
    loop = det.detect(kfs)
    assert isinstance(loop, LoopClosure)
    assert loop.method == "euclidean" and loop.query == len(kfs) - 1
    assert loop.match in (12, 13, 14, 15)  # the first pass near (4, 3)
    assert 0.0 < loop.score <= 7.0
    assert 0.0 <= loop.fitness_m2 <= 0.3
    T_expected = se3_inverse(T_true_q) @ poses[loop.match]
    err = se3_inverse(T_expected) @ loop.T_query_match
    assert np.linalg.norm(err[:3, 3]) < 0.03
    assert _angle_deg(err[:3, :3]) < 0.3
    # The drifted estimate was 0.5 m / 2 deg off: the closure does correct it.
    T_drifted = se3_inverse(kfs[-1].T_world_lidar) @ kfs[loop.match].T_world_lidar
    assert np.linalg.norm((se3_inverse(T_expected) @ T_drifted)[:3, 3]) > 0.3


def test_detection_is_deterministic(loop_scene):
    det = EuclideanLoopDetector(EuclideanLoopConfig())
    a, b = det.detect(loop_scene["keyframes"]), det.detect(loop_scene["keyframes"])
    assert (a.match, a.fitness_m2) == (b.match, b.fitness_m2)
    np.testing.assert_array_equal(a.T_query_match, b.T_query_match)


def test_no_loop_when_the_time_gap_is_too_small(loop_scene):
    kfs = loop_scene["keyframes"]
    det = EuclideanLoopDetector(EuclideanLoopConfig(min_time_gap_s=kfs[-1].stamp + 1.0))
    assert det.candidate(kfs) is None
    assert det.detect(kfs) is None


def test_no_loop_when_nothing_is_within_the_radius(loop_scene):
    kfs = loop_scene["keyframes"][:60]  # newest at (37, 16); keyframes > 30 s older are > 20 m away
    det = EuclideanLoopDetector(EuclideanLoopConfig())
    assert det.candidate(kfs) is None
    assert det.detect(kfs) is None
    assert det.detect(kfs[:1]) is None


def test_candidate_is_the_nearest_old_keyframe(loop_scene):
    kfs = loop_scene["keyframes"]
    cand, dist = EuclideanLoopDetector(EuclideanLoopConfig()).candidate(kfs)
    pos = np.array([kf.T_world_lidar[:3, 3] for kf in kfs[:-1]])
    d = np.linalg.norm(pos - kfs[-1].T_world_lidar[:3, 3], axis=1)
    d[np.abs(np.array([kf.stamp for kf in kfs[:-1]]) - kfs[-1].stamp) <= 30.0] = np.inf
    assert cand == int(np.argmin(d)) and dist == pytest.approx(d.min())


def test_rejects_a_bad_fit(loop_scene):
    """A query cloud of random points near the start gives a high PCL fitness: no closure."""
    kfs = list(loop_scene["keyframes"])
    rng = np.random.default_rng(3)
    q = kfs[-1]
    junk = rng.uniform(-15, 15, (2000, 3)).astype(np.float32)
    kfs[-1] = Keyframe(q.id, q.scan_index, q.stamp, q.T_world_lidar, junk[:200], junk[200:])
    det = EuclideanLoopDetector(EuclideanLoopConfig())
    assert det.candidate(kfs) is not None
    assert det.detect(kfs) is None


def test_pcl_fitness_known_values():
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-5, 5, (500, 3))
    assert pcl_fitness(cloud, cloud) == 0.0
    assert pcl_fitness(cloud, cKDTree(cloud)) == 0.0
    # A wall x = 0 sampled on a grid, shifted by d along its normal: every NN distance is d.
    wall = _plane((0, 0, 0), (0, 1, 0), (0, 0, 1), 5.0, 3.0)  # regular grid
    for d in (0.05, 0.3, 2.0):
        assert pcl_fitness(wall + [d, 0, 0], wall) == pytest.approx(d * d, rel=1e-9)
    assert pcl_fitness(np.zeros((0, 3)), cloud) == np.inf
    assert pcl_fitness(cloud, np.zeros((0, 3))) == np.inf


def test_make_detectors_is_the_seam():
    assert make_detectors(LoopConfig(method="none")) == []
    dets = make_detectors(LoopConfig(method="euclidean", euclidean=EuclideanLoopConfig(search_radius_m=9.0)))
    assert len(dets) == 1 and isinstance(dets[0], EuclideanLoopDetector)
    assert isinstance(dets[0], LoopDetector) and dets[0].method == "euclidean"
    assert dets[0].cfg.search_radius_m == 9.0
