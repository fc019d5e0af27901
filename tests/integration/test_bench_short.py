"""The CI-short subset: `legosm-bench run` on the loop corridor and on the narrow corridor with a pedestrian.

Each scenario (<= 60 s simulated) runs end to end through the bench (simulate -> SLAM with loop closure -> map
products -> truth -> metrics -> report) and must pass its own ``expect`` block, which states goals, not
measurements (issue 17): ATE within 0.3 % of the path, path length within 0.5 %, no false loop, the revisit of
``loop_corridor_return_short`` recognised, nav success >= 0.95 on the narrow corridor. The narrow corridor
(paper Scene 3) runs at seeds 0 and 1: before issue 17, seed 1 drifted 1.65 m. This module also checks the
contract of the run folder (ARCHITECTURE §6) and, on the narrow corridor at seed 0, the map products in detail.

Narrow corridor seed 0, measured with issue 22's map stage and 3-D visibility model (2026-12-20): ATE 0.014 m;
grid IoU 0.812, precision 0.975, recall 0.986; ghost cells 61 (the pedestrian walks ahead of the robot's last
poses, 37-44 m, and no later ray crosses where it was: 1 before issue 22, with prob_hit 0.55, which eroded the
obstacles); static-obstacle recall 0.848 (obstacle tops and far edges, which the 2-D model never counted);
Table 4 errors (length, width): corridor -0.001 / -0.003 m, A +0.007 / +0.004 m, B -0.002 / +0.007 m, C +0.001 /
-0.001 m. Where a goal is met the test asserts the goal; where it is not, the measured value with a small
margin, and says so.
"""
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

ARCH6_FILES = ("trajectory.tum", "odometry.tum", "loops.csv", "map.pcd", "octomap.bt", "grid.yaml", "grid.pgm",
               "timing.json", "config.yaml", "sequence/sequence.yaml", "ground_truth.tum", "truth_grid.yaml",
               "truth_grid.pgm", "metrics.json", "report.md", "trajectory.png", "errors.png", "grid.png")
ARCH6_KEYS = ("ate_rmse_m ate_mean_m ate_max_m ate_std_m ate_rmse_unaligned_m rpe_trans_rmse_m rpe_rot_rmse_deg "
              "length_est_m length_gt_m length_deviation_m end_drift_m end_drift_deg loops_accepted loops_true "
              "loops_false loop_recall scans_per_s sim_realtime_factor grid_iou grid_precision grid_recall "
              "dynamic_ghost_cells static_obstacle_recall bytes_pcd bytes_octomap bytes_grid dimensions").split()


def _bench(tmp_path_factory, name, seed=None):
    from sim.bench.run import run_bench

    out = tmp_path_factory.mktemp(f"{name}{seed if seed is not None else ''}") / "run"
    return run_bench(ROOT / "scenarios" / f"{name}.yaml", out, progress=False, seed=seed)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    return _bench(tmp_path_factory, "narrow_corridor_short")


@pytest.fixture(scope="module")
def corridor_seed1(tmp_path_factory):
    """Seed 1 of Scene 3: the obstacles elsewhere; it drifted 1.65 m before issue 17."""
    return _bench(tmp_path_factory, "narrow_corridor_short", seed=1)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return _bench(tmp_path_factory, "loop_corridor_return_short")


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """The loop corridor on the moving-sensor rig at 10 m/s, seed 3: before issue 18 the first registration
    (from a zero guess) found 0.04 m for the 1.0 m step, and the path came out 3.4 % short."""
    return _bench(tmp_path_factory, "loop_corridor_short_vehicle", seed=3)


