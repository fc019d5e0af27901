"""Scan-to-map refinement, local-map selection and keyframe rule, on analytic box-room scans."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.config import LegoSMConfig, MappingConfig
from legosm.frontend import extract_features, ground_rows_for, mark_ground, project, segment
from legosm.lie import se3_exp, se3_log
from legosm.mapping import LocalMap, ScanToMapMatcher, keyframe_due
from legosm.sensors import sensor_preset
from legosm.types import Keyframe
from legosm.voxel import voxel_downsample

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

VLP16 = sensor_preset("vlp16")
CFG = LegoSMConfig()


def clouds(T):
    """Corner and surf clouds (lidar frame) of a static scan from pose T, as the pipeline builds them."""
    scan = synthetic.cast(VLP16, T, noise_m=0.005, seed=int(1000 * T[0, 3]) % 97)
    img = project(scan, VLP16, CFG.projection)
    cloud = segment(img, mark_ground(img, VLP16, CFG.ground), ground_rows_for(VLP16, CFG.ground),
                    CFG.segmentation, VLP16)
    f = extract_features(cloud, CFG.features)
    corner = voxel_downsample(cloud.xyz[f.less_sharp], CFG.mapping.corner_leaf_m)
    surf = voxel_downsample(np.concatenate([f.less_flat_xyz, cloud.outlier_xyz]), CFG.mapping.surf_leaf_m)
    return corner, surf


@pytest.fixture(scope="module")
def room_map():
    poses = [se3_exp(np.array([x, 0.3 * np.sin(x), 0.0, 0.0, 0.0, 0.1 * x])) for x in np.arange(-3.0, 3.1, 0.5)]
    kfs = []
    for i, T in enumerate(poses):
        c, s = clouds(T)
        kfs.append(Keyframe(id=i, scan_index=i, stamp=float(i), T_world_lidar=T, corner=c.astype(np.float32),
                            surf=s.astype(np.float32)))
    return kfs


@pytest.mark.parametrize("xi", [
    [0.15, -0.10, 0.05, 0.01, -0.01, 0.03],
    [-0.20, 0.05, -0.03, -0.02, 0.015, -0.05],
])
def test_scan_to_map_recovers_a_perturbed_pose(room_map, xi):
    corner_w, surf_w, changed = LocalMap(CFG.mapping).build(room_map, np.zeros(3))
    assert changed
    m = ScanToMapMatcher(CFG.mapping)
    m.set_map(corner_w, surf_w)
    T_true = se3_exp(np.array([0.25, 0.1, 0.0, 0.0, 0.0, 0.05]))
    c, s = clouds(T_true)
    res = m.refine(c, s, T_true @ se3_exp(np.array(xi)))
    assert res.ok and not res.degenerate
    e = se3_log(np.linalg.inv(T_true) @ res.T_world_lidar)
    assert np.linalg.norm(e[:3]) < 0.01 and np.degrees(np.linalg.norm(e[3:])) < 0.1, e


def test_refinement_that_jumps_too_far_keeps_the_guess(room_map):
    corner_w, surf_w, _ = LocalMap(CFG.mapping).build(room_map, np.zeros(3))
    m = ScanToMapMatcher(MappingConfig(max_correction_m=0.05))
    m.set_map(corner_w, surf_w)
    T_true = np.eye(4)
    c, s = clouds(T_true)
    guess = se3_exp(np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    res = m.refine(c, s, guess)
    assert not res.ok and np.allclose(res.T_world_lidar, guess)


def test_without_a_map_the_guess_is_returned():
    res = ScanToMapMatcher().refine(np.zeros((10, 3)), np.zeros((10, 3)), np.eye(4))
    assert not res.ok and np.allclose(res.T_world_lidar, np.eye(4))


def _kf(i, x):
    T = np.eye(4)
    T[0, 3] = x
    return Keyframe(id=i, scan_index=i, stamp=float(i), T_world_lidar=T, corner=np.zeros((1, 3), np.float32),
                    surf=np.zeros((1, 3), np.float32))


def test_local_map_selection_recent_and_radius():
    kfs = [_kf(i, 0.3 * i) for i in range(300)]  # 0 .. 89.7 m along x
    recent = LocalMap(MappingConfig(local_map_keyframes=50), recent=True)
    assert recent.select(kfs, np.zeros(3)) == list(range(250, 300))
    radius = LocalMap(MappingConfig(local_map_radius_m=10.0, keypose_leaf_m=1.0))
    ids = radius.select(kfs, np.array([50.0, 0.0, 0.0]))
    xs = np.array([kfs[i].T_world_lidar[0, 3] for i in ids])
    assert np.all(np.abs(xs - 50.0) <= 10.0)
    cells = np.floor(xs / 1.0)
    assert len(np.unique(cells)) == len(ids)  # one keyframe per 1 m voxel: the newest
    for i in ids:
        same = [k for k in kfs if np.floor(k.T_world_lidar[0, 3]) == np.floor(kfs[i].T_world_lidar[0, 3])
                and abs(k.T_world_lidar[0, 3] - 50.0) <= 10.0]
        assert i == max(k.id for k in same)


def test_keyframe_rule():
    cfg = MappingConfig()
    T = np.eye(4)
    assert keyframe_due(None, T, cfg)
    assert not keyframe_due(T, se3_exp(np.array([0.29, 0, 0, 0, 0, 0])), cfg)
    assert keyframe_due(T, se3_exp(np.array([0.31, 0, 0, 0, 0, 0])), cfg)
    assert not keyframe_due(T, se3_exp(np.array([0, 0, 0, 0, 0, 0.5])), cfg)  # LeGO-LOAM: distance only
    assert keyframe_due(T, se3_exp(np.array([0, 0, 0, 0, 0, 0.5])), MappingConfig(keyframe_angle_deg=20.0))


@pytest.mark.parametrize("max_clouds", [1, 3])
def test_first_come_bulk_rebuild_equals_cloud_by_cloud(max_clouds):
    """The rebuild after a loop (insert_all) is the same map, byte for byte, as inserting cloud by cloud."""
    from legosm.mapping import FirstComeVoxels

    rng = np.random.default_rng(max_clouds)
    clouds = [rng.normal(0, 3, size=(int(rng.integers(0, 800)), 3)) + rng.normal(0, 1, 3) for _ in range(40)]
    seq, bulk = FirstComeVoxels(0.4, max_clouds), FirstComeVoxels(0.4, max_clouds)
    for c in clouds:
        seq.insert(c)
    bulk.insert_all(iter(clouds))
    for name in ("_keys", "_sum", "_n", "_xyz"):
        assert getattr(seq, name).tobytes() == getattr(bulk, name).tobytes(), name
    with pytest.raises(ValueError, match="empty map"):
        bulk.insert_all(clouds)
