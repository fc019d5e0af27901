"""Ground truth from geometry: truth grid against analytic dimensions, object boxes, loop pairs."""
from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, read_map_server
from sim.physics.description import WorldDescription
from sim.physics.world import compile_static, load_world
from sim.truth.grid import object_boxes, truth_grid, world_stats
from sim.truth.loops import true_loop_pairs

RES = 0.05


def _corridor(seed):
    desc = load_world("narrow_corridor", seed=seed)
    world = compile_static(desc)
    return desc, world, truth_grid(world, RES)


def _components(occ: np.ndarray):
    lab, n = ndimage.label(occ)
    return lab, ndimage.find_objects(lab)


@pytest.mark.parametrize("seed", [0, 1])
def test_narrow_corridor_width_length_and_obstacles_within_one_cell(seed):
    desc, _, g = _corridor(seed)
    info = desc.info
    X, Y = g.cell_centers()
    # Free width: between the first occupied cells on either side, centre to centre
    # (for a gap of true width W this lies within one cell of W). Columns away from features.
    xs = np.arange(3.0, 44.0, 0.5)
    near = ([o["x_range"] for o in info["obstacles"].values()] + [[x - 0.6, x + 0.6] for x in info["doors_x"]]
            + [[f["x"] - 0.2, f["x"] + 0.2] for f in info["wall_fixtures"]])
    xs = [x for x in xs if all(not (a - 0.3 <= x <= b + 0.3) for a, b in near)]
    for x in xs:
        j = g.world_to_cell([[x, 0.0]])[0, 1]
        col = g.data[:, j]
        i0 = g.world_to_cell([[x, 0.0]])[0, 0]
        up = i0 + np.argmax(col[i0:] == OCCUPIED)
        down = i0 - np.argmax(col[i0::-1] == OCCUPIED)
        assert np.all(col[down + 1:up] == FREE)
        width = (up - down) * RES
        assert abs(width - info["width_m"]) <= RES, (x, width)
    # Free length along the centre line.
    i = g.world_to_cell([[10.0, 0.05]])[0, 0]
    row = g.data[i]
    occ = np.flatnonzero(row == OCCUPIED)
    j0 = g.world_to_cell([[10.0, 0.05]])[0, 1]
    left, right = occ[occ < j0].max(), occ[occ > j0].min()
    assert abs((right - left) * RES - info["length_m"]) <= RES
    assert abs(info["length_m"] - 46.803) < 1e-9 and abs(info["width_m"] - 1.822) < 1e-9
    # Obstacles: isolated occupied components; extent centre to centre of the extreme cells.
    lab, boxes = _components(g.data == OCCUPIED)
    for name, o in info["obstacles"].items():
        cx, cy = o["center"][:2]
        i, j = g.world_to_cell([[cx, cy]])[0]
        sl = boxes[lab[i, j] - 1]
        ny, nx = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        length, width = (nx - 1) * RES, (ny - 1) * RES
        assert abs(length - o["footprint_m"][0]) <= RES, (name, length)
        assert abs(width - o["footprint_m"][1]) <= RES, (name, width)
    table4 = {"obstacle_A": (0.765, 0.411), "obstacle_B": (0.567, 0.378), "obstacle_C": (0.688, 0.210)}
    for name, fp in table4.items():
        assert info["obstacles"][name]["footprint_m"] == list(fp)


def test_object_boxes_give_table4_footprints_and_heights():
    desc = load_world("narrow_corridor", seed=0)
    boxes = object_boxes(compile_static(desc))
    for name, o in desc.info["obstacles"].items():
        b = boxes[name]
        assert b["class"] == "static"
        assert b["footprint_m"] == pytest.approx(o["footprint_m"], abs=1e-9)
        assert b["height_m"] == pytest.approx(o["height_m"], abs=1e-9)
        assert b["center"][:2] == pytest.approx(o["center"][:2], abs=1e-9)
    assert boxes["floor"]["class"] == "ground"


