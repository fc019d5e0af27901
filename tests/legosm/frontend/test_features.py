"""Curvature features: formula, sector arithmetic, per-sector caps, rejections, corners, less-flat voxels."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import FeatureConfig, GroundConfig, ProjectionConfig, SegmentationConfig
from legosm.errors import ScanError
from legosm.frontend import Features, SegmentedCloud, extract_features, ground_rows_for, mark_ground, project, segment
from legosm.frontend.features import curvature, sector_bounds
from legosm.sensors import sensor_preset
from legosm.types import make_scan

VLP16 = sensor_preset("vlp16")


def ring_cloud(rings, ground_rings=(), sensor=VLP16):
    """SegmentedCloud whose ring r holds ``rings[r]`` ranges at columns 0..n-1 on beam r."""
    C = sensor.columns
    parts = []
    for r, ranges in enumerate(rings):
        ranges = np.asarray(ranges, dtype=float)
        col = np.arange(len(ranges))
        az = (col - C // 2) * (2 * np.pi / C)
        el = np.deg2rad(sensor.elevations_deg[r])
        xyz = ranges[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                          np.full(len(col), np.sin(el))], axis=1)
        parts.append((xyz, ranges, np.full(len(col), r), col, np.full(len(col), r in ground_rings)))
    xyz, rng, ring, col, ground = (np.concatenate(p) for p in zip(*parts))
    counts = np.bincount(ring, minlength=sensor.rings)
    first = np.cumsum(counts) - counts
    start, end = first + 5, first + counts - 5
    short = end <= start
    start[short], end[short] = first[short], first[short]
    return SegmentedCloud(xyz=xyz, range_m=rng, ring=ring.astype(np.int32), col=col.astype(np.int32),
                          time_s=col * 1e-4, ground=ground, label=np.where(ground, 0, 1).astype(np.int32),
                          ring_start=start.astype(np.int64), ring_end=end.astype(np.int64),
                          outlier_xyz=np.zeros((0, 3)), outlier_time_s=np.zeros(0),
                          outlier_ring=np.zeros(0, np.int32), labels_image=np.zeros((sensor.rings, C), np.int32),
                          n_clusters=1)


def sector_of(cloud, cfg=FeatureConfig()):
    """(N,) sector number of each point (-1: in none)."""
    sp, ep = sector_bounds(cloud.ring_start, cloud.ring_end, cfg.sectors)
    out = np.full(len(cloud.range_m), -1)
    for s, (a, b) in enumerate(zip(sp.reshape(-1), ep.reshape(-1))):
        if b > a:
            out[a:b + 1] = s
    return out


def zigzag(n, period=12, amp=0.15, base=10.0):
    tri = np.abs((np.arange(n) % period) - period / 2) / (period / 2)
    return base + amp * tri  # kinks every 6 points with curvature (0.025 * 30)^2 = 0.5625


def test_curvature_matches_the_formula_inside_ring_ranges_only():
    rng = np.random.default_rng(3)
    cloud = ring_cloud([rng.uniform(5, 6, 50), rng.uniform(5, 6, 8), rng.uniform(5, 6, 11)])
    c = curvature(cloud)
    r = cloud.range_m
    expected = np.zeros(len(r))
    for i in range(5, 45):  # ring 0: [0 + 5, 50 - 5)
        expected[i] = (r[i - 5:i + 6].sum() - 11 * r[i]) ** 2
    expected[63] = (r[58:69].sum() - 11 * r[63]) ** 2  # ring 2 (11 points): only its middle point
    np.testing.assert_allclose(c, expected, rtol=1e-12, atol=1e-12)
    assert extract_features(cloud, FeatureConfig()).curvature.shape == (len(r),)


def test_sector_bounds_integer_arithmetic():
    sp, ep = sector_bounds(np.array([5, 1805, 3000]), np.array([1795, 1811, 3000]), 6)
    # S = 5, E = 1794 (inclusive): sp = (S (6-j) + E j) // 6, ep = (S (5-j) + E (j+1)) // 6 - 1.
    np.testing.assert_array_equal(sp[0], [5, 303, 601, 899, 1197, 1495])
    np.testing.assert_array_equal(ep[0], [302, 600, 898, 1196, 1494, 1793])  # E itself is in no sector
    # S = 1805, E = 1810: every sector has at most one point, so all are skipped (sp >= ep, LeGO-LOAM).
    assert np.all(ep[1] < sp[1]) and np.all(ep[2] < sp[2])
    sp, ep = sector_bounds(np.array([0]), np.array([13]), 4)  # S = 0, E = 12
    np.testing.assert_array_equal(sp[0], [0, 3, 6, 9])
    np.testing.assert_array_equal(ep[0], [2, 5, 8, 11])


def test_counts_are_capped_per_ring_sector():
    cloud = ring_cloud([np.full(1800, 10.0), zigzag(1800)], ground_rings=(0,))
    cfg = FeatureConfig()
    f = extract_features(cloud, cfg)
    assert isinstance(f, Features)
    sec = sector_of(cloud)
    for s in range(12):
        sharp, less, flat = (np.count_nonzero(sec[idx] == s) for idx in (f.sharp, f.less_sharp, f.flat))
        if s < 6:  # ring 0: ground, curvature 0 -> 4 flat, no edges
            assert (sharp, less, flat) == (0, 0, 4)
        else:  # ring 1: ~49 kinks per sector -> 2 sharp, 20 less-sharp, no flat (not ground)
            assert (sharp, less, flat) == (2, 20, 0)
        for idx in (f.less_sharp, f.flat):  # neighbour exclusion: picks are > 5 points apart
            picks = np.sort(idx[sec[idx] == s])
            assert np.all(np.diff(picks) > 5)
    assert set(f.sharp) <= set(f.less_sharp)
    assert np.all(f.curvature[f.less_sharp] > cfg.edge_threshold) and not cloud.ground[f.less_sharp].any()
    assert np.all(f.curvature[f.flat] < cfg.surf_threshold) and cloud.ground[f.flat].all()
    assert f.sharp.dtype == f.less_sharp.dtype == f.flat.dtype == np.int64
    f = extract_features(cloud, FeatureConfig(sharp_per_sector=1, less_sharp_per_sector=3, flat_per_sector=0))
    assert (len(f.sharp), len(f.less_sharp), len(f.flat)) == (6, 18, 0)


def test_less_flat_is_the_voxelised_non_edge_points_of_each_sector():
    cloud = ring_cloud([np.full(1800, 10.0), zigzag(1800), 8.0 + 0.001 * np.arange(900)], ground_rings=(0,))
    cfg = FeatureConfig()
    f = extract_features(cloud, cfg)
    keep = np.flatnonzero(sector_of(cloud) >= 0)
    keep = np.setdiff1d(keep, f.less_sharp)
    groups: dict[tuple, list] = {}
    for i in keep:
        v = np.floor(cloud.xyz[i] * (1.0 / cfg.less_flat_leaf_m)).astype(int)  # PCL: floor(p * 1/leaf)
        groups.setdefault((int(cloud.ring[i]), v[2], v[1], v[0]), []).append(i)
    keys = sorted(groups)  # ring, then z, y, x voxel (PCL VoxelGrid order)
    np.testing.assert_allclose(f.less_flat_xyz, [cloud.xyz[groups[k]].mean(axis=0) for k in keys], atol=1e-12)
    np.testing.assert_allclose(f.less_flat_time_s, [cloud.time_s[groups[k]].mean() for k in keys], atol=1e-15)
    np.testing.assert_array_equal(f.less_flat_ring, [k[0] for k in keys])
    assert f.less_flat_ring.dtype == np.int32 and f.less_flat_xyz.shape == (len(keys), 3)


def test_occluded_background_points_are_not_features():
    # A near object (5 m) in front of a wall (10 m): the wall points next to the object are occluded.
    cloud = ring_cloud([np.r_[np.full(100, 10.0), np.full(100, 5.0), np.full(100, 10.0)]])
    occluded = set(range(94, 100)) | set(range(200, 206))
    f = extract_features(cloud, FeatureConfig())
    assert not occluded & set(f.less_sharp)
    # The object's own edges: 100 exactly; on the right, 196 (sector 3, c = 100) is picked before 199
    # (sector 4) and its neighbour exclusion covers 191..201.
    assert set(f.sharp) == {100, 196}
    f = extract_features(cloud, FeatureConfig(occlusion_m=100.0))  # rejection off: the wall points win
    assert occluded & set(f.less_sharp)
    # A column gap >= occlusion_max_column_gap disables the test (not neighbours on the ring).
    gap = ring_cloud([np.r_[np.full(100, 10.0), np.full(100, 5.0), np.full(100, 10.0)]])
    col = gap.col.copy()
    col[100:] += 20
    gap = SegmentedCloud(**{**gap.__dict__, "col": col})
    assert {99} <= set(extract_features(gap, FeatureConfig()).less_sharp)


def test_parallel_beam_points_are_not_features():
    r = np.full(200, 10.0)
    r[50] = 10.25  # both neighbours differ by 0.25 m > 0.02 * r (< 0.3 m, so not an occlusion)
    cloud = ring_cloud([r])
    assert extract_features(cloud, FeatureConfig()).less_sharp.size == 0
    assert 50 in extract_features(cloud, FeatureConfig(parallel_ratio=1.0)).sharp


def cast_room(sensor=VLP16):
    """Scan inside a convex room: a concave corner ahead at (8, 0), side walls y = +-12, back wall x = -10,
    floor z = -1."""
    s = np.sqrt(0.5)
    planes = [((s, s, 0.0), 8 * s), ((s, -s, 0.0), 8 * s), ((0.0, 1.0, 0.0), 12.0), ((0.0, -1.0, 0.0), 12.0),
              ((-1.0, 0.0, 0.0), 10.0), ((0.0, 0.0, -1.0), 1.0)]
    dirs = sensor.beam_directions()
    t = np.full(dirs.shape[:2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, off in planes:
            tt = off / (dirs @ np.asarray(n))
            t = np.minimum(t, np.where(tt > 1e-9, tt, np.inf))
    ok = t <= sensor.max_range_m
    ring = np.broadcast_to(np.arange(sensor.rings), t.shape)
    time = np.broadcast_to(sensor.column_times()[:, None], t.shape)
    return make_scan(dirs[ok] * t[ok][:, None], ring=ring[ok], time=time[ok])


def test_room_pipeline_finds_the_corner_and_respects_the_caps():
    img = project(cast_room(), VLP16, ProjectionConfig())
    ground = mark_ground(img, VLP16, GroundConfig())
    cloud = segment(img, ground, ground_rows_for(VLP16, GroundConfig()), SegmentationConfig(), VLP16)
    cfg = FeatureConfig()
    f = extract_features(cloud, cfg)
    # The concave corner ahead (azimuth 0 = column 900) is a sharp point on every wall ring.
    wall_rings = [r for r in range(16) if not ground[r, 890:911].any()]
    assert len(wall_rings) >= 10
    for r in wall_rings:
        near = np.abs(cloud.col[f.sharp].astype(int) - 900) <= 2
        assert np.any(near & (cloud.ring[f.sharp] == r)), f"no sharp point at the corner on ring {r}"
    sec = sector_of(cloud)
    for s in np.unique(sec[sec >= 0]):
        assert np.count_nonzero(sec[f.sharp] == s) <= cfg.sharp_per_sector
        assert np.count_nonzero(sec[f.less_sharp] == s) <= cfg.less_sharp_per_sector
        assert np.count_nonzero(sec[f.flat] == s) <= cfg.flat_per_sector
    assert len(f.flat) > 20 and cloud.ground[f.flat].all() and not cloud.ground[f.less_sharp].any()
    assert len(f.less_flat_xyz) > 500
    assert np.all((f.less_flat_time_s >= 0) & (f.less_flat_time_s < VLP16.period_s))


def test_empty_cloud_and_bad_ring_ranges():
    img = project(make_scan(np.zeros((0, 3))), VLP16, ProjectionConfig())
    cloud = segment(img, np.zeros((16, 1800), bool), 7, SegmentationConfig(), VLP16)
    f = extract_features(cloud, FeatureConfig())
    assert f.curvature.shape == (0,) and f.sharp.shape == (0,) and f.less_flat_xyz.shape == (0, 3)
    bad = ring_cloud([np.full(50, 10.0)])
    bad = SegmentedCloud(**{**bad.__dict__, "ring_end": bad.ring_end + 100})
    with pytest.raises(ScanError):
        extract_features(bad, FeatureConfig())
