"""GPF ground removal (legosm.maps.ground_plane) on synthetic roadways with exact floor heights.

Scene (both floors): a 20 m x 3 m strip sampled at 0.05 m with +-1 cm uniform height noise, walls at
y = +-1.5 m (0..2.5 m above the local floor, 0.05 m grid, +-1 cm noise across the wall), a 0.2 m cube
standing on the floor at (10, 0.5) with its four sides and top sampled at 0.02 m, and a route along
y = 0 every 0.5 m of x at 0.75 m above the floor.
"""
from __future__ import annotations

import numpy as np
import pytest

from legosm.config import GroundPlaneConfig
from legosm.maps.ground_plane import fit_ground, route_pieces
from legosm.maps.pointcloud import global_map

LENGTH, HALF_W = 20.0, 1.5
BOX_XY, BOX_EDGE = (10.0, 0.5), 0.2
FLOOR, WALL, BOX_SIDE, BOX_TOP = 0, 1, 2, 3


def sloped_floor(x):
    return np.asarray(x) * np.tan(np.radians(5.0))


def stepped_floor(x):
    return 0.08 * np.floor(np.asarray(x) / 4.0)


def _grid(a0, a1, b0, b1, step):
    n_a, n_b = int(round((a1 - a0) / step)) + 1, int(round((b1 - b0) / step)) + 1
    a, b = np.meshgrid(a0 + step * np.arange(n_a), b0 + step * np.arange(n_b), indexing="ij")
    return a.ravel(), b.ravel()


def roadway(floor, seed=0):
    """(xyz, kind, route): the scene of the module docstring."""
    rng = np.random.default_rng(seed)
    x, y = _grid(0.0, LENGTH, -HALF_W + 0.05, HALF_W - 0.05, 0.05)
    parts = [np.column_stack([x, y, floor(x) + rng.uniform(-0.01, 0.01, len(x))])]
    xw, hw = _grid(0.0, LENGTH, 0.0, 2.5, 0.05)
    for side in (-HALF_W, HALF_W):
        parts.append(np.column_stack([xw, side + rng.uniform(-0.01, 0.01, len(xw)), floor(xw) + hw]))
    cx, cy = BOX_XY
    h, base = BOX_EDGE / 2, float(floor(cx))
    a, z = _grid(-h, h, 0.0, BOX_EDGE - 0.02, 0.02)  # side faces below the top rim
    sides = [np.column_stack([cx + a, np.full_like(a, cy + s), base + z]) for s in (-h, h)]
    sides += [np.column_stack([np.full_like(a, cx + s), cy + a, base + z]) for s in (-h, h)]
    u, v = _grid(-h, h, -h, h, 0.02)
    top = np.column_stack([cx + u, cy + v, np.full_like(u, base + BOX_EDGE)])
    sides = np.concatenate(sides)
    xyz = np.concatenate(parts + [sides, top])
    kind = np.repeat([FLOOR, WALL, WALL, BOX_SIDE, BOX_TOP], [len(p) for p in parts] + [len(sides), len(top)])
    rx = np.arange(41) * 0.5
    route = np.column_stack([rx, np.zeros_like(rx), floor(rx) + 0.75])
    return xyz, kind, route


def height_above_floor(xyz, floor):
    """Height above the true local floor, rounded to 1e-9 m so grid heights like 0.12 compare exactly."""
    return np.round(xyz[:, 2] - floor(xyz[:, 0]), 9)


@pytest.fixture(scope="module", params=[sloped_floor, stepped_floor], ids=["slope_5deg", "steps_8cm_every_4m"])
def fitted(request):
    floor = request.param
    xyz, kind, route = roadway(floor)
    return floor, xyz, kind, route, fit_ground(xyz, route, GroundPlaneConfig())


def test_floor_is_ground_box_top_and_walls_are_not(fitted):
    """>= 99 % of floor points are ground; no box-top point is; wall points > 0.15 m are not (full pieces)."""
    floor, xyz, kind, route, fit = fitted
    assert fit.ground.shape == (len(xyz),) and fit.ground.dtype == bool
    assert fit.ground[kind == FLOOR].mean() >= 0.99
    assert not fit.ground[kind == BOX_TOP].any()
    pieces = route_pieces(route, 2.0)
    assert len(fit.planes) == pieces.max() + 1 == 10  # the route's 1-point tail joins the last 2 m piece
    assert np.all(fit.planes[:, 2] > 0.99)  # every piece fits a near-horizontal plane


def test_wall_points_above_15cm_are_not_ground(fitted):
    """Every wall point more than 0.15 m above the local floor is non-ground, in every piece (before the tail
    merge and the tilt check, the route's 1-point tail piece fitted the vertical plane x ~ 19.8 m)."""
    floor, xyz, kind, _, fit = fitted
    high_wall = (kind == WALL) & (height_above_floor(xyz, floor) > 0.15)
    assert not fit.ground[high_wall].any()