def test_oriented_footprint_of_a_yawed_box():
    spec = _floor_spec()
    body = spec.worldbody.add_body(name="crate", pos=[2, 1, 0.4], quat=[math.cos(0.2), 0, 0, math.sin(0.2)])
    body.add_geom(name="crate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.6, 0.25, 0.4])
    boxes = object_boxes(compile_static(_desc(spec)))
    b = boxes["crate"]
    assert b["footprint_m"] == pytest.approx([1.2, 0.5], abs=1e-9)
    assert b["yaw_rad"] == pytest.approx(0.4, abs=1e-9)
    assert b["center"] == pytest.approx([2, 1, 0.4], abs=1e-9)


def _floor_spec(tilt_deg: float = 0.0) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    a = math.radians(tilt_deg) / 2
    body = spec.worldbody.add_body(name="floor", pos=[0, 0, -0.05], quat=[math.cos(a), 0, -math.sin(a), 0])
    body.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[12, 4, 0.05])
    return spec


def _desc(spec, start=(0.0, 0.0, 0.0)):
    return WorldDescription(name="t", spec=spec, classes={"floor": "ground", "bump": "ground"}, start=start,
                            routes={"r": [(0, 0), (1, 0)]})


def _box(spec, name, center, half):
    b = spec.worldbody.add_body(name=name, pos=list(center))
    b.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half))


def test_band_follows_the_local_floor_on_a_grade():
    """On a 10 deg ramp the band is measured from the floor under each cell, not from z = 0."""
    tilt = 10.0
    spec = _floor_spec(tilt)
    slope = math.tan(math.radians(tilt))  # floor z = x * tan(tilt) (pitch down-tilted about -y)
    x_far = 8.0
    z_floor = x_far * slope  # ~1.41 m
    _box(spec, "crate", (x_far, 1.0, z_floor + 0.15), (0.2, 0.2, 0.15))  # 0-0.3 m above its floor: in band
    _box(spec, "beam", (x_far, -1.0, z_floor + 2.4), (0.2, 0.2, 0.1))  # 2.3-2.5 m above its floor: out
    _box(spec, "low_plate", (-6.0, 1.0, -6.0 * slope + 1.9), (0.2, 0.2, 0.02))  # 1.88-1.92 m: in band
    _box(spec, "bump", (-3.0, 0.0, -3.0 * slope + 0.04), (0.2, 2.0, 0.04))  # ground class: never occupied
    g = truth_grid(compile_static(_desc(spec)), RES)

    def cell(x, y):
        i, j = g.world_to_cell([[x, y]])[0]
        return g.data[i, j]

    assert cell(x_far, 1.0) == OCCUPIED
    assert cell(x_far, -1.0) == FREE
    assert cell(-6.0, 1.0) == OCCUPIED
    assert cell(-3.0, 0.5) == FREE
    assert cell(0.0, 0.0) == FREE
    assert cell(30.0, 0.0) == UNKNOWN if 30.0 < g.extent_xy[1][0] else True


def test_unreachable_floor_is_unknown_and_solids_are_filled():
    spec = _floor_spec()
    # A closed 4 x 2 m room of 0.1 m walls at x in [4, 8]: its inside is not reachable from the start.
    _box(spec, "room_s", (6, -1, 1), (2, 0.05, 1))
    _box(spec, "room_n", (6, 1, 1), (2, 0.05, 1))
    _box(spec, "room_w", (4, 0, 1), (0.05, 1, 1))
    _box(spec, "room_e", (8, 0, 1), (0.05, 1, 1))
    _box(spec, "block", (-5, 0, 1.5), (1.0, 1.0, 1.5))  # a solid block taller than the band
    g = truth_grid(compile_static(_desc(spec)), RES)
    i, j = g.world_to_cell([[6.0, 0.0]])[0]
    assert g.data[i, j] == UNKNOWN
    i, j = g.world_to_cell([[-5.0, 0.0]])[0]
    assert g.data[i, j] == OCCUPIED  # the inside of a solid spanning the whole band
    free_all = truth_grid(compile_static(_desc(spec)), RES, reachable_from=False)
    i, j = free_all.world_to_cell([[6.0, 0.0]])[0]
    assert free_all.data[i, j] == FREE


