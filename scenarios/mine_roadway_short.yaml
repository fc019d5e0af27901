# CI-sized run of the mine roadway: 38 m straight along the repetitive main roadway (arches, duct, conveyor).
description: Mine roadway, 38 m along the main roadway past a refuge niche (CI size)
world: mine_roadway
seed: 0
duration_s: 58.0
robot:
  start: {x: 5.3, y: 0.5, yaw_deg: 0.0}
  route: [[5.3, 0.5], [43.3, 0.5]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.01638 / 0.01662, ate_max_m 0.04016 / 0.05483,
#   end_drift_m 0.1746 / 0.3032, loops_false 0 / 0, dynamic_ghost_cells 0 / 0,
#   grid_iou 0.2388 / 0.2253, grid_precision 1 / 0.9995, grid_recall 0.8512 / 0.8416,
#   static_obstacle_recall 0.8512 / 0.8416.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.021}
  ate_max_m: {max: 0.069}
  end_drift_m: {max: 0.38}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  grid_iou: {min: 0.19}
  grid_precision: {min: 0.96}
  grid_recall: {min: 0.81}
  static_obstacle_recall: {min: 0.81}
  nav_success_rate: {min: 0.97}