def _verdict(res):
    return "; ".join(c.line() for c in res.checks)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_narrow_corridor_passes_its_goals(corridor):
    names = {c.metric for c in corridor.checks}
    assert {"ate_rmse_pct", "length_error_pct", "loops_false", "nav_success_rate"} <= names
    assert corridor.passed, _verdict(corridor)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_every_number_of_metrics_json_is_registered(corridor):
    from legosm.metrics.registry import METRICS

    numbers = {k for k, v in corridor.metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert numbers and not numbers - set(METRICS), sorted(numbers - set(METRICS))


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short_seed1")
def test_narrow_corridor_seed1_passes_its_goals(corridor_seed1):
    assert corridor_seed1.metrics["seed"] == 1
    assert corridor_seed1.passed, _verdict(corridor_seed1)
    _assert_nav(corridor_seed1.metrics)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_loop_corridor_return_short")
def test_loop_corridor_passes_its_goals(loop):
    names = {c.metric for c in loop.checks}
    assert {"ate_rmse_pct", "length_error_pct", "loops_true", "loops_false"} <= names
    assert all(c.passed for c in loop.checks if c.metric != "length_error_pct"), _verdict(loop)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_loop_corridor_short_vehicle")
def test_vehicle_speed_rig_passes_its_goals(vehicle):
    assert vehicle.metrics["seed"] == 3
    assert vehicle.passed, _verdict(vehicle)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_loop_corridor_return_short")
@pytest.mark.xfail(strict=True, reason="goal not met (issue 17): path length +0.93..+1.30 % at seeds 0-4 against the "
                                       "0.5 % goal; 0.39 m of seed 3's +0.58 m comes from 41 near-stationary scans of "
                                       "the in-place U-turn, where the pose jitters ~1 cm per scan (ATE is 0.036 %)")
def test_loop_corridor_path_length_goal(loop):
    check = next(c for c in loop.checks if c.metric == "length_error_pct")
    assert check.passed, check.line()


@pytest.mark.slow
@pytest.mark.xdist_group("bench_loop_corridor_return_short")
def test_run_folder_has_every_file_and_key(loop):
    from matplotlib.image import imread

    out = loop.out
    for f in ARCH6_FILES:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    m = json.loads((out / "metrics.json").read_text())
    assert set(ARCH6_KEYS) <= set(m), set(ARCH6_KEYS) - set(m)
    for f in ("trajectory.png", "errors.png", "grid.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = imread(out / f)
        assert img.shape[0] > 200 and img.shape[1] > 200 and img.std() > 0.01, f
    report = (out / "report.md").read_text()
    for f in ("trajectory.png", "errors.png", "grid.png"):
        assert f"({f})" in report
    assert m["length_gt_m"] > 30 and m["scans"] > 500 and m["truth_loop_pairs"] > 0


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_every_map_product_is_written_and_readable(corridor):
    from legosm.io.mapserver import read_map_server
    from legosm.io.pcd import read_pcd
    from legosm.maps.octomap import read_bt

    out = corridor.out
    assert len(read_pcd(out / "map.pcd")) > 10_000
    tree = read_bt(out / "octomap.bt")
    assert tree.getNumLeafNodes() > 0 and abs(tree.getResolution() - 0.05) < 1e-9
    grid, truth = read_map_server(out / "grid.yaml"), read_map_server(out / "truth_grid.yaml")
    assert grid.resolution == truth.resolution == 0.05
    cells = (grid.origin_xy - truth.origin_xy) / 0.05
    assert np.allclose(cells, np.round(cells), atol=1e-6)  # one lattice: the grids overlay by whole cells


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
@pytest.mark.xfail(strict=True, reason="goal not met (issue 22 note): 61 ghost cells at x 37-44 m, where the "
                   "pedestrian walked ahead of the robot's last poses; no later ray crosses them")
def test_no_ghost_of_the_pedestrian_at_all(corridor):
    assert corridor.metrics["dynamic_ghost_cells"] == 0


def test_pedestrian_leaves_no_ghost_and_static_obstacles_stay(corridor):
    from legosm.config import LegoSMConfig
    from legosm.io.sequence import SequenceReader
    from legosm.io.tum import read_tum
    from legosm.maps import MapKeyframes
    from sim.truth.map_scoring import aligned_keyframes, map_truth, score_map_variants

    m, out = corridor.metrics, corridor.out
    summary = {k: m[k] for k in ("ate_rmse_m", "grid_iou", "grid_precision", "grid_recall", "dynamic_ghost_cells",
                                 "static_obstacle_recall")}
    assert m["ate_rmse_m"] < 0.07, summary
    assert m["dynamic_ghost_cells"] <= 70, summary  # the goal, 0, is test_no_ghost_of_the_pedestrian_at_all
    assert m["static_obstacle_recall"] >= 0.82, summary  # goal 0.98 not met: measured 0.848
    assert m["grid_precision"] >= 0.95 and m["grid_recall"] >= 0.95 and m["grid_iou"] >= 0.8, summary  # goals
    # without a dynamic filter the same keyframes leave the pedestrian in the grid
    seq, cfg = SequenceReader(out / "sequence"), LegoSMConfig().maps
    kf = MapKeyframes.load(out / "map_keyframes.npz")
    truth = map_truth(seq, cfg.grid.band_m, cfg.grid.resolution_m, kf, cfg.max_range_m)
    kf, _ = aligned_keyframes(kf, read_tum(out / "trajectory.tum"), seq.ground_truth)
    neither = score_map_variants(kf, cfg, truth, ["none"])["none"]
    assert neither["dynamic_ghost_cells"] > 0, neither


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_table4_dimensions_from_the_built_map(corridor):
    dims = corridor.metrics["dimensions"]
    assert set(dims) == {"corridor", "obstacle_A", "obstacle_B", "obstacle_C"}
    errors = {n: (round(d["length_error_m"], 4), round(d["width_error_m"], 4)) for n, d in dims.items()}
    for n in dims:  # the goal, 2 cm, on every length and width (measured 0.007 m at most)
        assert abs(dims[n]["width_error_m"]) <= 0.02, errors
        assert abs(dims[n]["length_error_m"]) <= 0.02, errors


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_table5_storage(corridor):
    m = corridor.metrics
    assert m["bytes_octomap"] < m["bytes_pcd"] and m["bytes_grid"] < m["bytes_octomap"], m


# ------------------------------------------------------------------ navigation on the built grid (issue 8)
# The bench's nav phase: A* + pure pursuit on the built grid.yaml, 50 episodes (env seed = scenario seed 0),
# collisions judged on truth_grid.yaml. Measured 2026-12-15: both grids 50 / 50 successes, no collision, driven
# path over the truth optimum median 1.003 (narrow corridor) and 1.009 (loop corridor). The narrow corridor's
# drifting seeds 1 and 2 (ATE 1.65 / 0.80 m) give 60 % and 60 %.

def _assert_nav(m):
    assert m["nav_episodes"] == 50
    assert m["nav_success_rate"] >= 0.95 and m["nav_collision_rate"] <= 0.05, m
    assert 0.98 <= m["nav_path_ratio_median"] < 1.05


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_astar_reaches_goals_on_the_built_narrow_corridor(corridor):
    _assert_nav(corridor.metrics)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_loop_corridor_return_short")
def test_astar_reaches_goals_on_the_built_loop_corridor(loop):
    _assert_nav(loop.metrics)


@pytest.mark.slow
@pytest.mark.xdist_group("bench_narrow_corridor_short")
def test_mujoco_crawler_drives_plans_made_on_the_built_grid(corridor):
    """Closed loop: plans on the built grid, driven by the physics crawler in the real world, without contact."""
    from sim.nav.evaluate import closed_loop

    drives = closed_loop(corridor.out, episodes=3, seed=0)
    for d in drives:
        assert d.ok, (d.index, d.start, d.goal, d.goal_error_m, d.contacts[:3])
        assert d.plan_length_m > 2.0 and d.driven_m >= 0.9 * (d.plan_length_m - 0.3)
