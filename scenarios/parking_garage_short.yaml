# CI-sized run of the parking garage: 36 m east along aisle S over two speed bumps and a drain.
description: Parking garage, 36 m along aisle S over two speed bumps and a drain (CI size)
world: parking_garage
seed: 0
duration_s: 58.0
robot:
  start: {x: -20.0, y: -9.25, yaw_deg: 0.0}
  route: [[-20.0, -9.25], [16.0, -9.25]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.01572 / 0.01903, ate_max_m 0.0693 / 0.08173,
#   end_drift_m 0.2671 / 0.2693, loops_false 0 / 0, dynamic_ghost_cells 0 / 0,
#   grid_iou 0.2886 / 0.2253, grid_precision 0.9118 / 0.6982,
#   grid_recall 0.5988 / 0.5879, static_obstacle_recall 0.5988 / 0.5879.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 0.94, 0.98, 0.96; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.024}
  ate_max_m: {max: 0.11}
  end_drift_m: {max: 0.34}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  grid_iou: {min: 0.19}
  grid_precision: {min: 0.66}
  grid_recall: {min: 0.55}
  static_obstacle_recall: {min: 0.55}
  nav_success_rate: {min: 0.91}
