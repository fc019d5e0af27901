"""Local floor (legosm.maps.grid.floor_map) and the map metrics of legosm.metrics.maps on hand-made grids and
synthetic point sets whose answers are known exactly."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.errors import MapError
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from legosm.maps.grid import floor_map
from legosm.metrics.maps import dynamic_ghost_cells, overlay, rectangle_dimensions, score_grid, static_obstacle_recall

RES = 0.1
TRUTH_ORIGIN = np.array([1.0, -0.5])


def sloped(x, y):
    return 0.1 * x + 0.05 * y + 0.3


def test_floor_map_fills_unseen_cells_from_the_nearest_seen_cell():
    """Seen cells hold the mean ground height (the plane at the cell centre); every other cell takes the
    value of its nearest seen cell, which for a rectangle of seen cells is the clamped (i, j)."""
    cx, cy = np.meshgrid(0.05 + RES * np.arange(20), 0.05 + RES * np.arange(10))  # cells of x 0..2, y 0..1
    cx, cy = cx.ravel(), cy.ravel()
    offsets = np.array([[0.02, 0.02], [-0.02, -0.02], [0.02, -0.02], [-0.02, 0.02]])  # symmetric: mean = centre
    gx = (cx[:, None] + offsets[:, 0]).ravel()
    gy = (cy[:, None] + offsets[:, 1]).ravel()
    ground = np.column_stack([gx, gy, sloped(gx, gy)])
    extent = np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 2.0]])  # x 2..3 has no ground
    fm = floor_map(ground, extent, RES, margin_m=0.5)
    assert np.allclose(fm.origin_xy, [-0.5, -0.5]) and fm.z.shape == (20, 40)
    i, j = np.meshgrid(np.arange(20), np.arange(40), indexing="ij")
    seen = (i >= 5) & (i < 15) & (j >= 5) & (j < 25)
    assert np.array_equal(fm.seen, seen)
    ic, jc = np.clip(i, 5, 14), np.clip(j, 5, 24)
    expect = sloped(fm.origin_xy[0] + (jc + 0.5) * RES, fm.origin_xy[1] + (ic + 0.5) * RES)
    assert np.allclose(fm.z, expect, atol=1e-12)


def test_floor_map_height_above_on_a_sloped_floor():
    """height_above is exact at cell centres and within half a cell times the slope elsewhere; NaN outside."""
    cx, cy = np.meshgrid(0.05 + RES * np.arange(30), 0.05 + RES * np.arange(20))
    ground = np.column_stack([cx.ravel(), cy.ravel(), sloped(cx.ravel(), cy.ravel())])
    fm = floor_map(ground, ground, RES, margin_m=0.0)
    q = np.column_stack([cx.ravel(), cy.ravel(), sloped(cx.ravel(), cy.ravel()) + 0.3])
    assert np.allclose(fm.height_above(q), 0.3, atol=1e-12)
    rng = np.random.default_rng(0)
    xy = rng.uniform([0, 0], [3, 2], (1000, 2))
    h = fm.height_above(np.column_stack([xy, sloped(xy[:, 0], xy[:, 1]) + 0.3]))
    assert np.all(np.abs(h - 0.3) <= 0.5 * RES * (0.1 + 0.05) + 1e-12)
    assert np.isnan(fm.height_above(np.array([[-1.0, 0.5, 0.0], [1.0, 5.0, 0.0]]))).all()
    with pytest.raises(MapError, match="no ground points"):
        floor_map(np.zeros((0, 3)), ground, RES)


def corridor(h=12, w=30, wall=(2, 9)):
    """Truth: a corridor along x, one-cell walls in rows ``wall``, free between, unknown outside."""
    d = np.full((h, w), UNKNOWN, dtype=np.int8)
    d[wall[0]:wall[1] + 1] = FREE
    d[list(wall)] = OCCUPIED
    return d


def embed(data, below=3, left=2, above=1, right=4, shift=(0, 0)):
    """``data`` in a larger built grid (unknown border) whose origin is on the truth lattice; ``shift``
    (rows, columns) moves the built map by whole cells."""
    h, w = data.shape
    big = np.full((h + below + above, w + left + right), UNKNOWN, dtype=np.int8)
    big[below:below + h, left:left + w] = data
    origin = TRUTH_ORIGIN - RES * np.array([left, below]) + RES * np.array([shift[1], shift[0]])
    return OccupancyGrid(big, RES, origin)


@pytest.fixture
def truth():
    return OccupancyGrid(corridor(), RES, TRUTH_ORIGIN)


def test_perfect_copy_scores_one(truth):
    """A copy of the truth on a larger lattice-aligned grid: overlay recovers it; precision = recall = IoU = 1."""
    built = embed(truth.data)
    assert np.array_equal(overlay(built, truth), truth.data)
    s = score_grid(built, truth)
    assert s["grid_precision"] == s["grid_recall"] == s["grid_iou"] == s["grid_f1"] == 1.0
    assert s["cells_built_occupied"] == s["cells_truth_visible"] == 60 and s["cells_built_outside_truth"] == 0


def test_copy_shifted_by_one_cell(truth):
    """Shifted one row up: precision = recall = 1 within the 1-cell tolerance, strict IoU = 0."""
    built = embed(truth.data, shift=(1, 0))
    assert np.array_equal(overlay(built, truth)[3], np.full(30, OCCUPIED))
    s = score_grid(built, truth)
    assert s["grid_precision"] == 1.0 and s["grid_recall"] == 1.0
    assert s["grid_iou"] == 0.0
    assert s["cells_built_occupied"] == 30  # row 3; the upper wall lands in truth-unknown row 10
    assert s["cells_built_outside_truth"] == 30 and s["cells_truth_visible"] == 60
    assert score_grid(built, truth, tol_cells=0)["grid_precision"] == 0.0


def test_extra_blob_in_free_space_lowers_precision_by_its_count(truth):
    """A 2 x 3 occupied blob 3 cells from both walls: 6 false cells, precision 60 / 66, recall stays 1."""
    data = truth.data.copy()
    data[5:7, 10:13] = OCCUPIED
    s = score_grid(embed(data), truth)
    assert s["cells_built_occupied"] == 66
    assert s["grid_precision"] == pytest.approx(60 / 66) and s["grid_recall"] == 1.0
    assert s["grid_iou"] == pytest.approx(60 / 66)
    near = truth.data.copy()
    near[3, 10:13] = OCCUPIED  # next to the wall: within tolerance, precision unchanged
    s = score_grid(embed(near), truth)
    assert s["grid_precision"] == 1.0 and s["grid_iou"] == pytest.approx(60 / 63)


def test_wall_interiors_and_unobserved_walls_never_count_against_recall():
    """Three-cell-thick walls; the built map saw only the inner faces of the left half of the corridor:
    visible truth = those 2 x 20 face cells (not the 240 wall cells), recall = precision = IoU = 1."""
    t = np.full((20, 40), UNKNOWN, dtype=np.int8)
    t[2:18] = OCCUPIED
    t[5:15] = FREE
    truth = OccupancyGrid(t, RES, TRUTH_ORIGIN)
    b = np.full_like(t, UNKNOWN)
    b[5:15, :20] = FREE
    b[[4, 15], :20] = OCCUPIED
    s = score_grid(embed(b), truth)
    assert s["cells_truth_visible"] == 40 and s["cells_built_occupied"] == 40
    assert s["grid_recall"] == s["grid_precision"] == s["grid_iou"] == 1.0
    b[4, 5] = FREE  # one missed face cell: its neighbours are within tolerance
    assert score_grid(embed(b), truth)["grid_recall"] == 1.0
    b[4, 4:7] = FREE  # three in a row: the middle one has no built-occupied cell within one cell
    assert score_grid(embed(b), truth)["grid_recall"] == pytest.approx(39 / 40)


def test_dynamic_ghost_cells_counts_exactly_the_planted_ghosts(truth):
    """5 ghosts in free space inside the dynamic mask count; ghosts outside the mask, next to a truth wall
    (within one cell) or in truth-unknown space do not."""
    data = truth.data.copy()
    ghosts = [(5, 3), (5, 4), (6, 4), (6, 20), (5, 25)]
    outside_mask = [(5, 10), (6, 15)]
    near_wall = [(3, 5), (8, 6), (3, 26)]
    for i, j in ghosts + outside_mask + near_wall:
        data[i, j] = OCCUPIED
    built = embed(data)
    built.data[3 + 0, 2 + 7] = OCCUPIED  # truth row 0 (unknown), column 7
    dynamic = np.ones(truth.shape, dtype=bool)
    dynamic[:, [10, 15]] = False
    assert dynamic_ghost_cells(built, truth, dynamic) == 5
    assert dynamic_ghost_cells(built, truth, dynamic, tol_cells=0) == 8
    assert dynamic_ghost_cells(embed(truth.data), truth, dynamic) == 0


def test_static_obstacle_recall_on_a_planted_block():
    """A 3 x 3 block in the corridor: its 8 border cells are visible (the centre is not). Built with only its
    left column: 5 of 8 within one cell; full block: 1; no block: 0; a mask with no visible cell: NaN."""
    t = corridor()
    t[4:7, 12:15] = OCCUPIED
    truth = OccupancyGrid(t, RES, TRUTH_ORIGIN)
    block = np.zeros(t.shape, dtype=bool)
    block[4:7, 12:15] = True
    assert static_obstacle_recall(embed(t), truth, block) == 1.0
    left = corridor()
    left[4:7, 12] = OCCUPIED
    assert static_obstacle_recall(embed(left), truth, block) == pytest.approx(5 / 8)
    assert static_obstacle_recall(embed(corridor()), truth, block) == 0.0
    centre = np.zeros(t.shape, dtype=bool)
    centre[5, 13] = True
    assert np.isnan(static_obstacle_recall(embed(t), truth, centre))


def _rotate(uv, yaw, center):
    c, s = np.cos(yaw), np.sin(yaw)
    return uv @ np.array([[c, s], [-s, c]]) + np.asarray(center)


def _box_faces(length, width, step, rng, skip=()):
    hl, hw = length / 2, width / 2
    u = np.linspace(-hl, hl, int(round(length / step)) + 1)
    v = np.linspace(-hw, hw, int(round(width / step)) + 1)
    faces = {"v-": np.column_stack([u, np.full_like(u, -hw)]), "v+": np.column_stack([u, np.full_like(u, hw)]),
             "u-": np.column_stack([np.full_like(v, -hl), v]), "u+": np.column_stack([np.full_like(v, hl), v])}
    uv = np.concatenate([f for name, f in faces.items() if name not in skip])
    return uv + rng.uniform(-0.01, 0.01, uv.shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rectangle_dimensions_of_a_rotated_box(seed):
    """Four noisy (+-1 cm) side faces of a 0.765 x 0.411 box yawed 0.3 rad: length and width within 5 mm."""
    rng = np.random.default_rng(seed)
    center, yaw = (2.0, -1.0), 0.3
    pts = _rotate(_box_faces(0.765, 0.411, 0.005, rng), yaw, center)
    r = rectangle_dimensions(pts, center, yaw, 0.765, 0.411)
    assert abs(r["length_m"] - 0.765) <= 0.005 and abs(r["width_m"] - 0.411) <= 0.005
    assert all(side["method"] == "face" for side in r["sides"].values())


def test_rectangle_dimensions_with_an_unseen_back_face():
    """Back face (v+) never seen, top face points present (heights, top_m = 0.5): v+ is placed at the
    extreme of the points ('extreme') and the width is within 2 cm; the seen sides use their faces."""
    rng = np.random.default_rng(4)
    length, width, top = 0.765, 0.411, 0.5
    center, yaw = (-3.0, 4.0), 0.3
    sides = _box_faces(length, width, 0.005, rng, skip=("v+",))
    side_h = rng.uniform(0.0, top, len(sides))
    gu, gv = np.meshgrid(np.linspace(-length / 2, length / 2, 39), np.linspace(-width / 2, width / 2, 21))
    top_uv = np.column_stack([gu.ravel(), gv.ravel()]) + rng.uniform(-0.01, 0.01, (gu.size, 2))
    top_h = top + rng.uniform(-0.01, 0.01, len(top_uv))
    pts = _rotate(np.concatenate([sides, top_uv]), yaw, center)
    heights = np.concatenate([side_h, top_h])
    r = rectangle_dimensions(pts, center, yaw, length, width, heights=heights, top_m=top)
    assert r["sides"]["v+"]["method"] == "extreme"
    assert all(r["sides"][s]["method"] == "face" for s in ("u-", "u+", "v-"))
    assert abs(r["width_m"] - width) <= 0.02
    assert abs(r["length_m"] - length) <= 0.005


def test_rectangle_dimensions_of_a_corridor_cavity():
    """Wall points on the inner faces of a 46.803 x 1.822 corridor (+-1 cm noise): both within 5 mm."""
    rng = np.random.default_rng(5)
    length, width = 46.803, 1.822
    center, yaw = (10.0, 5.0), -0.7
    pts = _rotate(_box_faces(length, width, 0.02, rng), yaw, center)
    r = rectangle_dimensions(pts, center, yaw, length, width, kind="cavity")
    assert abs(r["length_m"] - length) <= 0.005 and abs(r["width_m"] - width) <= 0.005
    assert all(side["method"] == "face" for side in r["sides"].values())
