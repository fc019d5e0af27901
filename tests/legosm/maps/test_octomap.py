"""OctoMap of map keyframes (legosm.maps.octomap) and its 2-D projection (legosm.maps.grid): free-space
clearing of a pedestrian, OctoMap's log-odds arithmetic, and the .bt round trip.

Scene: a 10 m x 4 m room (x -1.025..8.975, y -2.025..1.975: the walls lie on voxel centres so no return
sits on a 5 cm voxel boundary), 3 m walls, no ceiling, floor z = 0. A 16-ring (-15..15 deg, 2 deg) x
360-column lidar at 0.75 m, yawed by 0.2 rad, waits at (0.5, 0): a robot stopped while a pedestrian
(a 0.5 x 0.5 x 1.7 m box at x 2.775..3.275, y 0.275..0.775) stands there for 3 keyframes, then leaves;
later rays pass through its place to the floor and the far wall. Returns are cast analytically.
"""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import OctoMapConfig
from legosm.errors import FormatError
from legosm.io.mapserver import FREE, OCCUPIED
from legosm.maps.grid import floor_map, project_grid
from legosm.maps.octomap import POINT_GROUND, POINT_OBSTACLE, build_octomap, octree_leaves, read_bt, serialise_bt
from legosm.maps.pointcloud import MapKeyframes

X0, X1, Y0, Y1, WALL_H = -1.025, 8.975, -2.025, 1.975, 3.0
BOX_LO, BOX_HI = np.array([2.775, 0.275, 0.0]), np.array([3.275, 0.775, 1.7])
SENSOR, YAW = np.array([0.5, 0.0, 0.75]), 0.2
BAND = (0.1, 1.0)
S_FLOOR, S_WALL, S_BOX = 0, 1, 2


def _logit(p):
    return float(np.log(p / (1 - p)))


def _directions(columns=360):
    el = np.radians(np.arange(-15.0, 16.0, 2.0))
    az = np.radians(np.arange(columns) * 360.0 / columns)
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


def cast(origin, dirs, box):
    """World returns (M, 3) of rays from ``origin`` and the surface each hit (floor, wall, box)."""
    hits = []
    with np.errstate(divide="ignore", invalid="ignore"):
        hits.append(np.where(dirs[:, 2] < 0, -origin[2] / dirs[:, 2], np.inf))
        for axis, plane in ((0, X0), (0, X1), (1, Y0), (1, Y1)):
            t = (plane - origin[axis]) / dirs[:, axis]
            z = origin[2] + t * dirs[:, 2]
            hits.append(np.where((t > 0) & (z >= 0) & (z <= WALL_H), t, np.inf))
        t_wall = np.min(hits[1:], axis=0)
        t_box = np.full(len(dirs), np.inf)
        if box:
            t1, t2 = (BOX_LO - origin) / dirs, (BOX_HI - origin) / dirs
            t_in, t_out = np.max(np.minimum(t1, t2), axis=1), np.min(np.maximum(t1, t2), axis=1)
            t_box = np.where((t_out >= t_in) & (t_in > 0), t_in, np.inf)
    t = np.stack([hits[0], t_wall, t_box], axis=1)
    surface, t = np.argmin(t, axis=1), np.min(t, axis=1)
    ok = np.isfinite(t)
    return origin + t[ok, None] * dirs[ok], surface[ok]


def make_keyframes(n_box, n_free, columns=360):
    """Map keyframes: ``n_box`` with the pedestrian, then ``n_free`` without; all from the same pose."""
    T = np.eye(4)
    c, s = np.cos(YAW), np.sin(YAW)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = SENSOR
    dirs = _directions(columns)
    clouds, surfaces = [], []
    for k in range(n_box + n_free):
        world, surf = cast(SENSOR, dirs, box=k < n_box)
        clouds.append((world - SENSOR) @ T[:3, :3])  # lidar frame
        surfaces.append(surf)
    n = n_box + n_free
    kf = MapKeyframes.from_clouds(np.arange(n) * 10, np.arange(n) * 1.0, [T] * n, clouds)
    return kf, np.concatenate(surfaces)


def project(kf, tree):
    """The occupancy grid (band 0.1..1.0 m above the floor of the ground points) and the leaves it used."""
    world = kf.world_points()
    ground = world[:, 2] < 0.05
    floor = floor_map(world[ground], world, 0.05)
    leaves = octree_leaves(tree, (BAND[0] - 0.05, BAND[1] + 0.05))
    return project_grid(leaves, floor, BAND), leaves


def labels(kf):
    return np.where(kf.world_points()[:, 2] < 0.05, POINT_GROUND, POINT_OBSTACLE)


def cells_of(grid, xyz):
    """Unique (i, j) cells holding points at band height."""
    band = (xyz[:, 2] >= BAND[0]) & (xyz[:, 2] <= BAND[1])
    return np.unique(grid.world_to_cell(xyz[band, :2]), axis=0)


def footprint(grid):
    X, Y = grid.cell_centers()
    return (X > BOX_LO[0]) & (X < BOX_HI[0]) & (Y > BOX_LO[1]) & (Y < BOX_HI[1])


