"""Segmentation: boxes on a floor, column wrap, validity rules, the angle criterion, output layout."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import GroundConfig, ProjectionConfig, SegmentationConfig
from legosm.errors import ScanError
from legosm.frontend import RangeImage, SegmentedCloud, ground_rows_for, mark_ground, project, segment
from legosm.sensors import sensor_preset
from legosm.types import make_scan

VLP16 = sensor_preset("vlp16")
FLOOR = ((0.0, 0.0, 1.0), -1.0)  # z = -1 m: the sensor is 1 m above the floor
BOXES = {  # name: (lo, hi) corners, metres, lidar frame
    "ahead": ((6.0, -0.5, -1.0), (7.0, 0.5, 0.5)),
    "left": ((-0.5, 8.0, -1.0), (0.5, 9.0, 0.5)),
    "behind": ((-7.0, -0.5, -1.0), (-6.0, 0.5, 1.0)),  # straddles the column seam (azimuth 180 deg)
}
SPECK = ((7.04, -7.10, 0.145), (7.10, -7.04, 0.205))  # ~6 cm cube in the air, seen by ring 8 only


def ray_cast(sensor, planes=(), boxes=()):
    """(C, R) hit range and object id (-1 none, 0.. planes, then boxes) of every beam of ``sensor``."""
    dirs = sensor.beam_directions()
    t = np.full(dirs.shape[:2], np.inf)
    obj = np.full(dirs.shape[:2], -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cands = [np.where(tt > 1e-9, tt, np.inf) for tt in (off / (dirs @ np.asarray(n, float)) for n, off in planes)]
        for lo, hi in boxes:
            t1, t2 = (np.asarray(lo) / dirs), (np.asarray(hi) / dirs)
            near = np.max(np.minimum(t1, t2), axis=-1)
            far = np.min(np.maximum(t1, t2), axis=-1)
            cands.append(np.where((far >= near) & (near > 1e-9), near, np.inf))
    for k, tt in enumerate(cands):
        closer = tt < t
        t[closer], obj[closer] = tt[closer], k
    obj[t > sensor.max_range_m] = -1
    return dirs, t, obj


def scene_image(sensor=VLP16, boxes=tuple(BOXES.values()) + (SPECK,)):
    """(image, ground mask, object id per pixel) of a floor with boxes, ray-cast with ``sensor``."""
    dirs, t, obj = ray_cast(sensor, [FLOOR], boxes)
    ok = obj >= 0
    ring = np.broadcast_to(np.arange(sensor.rings), t.shape)
    scan = make_scan(dirs[ok] * t[ok][:, None], ring=ring[ok],
                     time=np.broadcast_to(sensor.column_times()[:, None], t.shape)[ok])
    img = project(scan, sensor, ProjectionConfig())
    pix_obj = np.where(img.valid, obj[ok][np.maximum(img.index, 0)], -1)
    return img, mark_ground(img, sensor, GroundConfig()), pix_obj


def blob_image(pixels, ranges, sensor=VLP16):
    """RangeImage with points at the (row, col) ``pixels`` on the sensor's beams at ``ranges``."""
    R, C = sensor.rings, sensor.columns
    rows, cols = np.asarray(pixels).T
    az = (cols - C // 2) * (2 * np.pi / C)
    el = np.deg2rad(np.asarray(sensor.elevations_deg))[rows]
    r = np.broadcast_to(np.asarray(ranges, dtype=float), rows.shape)
    xyz = np.zeros((R, C, 3), np.float32)
    xyz[rows, cols] = (r[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1))
    rng = np.zeros((R, C), np.float32)
    rng[rows, cols] = r
    index = np.full((R, C), -1, np.int32)
    index[rows, cols] = np.arange(len(rows))
    return RangeImage(range_m=rng, xyz=xyz, time_s=np.zeros((R, C), np.float32), index=index)


def test_boxes_on_a_floor_give_one_cluster_each_and_the_speck_is_an_outlier():
    img, ground, pix_obj = scene_image()
    cloud = segment(img, ground, 7, SegmentationConfig(), VLP16)
    assert isinstance(cloud, SegmentedCloud)
    lab = cloud.labels_image
    assert cloud.n_clusters == 3
    assert ground[pix_obj == 0].mean() > 0.99  # the floor is ground ...
    assert not (lab[pix_obj == 0] > 0).any()  # ... and never clustered
    ids = []
    for k in range(1, 4):  # box k is object k (object 0 is the floor)
        box = (pix_obj == k) & ~ground
        assert box.sum() >= 30
        ids.append(np.unique(lab[box]))
        assert len(ids[-1]) == 1 and ids[-1][0] >= 1
    assert sorted(int(i[0]) for i in ids) == [1, 2, 3]
    speck = pix_obj == 4
    assert 1 <= speck.sum() < 5
    assert np.all(lab[speck] == -1)
    # The seam box holds pixels on both sides of column 0 under one id.
    behind = np.nonzero((pix_obj == 3) & ~ground)[1]
    assert behind.min() == 0 and behind.max() == img.cols - 1
    # Ids follow the first pixel in row-major order (LeGO-LOAM's seed order).
    firsts = [np.flatnonzero(lab.reshape(-1) == i)[0] for i in (1, 2, 3)]
    assert firsts == sorted(firsts)


def test_column_wrap_joins_a_box_split_across_the_seam():
    img, ground, pix_obj = scene_image(boxes=(BOXES["behind"],))
    cloud = segment(img, ground, 7, SegmentationConfig(), VLP16)
    assert cloud.n_clusters == 1
    box = (pix_obj == 1) & ~ground
    assert np.all(cloud.labels_image[box] == 1)
    assert np.all(cloud.labels_image[~box] <= 0)


def test_without_a_sensor_the_beam_spacing_is_estimated_from_the_image():
    img, ground, _ = scene_image()
    a = segment(img, ground, 7, SegmentationConfig(), VLP16)
    b = segment(img, ground, 7, SegmentationConfig())
    np.testing.assert_array_equal(a.labels_image, b.labels_image)


def test_validity_rules():
    blobs = {
        "5 in 3 rows": [(9, 100), (10, 100), (11, 100), (10, 101), (10, 102)],
        "5 in 2 rows": [(9, 200), (9, 201), (9, 202), (10, 200), (10, 201)],
        "30 in 1 row": [(12, c) for c in range(300, 330)],
        "29 in 1 row": [(12, c) for c in range(400, 429)],
        "4 in 4 rows": [(r, 500) for r in range(9, 13)],
    }
    pixels = [p for v in blobs.values() for p in v]
    img = blob_image(pixels, 5.0)
    ground = np.zeros((img.rows, img.cols), bool)
    cloud = segment(img, ground, 7, SegmentationConfig(), VLP16)
    lab = cloud.labels_image
    got = {name: set(int(lab[r, c]) for r, c in v) for name, v in blobs.items()}
    assert got == {"5 in 3 rows": {1}, "5 in 2 rows": {-1}, "30 in 1 row": {2}, "29 in 1 row": {-1},
                   "4 in 4 rows": {-1}}
    assert cloud.n_clusters == 2 and len(cloud.range_m) == 35
    # Outliers above the ground rows in every 5th column.
    out = {(int(r), int(c)) for r, c in zip(*np.nonzero(lab == -1)) if r > 7 and c % 5 == 0}
    assert len(cloud.outlier_xyz) == len(out) == len(cloud.outlier_ring) == len(cloud.outlier_time_s) > 0
    cfg = SegmentationConfig(min_valid_rows=2, min_cluster_points=29)
    lab = segment(img, ground, 7, cfg, VLP16).labels_image
    assert (lab[9, 200] > 0) and (lab[12, 400] > 0) and lab[9, 500] == -1


@pytest.mark.parametrize("beta_deg,joined", [(61.0, True), (59.0, False)])
def test_angle_criterion_between_horizontal_and_vertical_neighbours(beta_deg, joined):
    cfg = SegmentationConfig(min_cluster_points=1)
    ground = np.zeros((16, 1800), bool)
    d2, beta = 5.0, np.deg2rad(beta_deg)
    for phi, pixels in ((2 * np.pi / 1800, [(10, 50), (10, 51)]),  # horizontal: the column step
                        (np.deg2rad(2.0), [(10, 50), (11, 50)])):  # vertical: VLP-16 beam spacing
        d1 = d2 * np.cos(phi) + d2 * np.sin(phi) / np.tan(beta)  # so that atan2(d2 sin, d1 - d2 cos) = beta
        for ranges in ([d2, d1], [d1, d2]):
            cloud = segment(blob_image(pixels, ranges), ground, 7, cfg, VLP16)
            assert cloud.n_clusters == (1 if joined else 2)
    # Columns wrap: the last and first columns are neighbours; rows do not wrap.
    cloud = segment(blob_image([(10, 0), (10, 1799)], 5.0), ground, 7, cfg, VLP16)
    assert cloud.n_clusters == 1
    cloud = segment(blob_image([(0, 7), (15, 7)], 5.0), ground, 7, cfg, VLP16)
    assert cloud.n_clusters == 2


def test_segmented_cloud_layout():
    img, ground, _ = scene_image()
    cloud = segment(img, ground, ground_rows_for(VLP16, GroundConfig()), SegmentationConfig(), VLP16)
    n = len(cloud.range_m)
    assert cloud.xyz.shape == (n, 3) and cloud.xyz.dtype == np.float64
    assert cloud.range_m.dtype == np.float64 and cloud.time_s.dtype == np.float64
    assert cloud.ring.dtype == np.int32 and cloud.col.dtype == np.int32 and cloud.label.dtype == np.int32
    assert cloud.ground.dtype == bool and cloud.labels_image.dtype == np.int32
    assert cloud.ring_start.dtype == np.int64 and cloud.ring_end.dtype == np.int64
    # Ring-major, column order inside a ring.
    key = cloud.ring.astype(np.int64) * img.cols + cloud.col
    assert np.all(np.diff(key) > 0)
    np.testing.assert_allclose(cloud.xyz, img.xyz[cloud.ring, cloud.col])
    np.testing.assert_allclose(cloud.range_m, img.range_m[cloud.ring, cloud.col])
    np.testing.assert_allclose(cloud.time_s, img.time_s[cloud.ring, cloud.col])
    # Ground: label 0, thinned to every 5th column except the first / last 5 columns.
    assert np.all(cloud.label[cloud.ground] == 0) and np.all(cloud.label[~cloud.ground] >= 1)
    np.testing.assert_array_equal(cloud.label[~cloud.ground], cloud.labels_image[cloud.ring, cloud.col][~cloud.ground])
    c = np.arange(img.cols)
    kept_cols = (c % 5 == 0) | (c < 5) | (c >= img.cols - 5)
    assert kept_cols[cloud.col[cloud.ground]].all()
    assert cloud.ground.sum() == ground[:, kept_cols].sum()
    assert (~cloud.ground).sum() == (cloud.labels_image > 0).sum()
    # Curvature ranges: 5 points in from each end of every ring.
    for r in range(img.rows):
        idx = np.flatnonzero(cloud.ring == r)
        if len(idx) > 10:
            assert (cloud.ring_start[r], cloud.ring_end[r]) == (idx[0] + 5, idx[-1] + 1 - 5)
        else:
            assert cloud.ring_end[r] == cloud.ring_start[r]
    # Outliers: invalid-cluster pixels above the ground rows, every 5th column.
    rr, cc = np.nonzero((cloud.labels_image == -1) & (np.arange(img.rows)[:, None] > 7) & (c % 5 == 0)[None, :])
    np.testing.assert_array_equal(cloud.outlier_ring, rr)
    np.testing.assert_allclose(cloud.outlier_xyz, img.xyz[rr, cc])


def test_empty_image_and_bad_mask():
    img = blob_image(np.zeros((0, 2), int), 5.0)
    cloud = segment(img, np.zeros((16, 1800), bool), 7, SegmentationConfig(), VLP16)
    assert len(cloud.range_m) == 0 and cloud.n_clusters == 0 and len(cloud.ring_start) == 16
    assert np.all(cloud.ring_start == cloud.ring_end)
    with pytest.raises(ScanError):
        segment(img, np.zeros((16, 10), bool), 7, SegmentationConfig(), VLP16)
