# CI-sized run of the loop corridor: half the south side, the chamfered SE corner and most of the east side (38 m).
description: Building loop corridor, half a long side, a corner and most of a short side, about 38 m (CI size)
world: loop_corridor
seed: 0
duration_s: 58.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 8.0]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.02208 / 0.04733, ate_max_m 0.1022 / 0.2449, end_drift_m 0.1758 / 0.2713,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 0, grid_iou 0.5073 / 0.5065,
#   grid_precision 0.9993 / 0.9974, grid_recall 0.826 / 0.8123,
#   static_obstacle_recall 0.826 / 0.8123.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.06}
  ate_max_m: {max: 0.31}
  end_drift_m: {max: 0.34}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  grid_iou: {min: 0.47}
  grid_precision: {min: 0.96}
  grid_recall: {min: 0.78}
  static_obstacle_recall: {min: 0.78}
  nav_success_rate: {min: 0.97}
