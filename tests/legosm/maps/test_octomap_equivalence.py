"""legosm's OctoMap (numba insertion, pruning, .bt writer, bbx leaves) against pyoctomap, the real OctoMap.

Each scene is built twice from the same calls: by :func:`legosm.maps.octomap.build_octomap` and by pyoctomap's
``insertPointCloud`` / ``updateNodes`` (tests/legosm/maps/octomap_reference.py). The ``.bt`` bytes must be equal,
so must the log-odds of every voxel before pruning and the leaves a bounding-box query returns.
"""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import OctoMapConfig
from legosm.maps.octomap import POINT_DROP, POINT_GROUND, POINT_OBSTACLE, build_octomap, octree_leaves, serialise_bt
from legosm.maps.pointcloud import MapKeyframes

from .octomap_reference import pyoctomap_tree
from .test_octomap import labels, make_keyframes


def random_scene(seed: int, k: int = 6, n: int = 1500):
    """``k`` keyframes at random poses in a 12 m box, returns on random planes and scattered points, some on exact
    voxel boundaries, some within the origin's voxel, labels drawn at random (drops included)."""
    rng = np.random.default_rng(seed)
    poses, clouds = [], []
    for _ in range(k):
        T = np.eye(4)
        a = rng.uniform(-np.pi, np.pi)
        T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
        T[:3, 3] = rng.uniform([-3, -3, 0.2], [3, 3, 1.5])
        p = rng.uniform(-6, 6, (n, 3)) * [1, 1, 0.4]
        p[: n // 5] = np.round(p[: n // 5] / 0.05) * 0.05  # on voxel boundaries (lidar frame)
        p[n // 5: n // 5 + 20] = rng.uniform(-0.02, 0.02, (20, 3))  # inside the origin's voxel
        p[n // 5 + 20: n // 5 + 40, :2] = 0.0  # straight up / down rays: zero x and y direction
        clouds.append(p)
        poses.append(T)
    kf = MapKeyframes.from_clouds(np.arange(k), np.arange(k) * 1.0, poses, clouds)
    lab = rng.choice([POINT_DROP, POINT_GROUND, POINT_OBSTACLE], size=len(kf.points), p=[0.1, 0.3, 0.6])
    return kf, lab.astype(np.int8)


_EXACT = {"grazing_margin_m": 0.0, "min_crossing_m": 0.0}  # OctoMap's insertion exactly
CONFIGS = [OctoMapConfig(**_EXACT), OctoMapConfig(prob_hit=0.7, **_EXACT), OctoMapConfig(clearing=False),
           OctoMapConfig(resolution_m=0.1, clamping_min=0.3, clamping_max=0.8, **_EXACT)]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("cfg", CONFIGS, ids=["default", "hit0.7", "no-clearing", "0.1m-clamp"])
def test_random_scenes_write_the_bt_pyoctomap_writes(seed, cfg):
    kf, lab = random_scene(seed)
    ref = pyoctomap_tree(kf, lab, cfg)
    ours = build_octomap(kf, lab, cfg)
    # log-odds of every voxel before maximum likelihood / pruning
    lv = octree_leaves(ref)
    assert np.all(lv.size == pytest.approx(cfg.resolution_m))  # the reference is not pruned yet
    want = np.array([ref.search(c).getLogOdds() for c in lv.center], dtype=np.float32)
    assert np.array_equal(ours.log_odds(lv.center), want)
    assert ours.voxels.bricks > 0
    ref_bt, our_bt = serialise_bt(ref), serialise_bt(ours)
    assert our_bt == ref_bt
    assert ours.getNumLeafNodes() == ref.getNumLeafNodes()


def test_the_pedestrian_room_writes_the_same_bt():
    kf, _ = make_keyframes(3, 7)
    for cfg in CONFIGS[:3]:
        assert serialise_bt(build_octomap(kf, labels(kf), cfg)) == serialise_bt(pyoctomap_tree(kf, labels(kf), cfg))


@pytest.mark.parametrize("seed", [0, 1])
def test_bbx_leaves_equal_pyoctomaps(seed):
    """The leaves of random boxes (and a z slab) are the ones pyoctomap's begin_leafs_bbx visits."""
    kf, lab = random_scene(seed)
    ref = pyoctomap_tree(kf, lab, OctoMapConfig(**_EXACT))
    ours = build_octomap(kf, lab, OctoMapConfig(**_EXACT))
    serialise_bt(ref)  # prune the reference as the .bt is written
    rng = np.random.default_rng(seed)
    lo = rng.uniform([-8, -8, -2], [6, 6, 1], (12, 3))
    boxes = np.concatenate([lo, lo + rng.uniform(0.03, 5.0, (12, 3))], axis=1)

    def rows(lv):
        return sorted(map(tuple, np.round(np.column_stack([lv.center, lv.size, lv.occupied]), 9).tolist()))

    for box in boxes:
        assert rows(octree_leaves(ours, boxes=box[None])) == sorted(set(rows(octree_leaves(ref, boxes=box[None]))))
    assert rows(octree_leaves(ours, z_range=(0.1, 1.0))) == rows(octree_leaves(ref, z_range=(0.1, 1.0)))
    assert rows(octree_leaves(ours)) == rows(octree_leaves(ref))