@pytest.fixture(scope="module")
def seen3_gone7():
    kf, surface = make_keyframes(3, 7)
    return kf, surface, build_octomap(kf, labels(kf), OctoMapConfig())


def test_clearing_erases_the_pedestrian_and_keeps_the_walls(seen3_gone7):
    """Seen in 3 keyframes, gone in 7: all 100 cells under the pedestrian are FREE; every wall cell OCCUPIED."""
    kf, surface, tree = seen3_gone7
    grid, _ = project(kf, tree)
    world = kf.world_points()
    under = footprint(grid)
    assert under.sum() == 100
    assert np.all(grid.data[under] == FREE)
    wall = cells_of(grid, world[surface == S_WALL])
    assert len(wall) > 300
    assert np.all(grid.data[wall[:, 0], wall[:, 1]] == OCCUPIED)
    box = cells_of(grid, world[surface == S_BOX])
    assert len(box) >= 9 and np.all(grid.data[box[:, 0], box[:, 1]] == FREE)


def test_three_hits_outlast_six_misses():
    """With OctoMap's prob_hit 0.7 (legosm's default is 0.55), seen in 3 keyframes, gone in 6: the box-face voxels
    crossed once per later keyframe keep log-odds 3 logit(0.7) + 6 logit(0.4) = +0.109 > 0, so their cells stay
    OCCUPIED (7 later keyframes are needed)."""
    kf, _ = make_keyframes(3, 6)
    tree = build_octomap(kf, labels(kf), OctoMapConfig(prob_hit=0.7))
    grid, lv = project(kf, tree)
    under = footprint(grid)
    assert 0 < (grid.data[under] == OCCUPIED).sum() < under.sum()
    expect = 3 * _logit(0.7) + 6 * _logit(0.4)
    assert expect == pytest.approx(0.1091, abs=1e-4)
    near_box = np.all((lv.center >= BOX_LO - 0.03) & (lv.center <= BOX_HI + 0.03), axis=1) & lv.occupied
    assert near_box.any()
    assert np.allclose(tree.log_odds(lv.center[near_box]), expect, atol=1e-4)


def test_without_clearing_the_pedestrian_stays():
    """clearing=False: only endpoints are inserted, so every cell that held box returns stays OCCUPIED."""
    kf, surface = make_keyframes(3, 7)
    tree = build_octomap(kf, labels(kf), OctoMapConfig(clearing=False))
    grid, _ = project(kf, tree)
    world = kf.world_points()
    box = cells_of(grid, world[surface == S_BOX])
    assert len(box) >= 9 and np.all(grid.data[box[:, 0], box[:, 1]] == OCCUPIED)
    wall = cells_of(grid, world[surface == S_WALL])
    assert np.all(grid.data[wall[:, 0], wall[:, 1]] == OCCUPIED)
    assert octree_leaves(tree).occupied.all()  # no ray ever made a voxel free


def test_bt_round_trip(tmp_path):
    """serialise_bt bytes written to a file read back (pyoctomap) with the same leaves and occupied voxels."""
    kf, _ = make_keyframes(1, 1, columns=60)
    tree = build_octomap(kf, labels(kf), OctoMapConfig())
    data = serialise_bt(tree)  # prunes the tree in place and makes it maximum-likelihood
    assert isinstance(data, bytes) and data.startswith(b"# Octomap OcTree binary file")
    a = octree_leaves(tree)
    assert a.occupied.sum() > 100 and (~a.occupied).sum() > 1000
    path = tmp_path / "octomap.bt"
    path.write_bytes(data)
    back = read_bt(path)
    b = octree_leaves(back)
    assert back.getResolution() == pytest.approx(0.05)
    assert back.getNumLeafNodes() == tree.getNumLeafNodes() == len(b.size) == len(a.size)
    assert b.occupied.sum() == a.occupied.sum()
    key = lambda lv: np.lexsort(np.column_stack([lv.center, lv.size]).T)  # noqa: E731
    ia, ib = key(a), key(b)
    assert np.allclose(a.center[ia], b.center[ib]) and np.array_equal(a.occupied[ia], b.occupied[ib])


def test_read_bt_rejects_missing_and_garbage_files(tmp_path):
    """read_bt raises FormatError naming the file for a missing file and for bytes that are not a .bt."""
    missing = tmp_path / "nothere.bt"
    with pytest.raises(FormatError, match="nothere.bt"):
        read_bt(missing)
    garbage = tmp_path / "garbage.bt"
    garbage.write_bytes(b"this is not an octree\n" + bytes(range(256)) * 4)
    with pytest.raises(FormatError, match="garbage.bt"):
        read_bt(garbage)


def test_a_floor_return_only_clears():
    """A ground return (1.25 m away) clears its ray and its own voxel: the octree holds no occupied voxel."""
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.75]
    kf = MapKeyframes.from_clouds([0], [0.0], [T], [np.array([[1.0, 0.0, -0.75]], dtype=np.float32)])
    tree = build_octomap(kf, np.array([POINT_GROUND], dtype=np.int8), OctoMapConfig())
    lv = octree_leaves(tree)
    assert len(lv.center) > 0 and not lv.occupied.any()
