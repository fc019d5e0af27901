"""The drivable floor (legosm.maps.drivable_floor): wheel stops and kerbs are not floor; bumps, grades and drains
are. Synthetic voxel clouds at 0.05 m, world frame."""
from __future__ import annotations

import numpy as np

from legosm.config import GroundPlaneConfig
from legosm.maps.drivable_floor import drivable_ground
from legosm.maps.ground_plane import fit_ground

RES = 0.05


def _grid(x0, x1, y0, y1, z):
    x, y = np.meshgrid(np.arange(x0, x1, RES) + RES / 2, np.arange(y0, y1, RES) + RES / 2, indexing="ij")
    x, y = x.ravel(), y.ravel()
    return np.column_stack([x, y, z(x, y) if callable(z) else np.full(x.size, z)])


def _face(x0, x1, y, z0, z1):
    x, z = np.meshgrid(np.arange(x0, x1, RES) + RES / 2, np.arange(z0, z1, RES) + RES / 2, indexing="ij")
    return np.column_stack([x.ravel(), np.full(x.size, y), z.ravel()])


def _scene(grade=0.0):
    """A 12 x 8 m floor (optionally on a grade along x) with a wheel stop (0.12 m), a kerb with a walkway behind it
    (0.15 m), a speed bump (0.08 m) and a drain channel (0.08 m deep)."""
    slope = np.tan(np.radians(grade))
    fz = lambda x, y: slope * x  # noqa: E731
    floor = _grid(0, 12, 0, 6.5, fz)
    drain = (floor[:, 0] > 8.0) & (floor[:, 0] < 8.25)
    floor[drain, 2] -= 0.08
    bump = (np.abs(floor[:, 0] - 4.0) < 0.225) & (floor[:, 1] > 0.5) & (floor[:, 1] < 5.5)  # clear of the kerb
    r = 0.356
    floor[bump, 2] += np.sqrt(r ** 2 - (floor[bump, 0] - 4.0) ** 2) - (r - 0.08)
    walkway = _grid(0, 12, 6.5, 8, lambda x, y: fz(x, y) + 0.15)
    kerb = _face(0, 12, 6.5, 0.0, 0.15)
    kerb[:, 2] += slope * kerb[:, 0]
    stop = _grid(2.0, 3.8, 3.0, 3.15, lambda x, y: fz(x, y) + 0.12)
    parts = {"floor": floor, "walkway": walkway, "kerb": kerb, "stop": stop}
    xyz = np.concatenate(list(parts.values()))
    which = np.concatenate([np.full(len(v), k) for k, v in parts.items()])
    route = np.column_stack([np.linspace(0.5, 11.5, 23), np.full(23, 1.5), slope * np.linspace(0.5, 11.5, 23) + 0.7])
    return xyz, which, route, {"bump": bump, "drain": drain}


def _drivable(xyz, route):
    cfg = GroundPlaneConfig()
    gf = fit_ground(xyz, route, cfg)
    return gf.ground, drivable_ground(xyz, gf.ground, gf.height_above(xyz, gf.piece), RES, cfg.step_m, route)


def test_gpf_alone_takes_wheel_stops_and_the_walkway_for_floor_the_drivable_floor_does_not():
    xyz, which, route, _ = _scene()
    gpf, drive = _drivable(xyz, route)
    assert gpf[which == "stop"].mean() > 0.9  # within GPF's 0.12 m
    assert drive[which == "stop"].mean() < 0.05
    assert drive[which == "walkway"].mean() < 0.05
    assert drive[which == "floor"].mean() > 0.99


def test_bumps_drains_and_a_grade_stay_floor():
    for grade in (0.0, 3.0):
        xyz, which, route, m = _scene(grade)
        _, drive = _drivable(xyz, route)
        floor = drive[which == "floor"]
        assert floor[m["bump"]].mean() > 0.95, grade
        assert floor[m["drain"]].mean() > 0.95, grade
        assert drive[which == "stop"].mean() < 0.05, grade
