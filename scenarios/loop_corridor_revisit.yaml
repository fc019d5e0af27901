# CI-sized loop closure on the loop corridor: one and a half counter-clockwise laps at 1.2 m/s, so the whole south
# and east sides are driven again 100-120 s after the first pass (SegMatch needs >= 60 s between visits).
description: Building loop corridor, one and a half laps at 1.2 m/s, about 181 m (CI-short loop closure)
world: loop_corridor
seed: 0
duration_s: 185.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [18.85, -11.35], [18.85, 11.35], [0.0, 11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.03526 / 0.08792, ate_max_m 0.1613 / 0.2544, end_drift_m 0.188 / 0.2435,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 0, loops_true 62 / 61, loop_recall 1 / 1,
#   grid_iou 0.4667 / 0.2309, grid_precision 0.9999 / 0.8094,
#   grid_recall 0.9127 / 0.7729, static_obstacle_recall 0.9127 / 0.7729.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.11}
  ate_max_m: {max: 0.32}
  end_drift_m: {max: 0.31}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  loops_true: {min: 1}
  loop_recall: {min: 0.9}
  grid_iou: {min: 0.2}
  grid_precision: {min: 0.77}
  grid_recall: {min: 0.74}
  static_obstacle_recall: {min: 0.74}
  nav_success_rate: {min: 0.97}
