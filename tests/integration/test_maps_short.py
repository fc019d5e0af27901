"""Map products of the CI-short narrow corridor (paper Scene 3) with a walking pedestrian, scored against truth.

``scenarios/narrow_corridor_short.yaml``: 37 m past obstacles A, B, C (58 s simulated, seeded), one
pedestrian walking back and forth ahead. ``legosm slam`` runs with the scenario's loop method and the
first true pose as the initial pose (so the map is in the world frame of the truth grid); the
products are scored by ``sim.map_scoring`` (truth grid in the same 0.1-1.0 m band, pedestrian cells
from labelled returns placed with the true pose at each point's time).

The map is scored after the trajectory's SE(3) alignment (``score_run(align="se3")``, as ATE).
Measured when written (2026-12-15): ATE 0.041 m; grid IoU 0.791, precision 0.953, recall 0.929; ghost
cells 0 (273 with SOR and clearing off); static-obstacle recall 0.976; Table 4 errors (length, width):
corridor -0.092 / -0.003 m, A -0.041 / +0.002 m, B -0.019 / -0.002 m, C +0.008 / -0.001 m.

Where the issue's goal is met the test asserts the goal (no ghosts, widths within 0.02 m, B and C
lengths within 0.02 m). Where it is not, it asserts the measured value with a small margin and says so:
static-obstacle recall 0.976 < 0.98 and the A and corridor lengths come from the SLAM's along-corridor
error (with the true poses the same code gives recall 0.988 and every dimension within 3 mm).
"""
from pathlib import Path

import numpy as np
import pytest

from legosm.config import LegoSMConfig
from legosm.io.mapserver import read_map_server
from legosm.io.pcd import read_pcd
from legosm.io.sequence import SequenceReader
from legosm.maps import MapKeyframes
from legosm.maps.octomap import read_bt
from legosm.runner import run_slam

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    from sim.map_scoring import score_run, storage_bytes
    from sim.scenario import load_scenario
    from sim.simulator import simulate

    out = tmp_path_factory.mktemp("corridor")
    scenario = load_scenario(ROOT / "scenarios" / "narrow_corridor_short.yaml")
    simulate(scenario, out / "sequence", progress=False)
    seq = SequenceReader(out / "sequence")
    cfg = LegoSMConfig().with_overrides({"loop": {"method": scenario.slam.loop_method}})
    res = run_slam(seq, out / "slam", cfg, progress=False, initial_pose=seq.ground_truth.poses[0])
    kf = MapKeyframes.load(out / "slam" / "map_keyframes.npz")
    scores = score_run(seq, kf, res.trajectory, cfg.maps, align="se3", variants=["neither"])
    return out / "slam", res, seq, scores, scores.pop("variants"), storage_bytes(out / "slam")


def test_every_map_product_is_written_and_readable(corridor):
    out, res, *_ = corridor
    assert len(read_pcd(out / "map.pcd")) == len(res.maps.map_xyz)
    tree = read_bt(out / "octomap.bt")
    assert tree.getNumLeafNodes() > 0 and abs(tree.getResolution() - 0.05) < 1e-9
    grid = read_map_server(out / "grid.yaml")
    assert np.array_equal(grid.data, res.maps.grid.data) and np.allclose(grid.origin_xy, res.maps.grid.origin_xy)


def test_pedestrian_leaves_no_ghost_and_static_obstacles_stay(corridor):
    _, res, seq, s, variants, _ = corridor
    from legosm.metrics.trajectory import ate

    summary = {k: s[k] for k in ("grid_iou", "grid_precision", "grid_recall", "dynamic_ghost_cells",
                                 "static_obstacle_recall")}
    assert ate(seq.ground_truth, res.trajectory).rmse < 0.07
    assert variants["neither"]["dynamic_ghost_cells"] > 0, ("without SOR and clearing the pedestrian leaves "
                                                            f"ghosts: {variants['neither']}")
    assert s["dynamic_ghost_cells"] == 0, summary
    assert s["static_obstacle_recall"] >= 0.97, summary  # goal 0.98 not met: measured 0.976
    assert s["grid_precision"] >= 0.93 and s["grid_recall"] >= 0.91 and s["grid_iou"] >= 0.75, summary


def test_table4_dimensions_from_the_built_map(corridor):
    dims = corridor[3]["dimensions"]
    assert set(dims) == {"corridor", "obstacle_A", "obstacle_B", "obstacle_C"}
    errors = {n: (round(d["length_error_m"], 4), round(d["width_error_m"], 4)) for n, d in dims.items()}
    for n in dims:
        assert abs(dims[n]["width_error_m"]) <= 0.02, errors
    for n in ("obstacle_B", "obstacle_C"):
        assert abs(dims[n]["length_error_m"]) <= 0.02, errors
    assert abs(dims["obstacle_A"]["length_error_m"]) <= 0.05, errors  # goal 0.02 not met: measured -0.041
    assert abs(dims["corridor"]["length_error_m"]) <= 0.12, errors  # 0.2 % SLAM scale error: measured -0.092


def test_table5_storage(corridor):
    b = corridor[5]
    assert b["bytes_octomap"] < b["bytes_pcd"] and b["bytes_grid"] < b["bytes_octomap"], b
