"""Ground marking: presets of ground_rows, tilted planes, walls, mount angle, empty pixels."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import GroundConfig, ProjectionConfig
from legosm.errors import ScanError
from legosm.frontend import ground_rows_for, mark_ground, project
from legosm.sensors import SensorSpec, sensor_preset
from legosm.types import make_scan


def cast_planes(sensor, planes):
    """Scan of the first hit of every beam on planes given as (normal, offset): n . p = offset."""
    dirs = sensor.beam_directions()  # (C, R, 3)
    t = np.full(dirs.shape[:2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, off in planes:
            tt = off / (dirs @ np.asarray(n, dtype=float))
            t = np.minimum(t, np.where(tt > 1e-9, tt, np.inf))
    ok = t <= sensor.max_range_m
    ring = np.broadcast_to(np.arange(sensor.rings), t.shape)
    return make_scan(dirs[ok] * t[ok][:, None], ring=ring[ok])


def tilted_floor(deg, height=1.0):
    """Plane through (0, 0, -height) rising by ``deg`` towards +x: z = -height + x tan(deg)."""
    a = np.deg2rad(deg)
    return (-np.sin(a), 0.0, np.cos(a)), -height * np.cos(a)


def image_and_ground(sensor, planes, cfg=GroundConfig()):
    img = project(cast_planes(sensor, planes), sensor, ProjectionConfig())
    return img, mark_ground(img, sensor, cfg)


def azimuth_deg_of_columns(cols):
    return (np.arange(cols) - cols // 2) * 360.0 / cols


def test_ground_rows_presets_fallback_override_and_clamp():
    assert ground_rows_for(sensor_preset("vlp16"), GroundConfig()) == 7
    assert ground_rows_for(sensor_preset("hdl32e"), GroundConfig()) == 20
    assert ground_rows_for(sensor_preset("os1-64"), GroundConfig()) == 15
    custom = SensorSpec(rings=4, elevations_deg=(-10.0, -5.0, 0.0, 5.0), columns=360, rate_hz=10.0,
                        min_range_m=0.5, max_range_m=50.0)
    assert ground_rows_for(custom, GroundConfig()) == 1  # two beams below 0 deg, minus 1
    assert ground_rows_for(custom, GroundConfig(ground_rows=2)) == 2
    assert ground_rows_for(custom, GroundConfig(ground_rows=100)) == 3  # at most rings - 1
    up = custom.model_copy(update={"elevations_deg": (1.0, 2.0, 3.0, 4.0)})
    assert ground_rows_for(up, GroundConfig()) == 1  # at least 1
    renamed = sensor_preset("vlp16").model_copy(update={"name": "mine16"})
    assert ground_rows_for(renamed, GroundConfig()) == 7  # no preset: 8 beams below 0 deg, minus 1


def test_level_and_gently_tilted_floor_is_all_ground():
    sensor = sensor_preset("vlp16")
    for deg in (0.0, 5.0, -5.0):
        img, ground = image_and_ground(sensor, [tilted_floor(deg)])
        v = img.valid
        # A pixel of rows 0..7 is ground iff it has a valid vertical neighbour inside rows 0..7.
        expected = np.zeros_like(v)
        expected[:8] = v[:8] & (np.vstack([v[1:8], np.zeros((1, v.shape[1]), bool)])
                                | np.vstack([np.zeros((1, v.shape[1]), bool), v[:7]]))
        np.testing.assert_array_equal(ground, expected)
        assert expected[:8].sum() >= 0.95 * v[:8].sum() > 0
        assert not ground[8:].any()


def test_steep_plane_is_not_ground_along_its_slope():
    sensor = sensor_preset("vlp16")
    img, ground = image_and_ground(sensor, [tilted_floor(20.0)])
    az = azimuth_deg_of_columns(img.cols)
    ahead = np.abs(az) <= 45.0  # slope seen along the beam: atan(tan 20 cos az) > 14 deg
    assert img.valid[:8, ahead].all()
    assert not ground[:, ahead].any()
    side = (np.abs(az) >= 85.0) & (np.abs(az) <= 90.0)  # along its contour lines the plane is ~level
    assert ground[:8, side].all()


def test_mount_angle_shifts_the_reference_slope():
    sensor = sensor_preset("vlp16")
    img, ground = image_and_ground(sensor, [tilted_floor(20.0)], GroundConfig(mount_angle_deg=20.0))
    az = azimuth_deg_of_columns(img.cols)
    ahead = np.abs(az) <= 20.0
    side = (np.abs(az) >= 85.0) & (np.abs(az) <= 90.0)
    assert ground[:8, ahead].all()
    assert not ground[:, side].any()


def test_wall_is_not_ground():
    sensor = sensor_preset("vlp16")
    img, ground = image_and_ground(sensor, [((1.0, 0.0, 0.0), 5.0)])
    assert img.valid[:8].sum() > 1000
    assert not ground.any()


def test_the_foot_of_a_corridor_wall_is_not_ground():
    """Floor 0.745 m down, walls 0.85 m left and 1.15 m right (the loop corridor seen from a rig): LeGO-LOAM's
    pair test passes the floor point and the wall hit just above it at 7-24 m range; the upper check (an option,
    off by default: no measured gain, see GroundConfig.upper_check) drops what rises more than 5 cm."""
    sensor = sensor_preset("vlp16")
    planes = [((0.0, 0.0, -1.0), 0.745), ((0.0, 1.0, 0.0), 0.85), ((0.0, -1.0, 0.0), 1.15)]
    img = project(cast_planes(sensor, planes), sensor, ProjectionConfig())
    z = img.xyz[..., 2]
    lego = mark_ground(img, sensor, GroundConfig())
    ours = mark_ground(img, sensor, GroundConfig(upper_check=True))
    assert np.count_nonzero(lego & (z > -0.69)) > 10  # the wall feet LeGO-LOAM's rule calls ground
    assert not np.any(ours & (z > -0.69))
    floor = img.valid & (np.abs(z + 0.745) < 1e-6)
    assert np.count_nonzero(ours) >= 0.9 * np.count_nonzero(lego & floor)  # the floor itself stays ground


def test_empty_pixel_invalidates_the_pair():
    sensor = sensor_preset("vlp16")
    el = np.deg2rad(np.asarray(sensor.elevations_deg))
    rows = np.array([0, 2, 4])  # floor hits of rows 0, 2, 4 at azimuth 0, rows 1 and 3 missing
    x = 1.0 / np.tan(-el[rows])
    scan = make_scan(np.stack([x, np.zeros(3), -np.ones(3)], axis=1), ring=rows)
    img = project(scan, sensor, ProjectionConfig())
    assert img.valid.sum() == 3
    assert not mark_ground(img, sensor, GroundConfig()).any()
    rows = np.arange(5)
    x = 1.0 / np.tan(-el[rows])
    scan = make_scan(np.stack([x, np.zeros(5), -np.ones(5)], axis=1), ring=rows)
    ground = mark_ground(project(scan, sensor, ProjectionConfig()), sensor, GroundConfig())
    assert ground[:5, 900].all() and ground.sum() == 5


def test_image_of_another_sensor_raises():
    img = project(make_scan(np.zeros((0, 3))), sensor_preset("vlp16"), ProjectionConfig())
    with pytest.raises(ScanError):
        mark_ground(img, sensor_preset("hdl32e"), GroundConfig())