def test_grid_origin_is_on_the_resolution_lattice():
    _, _, g = _corridor(0)
    k = g.origin_xy / RES
    assert np.allclose(k, np.round(k), atol=1e-9)


def test_loop_pairs_match_brute_force():
    rng = np.random.default_rng(3)
    t = np.arange(0, 200, 0.1)
    # Two laps of a 60 m circle at 0.6 m/s with noise, then a detour.
    ang = t * 0.6 / (60 / (2 * np.pi))
    r = 60 / (2 * np.pi)
    p = np.column_stack([r * np.cos(ang), r * np.sin(ang), 0.01 * rng.standard_normal(len(t))])
    pairs = true_loop_pairs(t, p, radius_m=3.0, min_gap_s=30.0)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    dt = t[:, None] - t[None]
    ref = np.argwhere((d < 3.0) & (dt > 30.0))
    got = np.column_stack([pairs.query, pairs.match])
    assert np.array_equal(got, ref[np.lexsort((ref[:, 1], ref[:, 0]))])
    assert np.all(pairs.dt_s > 30) and np.all(pairs.distance_m < 3)
    lap = 60 / 0.6
    assert pairs.query_scans.min() * 0.1 >= lap - 3 / 0.6 - 0.2  # the first loop comes one lap later
    csv = pairs.to_csv().splitlines()
    assert csv[0] == "query_scan,match_scan,distance_m,dt_s" and len(csv) == len(pairs) + 1


def test_world_stats_and_cli(tmp_path):
    st = world_stats("narrow_corridor")
    assert st["size_m"][0] == pytest.approx(46.803 + 0.4, abs=1e-6)
    assert st["geoms"] > 10 and st["faces"] > 100 and "there_and_back" in st["routes"]
    cli = [sys.executable, "-m", "sim.bench.cli"]
    out = subprocess.run(cli + ["worlds"], capture_output=True, text=True, check=True).stdout
    for name in ("mine_roadway", "parking_garage", "loop_corridor", "narrow_corridor"):
        assert name in out
    r = subprocess.run(cli + ["worlds", "truth", "narrow_corridor", "--out", str(tmp_path / "t")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    g = read_map_server(tmp_path / "t" / "truth_grid.yaml")
    _, _, ref = _corridor(0)
    assert np.array_equal(g.data, ref.data) and np.allclose(g.origin_xy, ref.origin_xy)
    assert (tmp_path / "t" / "objects.yaml").is_file()
    r = subprocess.run(cli + ["worlds", "truth", "atlantis", "--out", str(tmp_path / "u")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "unknown world 'atlantis'" in r.stderr
    assert not (tmp_path / "u").exists()


@pytest.mark.parametrize("seed", [0, 1])
def test_parking_garage_columns_in_the_truth_grid_match_the_generator(seed):
    desc = load_world("parking_garage", seed=seed)
    g = truth_grid(compile_static(desc), RES)
    col = desc.info["columns"]
    size = col["size_m"]
    lab, boxes = _components(g.data == OCCUPIED)
    centers = []
    for k, sl in enumerate(boxes):
        ny, nx = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if abs((nx - 1) * RES - size) <= RES and abs((ny - 1) * RES - size) <= RES:
            cells = np.argwhere(lab[sl] == k + 1)
            if len(cells) >= 0.8 * (size / RES) ** 2:  # a filled square, not a ring of something else
                ij = cells.mean(axis=0) + [sl[0].start, sl[1].start]
                centers.append(g.origin_xy + (ij[::-1] + 0.5) * RES)
    centers = np.array(centers)
    assert len(centers) == col["nx"] * col["ny"]
    xs = np.unique(np.round(centers[:, 0] / RES).astype(int))
    ys = np.unique(np.round(centers[:, 1] / RES).astype(int))
    assert len(xs) == col["nx"] and len(ys) == col["ny"]
    assert np.allclose(np.diff(xs) * RES, col["spacing_x_m"], atol=RES)
    assert np.allclose(np.diff(ys) * RES, col["spacing_y_m"], atol=RES)
    assert np.allclose([xs[0] * RES, ys[0] * RES], col["origin_xy"], atol=RES)