def test_box_points_above_15cm_are_not_ground_on_dense_input(fitted):
    """A box sampled ~6x denser than the floor (0.02 m grid) pulls its piece's PCA plane ~1 cm up and tilts it:
    side points up to 0.149 m (slope) / 0.14 m (steps) fall within Th_dist = 0.12 m (measured). Every box point
    above 0.15 m stays non-ground; on the voxelised map the pipeline uses, the 0.12 m cut holds (next test)."""
    floor, xyz, kind, _, fit = fitted
    high_box = np.isin(kind, (BOX_SIDE, BOX_TOP)) & (height_above_floor(xyz, floor) > 0.15)
    assert high_box.sum() > 200
    assert not fit.ground[high_box].any()


def test_box_points_above_12cm_are_not_ground_on_the_voxelised_map(fitted):
    """As build_map_products runs GPF: on the 0.05 m voxel centroids, no box centroid > 0.12 m is ground."""
    floor, xyz, kind, route, _ = fitted
    gm = global_map(xyz, 0.05)
    is_box = np.zeros(len(gm.xyz), dtype=bool)
    is_box[gm.point_voxel[np.isin(kind, (BOX_SIDE, BOX_TOP))]] = True
    fit = fit_ground(gm.xyz, route, GroundPlaneConfig())
    high_box = is_box & (height_above_floor(gm.xyz, floor) > 0.12)
    assert high_box.sum() >= 20
    assert not fit.ground[high_box].any()
    only_floor = np.ones(len(gm.xyz), dtype=bool)
    only_floor[gm.point_voxel[kind != FLOOR]] = False
    assert fit.ground[only_floor].mean() >= 0.99


def test_route_pieces_is_travel_floor_divided_by_segment():
    """Piece index = cumulative 3-D path length // segment_m, a last piece under half a segment merged (3-4-5
    legs give exact travel)."""
    route = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1], [3, 4, 1.5], [6, 8, 1.5], [6, 8, 1.5]], dtype=float)
    travel = np.array([0.0, 5.0, 6.0, 6.5, 11.5, 11.5])
    for seg in (0.5, 2.0, 5.0, 100.0):
        expect = (travel // seg).astype(int)
        last = expect[-1]
        if last > 0 and travel[-1] - last * seg < 0.5 * seg:  # a short last piece joins the one before
            expect[expect == last] = last - 1
        assert route_pieces(route, seg).tolist() == expect.tolist()
    assert route_pieces(travel[:, None] * [1, 0, 0], 5.0).tolist() == [0, 1, 1, 1, 1, 1]  # 11.5 - 10 < 2.5: merged
    assert route_pieces(np.zeros((0, 3)), 2.0).shape == (0,)


def test_empty_inputs_give_empty_or_all_false_masks():
    """No points: an empty mask; points but no route: nothing is ground."""
    route = np.array([[0.0, 0, 0.75], [1.0, 0, 0.75]])
    fit = fit_ground(np.zeros((0, 3)), route)
    assert fit.ground.shape == (0,) and fit.ground.dtype == bool and fit.piece.shape == (0,)
    fit = fit_ground(np.zeros((5, 3)), np.zeros((0, 3)))
    assert fit.ground.shape == (5,) and not fit.ground.any()


def test_a_sparse_floor_between_tall_walls_is_not_lifted_onto_their_bases():
    """One scan's floor in a 3 m corridor: a few metres of sparse floor returns, dense walls to 3 m. The seeds
    (LPR + 0.4 m) are mostly wall bases and pull the plane 0.13 m up, off the floor; the refit from the lowest
    band finds the floor (loop corridor, 2 s run: no ground at all before)."""
    rng = np.random.default_rng(3)
    floor = np.c_[rng.uniform(-6, 6, 600), rng.uniform(-1.4, 1.4, 600), rng.normal(0.0, 0.005, 600)]
    walls = []
    for y in (-1.5, 1.5):
        n = 6000
        walls.append(np.c_[rng.uniform(-6, 6, n), np.full(n, y) + rng.normal(0, 0.005, n), rng.uniform(0, 3.0, n)])
    xyz = np.concatenate([floor, *walls])
    route = np.array([[-0.5, 0.0, 0.7], [0.5, 0.0, 0.7]])
    fit = fit_ground(xyz, route, GroundPlaneConfig())
    n, d = fit.planes[0, :3], fit.planes[0, 3]
    assert n[2] > 0.999 and abs(d) < 0.05  # the floor plane z = 0 (the wall bases within distance_m lift it a little)
    assert fit.ground[:600].mean() > 0.99  # every floor point is ground
    assert fit.ground[600:].mean() < 0.06  # the walls only up to distance_m above it (0.16 of 3 m)
