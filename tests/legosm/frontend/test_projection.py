"""Range-image projection: known pixels, ring sources, range cuts, last point wins."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import ProjectionConfig
from legosm.errors import ScanError
from legosm.frontend import RangeImage, project
from legosm.sensors import sensor_preset
from legosm.types import make_scan


@pytest.fixture
def vlp16():
    return sensor_preset("vlp16")


def point(range_m, az_deg, el_deg):
    az, el = np.deg2rad(az_deg), np.deg2rad(el_deg)
    return range_m * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def test_points_at_known_azimuth_and_elevation_land_in_expected_pixels(vlp16):
    # (azimuth deg, elevation deg, ring) -> expected (row, col); forward = col 900, left grows.
    cases = [(0.0, -15.0, 0, 900), (90.0, -1.0, 7, 1350), (-90.0, 1.0, 8, 450), (180.0, 15.0, 15, 0),
             (0.2, 3.0, 9, 901), (-0.2, 3.0, 9, 899), (45.0, 5.0, 10, 1125), (-179.8, -3.0, 6, 1)]
    xyz = np.array([point(10.0, a, e) for a, e, _, _ in cases])
    ring = [r for _, _, r, _ in cases]
    scan = make_scan(xyz, ring=ring, time=np.arange(len(cases)) * 0.01)
    img = project(scan, vlp16, ProjectionConfig(ring_source="field"))
    assert isinstance(img, RangeImage)
    assert (img.rows, img.cols) == (16, 1800)
    assert img.range_m.dtype == np.float32 and img.xyz.dtype == np.float32
    assert img.time_s.dtype == np.float32 and img.index.dtype == np.int32
    assert img.valid.sum() == len(cases)
    for i, (_, _, row, col) in enumerate(cases):
        assert img.index[row, col] == i
        assert img.range_m[row, col] == pytest.approx(10.0, abs=1e-4)
        np.testing.assert_allclose(img.xyz[row, col], xyz[i], atol=1e-5)
        assert img.time_s[row, col] == pytest.approx(i * 0.01)
    assert np.all(img.range_m[~img.valid] == 0) and np.all(img.index[~img.valid] == -1)


def test_full_ray_cast_sweep_fills_every_pixel_in_firing_order():
    for name in ("vlp16", "os1-64"):
        sensor = sensor_preset(name)
        dirs = sensor.beam_directions()  # (C, R, 3), column k fires at azimuth scan_start - k * step
        C, R = dirs.shape[:2]
        xyz = (dirs * 8.0).reshape(-1, 3)  # a cylinder-like shell: every ray hits at 8 m
        ring = np.tile(np.arange(R), C)
        scan = make_scan(xyz, ring=ring, time=np.repeat(sensor.column_times(), R))
        img = project(scan, sensor, ProjectionConfig())
        assert img.valid.all()
        k = np.arange(C)
        # scan_start 180 deg: az = pi - k*step -> col = (C/2 - k + C/2) mod C = (C - k) mod C.
        expected_col = (C - k) % C
        np.testing.assert_array_equal(img.index[0, expected_col], k * R)
        np.testing.assert_array_equal(img.index[R - 1, expected_col], k * R + R - 1)
        np.testing.assert_allclose(img.range_m, 8.0, atol=1e-4)


def test_ring_field_versus_elevation(vlp16):
    el = np.array([-15.0, -3.0, 1.0, 13.0])
    xyz = np.array([point(10.0, 30.0 * i, e) for i, e in enumerate(el)])
    geometric_rows = np.array([0, 6, 8, 14])
    wrong_ring = np.array([5, 5, 5, 5])
    scan = make_scan(xyz, ring=wrong_ring)
    by_field = project(scan, vlp16, ProjectionConfig(ring_source="field"))
    by_elev = project(scan, vlp16, ProjectionConfig(ring_source="elevation"))
    by_auto = project(scan, vlp16, ProjectionConfig(ring_source="auto"))
    assert set(np.nonzero(by_field.valid)[0]) == {5}
    rows_e = np.nonzero(by_elev.valid)[0]
    assert sorted(rows_e) == sorted(geometric_rows)
    np.testing.assert_array_equal(by_auto.index, by_field.index)  # rings present: auto = field
    # All rings 0 on a 16-beam sensor: auto falls back to the elevation.
    no_ring = make_scan(xyz)
    np.testing.assert_array_equal(project(no_ring, vlp16, ProjectionConfig()).index, by_elev.index)
    # A single-beam sensor keeps ring 0 from the field.
    one = sensor_preset("vlp16", rings=1, elevations_deg=(0.0,))
    assert project(no_ring, one, ProjectionConfig()).valid.sum() == 4


def test_range_cuts_and_rows_outside_the_image_are_dropped(vlp16):
    xyz = np.array([point(r, 10.0 * i, -15.0) for i, r in enumerate([0.5, 0.99, 1.01, 50.0, 99.0, 100.5])])
    xyz = np.vstack([xyz, np.zeros(3), point(5.0, 80.0, -15.0)])
    ring = np.array([0, 0, 0, 0, 0, 0, 0, 16])  # the origin point has range 0; ring 16 is out of the image
    scan = make_scan(xyz, ring=ring)
    img = project(scan, vlp16, ProjectionConfig(ring_source="field"))
    assert sorted(img.index[img.valid]) == [2, 3, 4]  # >= min 1.0 m and <= the sensor's max 100 m
    img = project(scan, vlp16, ProjectionConfig(ring_source="field", min_range_m=0.0, max_range_m=60.0))
    assert sorted(img.index[img.valid]) == [0, 1, 2, 3]


def test_last_point_in_scan_order_wins(vlp16):
    xyz = np.array([point(5.0, 0.0, -1.0), point(7.0, 0.01, -1.0), point(6.0, -0.05, -1.0), point(9.0, 30, -1.0)])
    scan = make_scan(xyz, ring=[7, 7, 7, 7], time=[0.0, 0.01, 0.02, 0.03])
    img = project(scan, vlp16, ProjectionConfig(ring_source="field"))
    assert img.valid.sum() == 2
    assert img.index[7, 900] == 2
    assert img.range_m[7, 900] == pytest.approx(6.0, abs=1e-5)
    assert img.time_s[7, 900] == pytest.approx(0.02)


def test_empty_scan_gives_an_empty_image_and_bad_input_raises(vlp16):
    img = project(make_scan(np.zeros((0, 3))), vlp16, ProjectionConfig())
    assert img.valid.sum() == 0 and img.range_m.shape == (16, 1800)
    with pytest.raises(ScanError):
        project(np.zeros((10, 3)), vlp16, ProjectionConfig())
    bad = make_scan(np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(ScanError):
        project(bad, vlp16, ProjectionConfig())
