# CI-sized loop closure in the loop corridor (<= 60 s simulated): out along the south side, round the chamfered SE
# corner and 8 m up the east side, turn, and back past the start's first 15 m, so the last part of the drive
# revisits places seen more than 30 s before (LeGO-LOAM's radius search; SegMatch needs 60 s between visits and is
# checked on loop_corridor_revisit).
description: Loop corridor out and back round the SE corner, about 50 m, revisit > 30 s later (CI-short loop)
world: loop_corridor
seed: 0
duration_s: 60.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, -3.0], [18.85, -11.35], [3.0, -11.35]]
  speed_mps: 1.0
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.02039 / 0.03279, ate_max_m 0.09386 / 0.195,
#   end_drift_m 0.09352 / 0.2085, loops_false 0 / 0, dynamic_ghost_cells 0 / 0,
#   loops_true 9 / 9, loop_recall 0.5 / 0.5, grid_iou 0.4756 / 0.4562,
#   grid_precision 0.9986 / 0.9972, grid_recall 0.7302 / 0.7292,
#   static_obstacle_recall 0.7302 / 0.7292.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.041}
  ate_max_m: {max: 0.25}
  end_drift_m: {max: 0.27}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  loops_true: {min: 1}
  loop_recall: {min: 0.4}
  grid_iou: {min: 0.42}
  grid_precision: {min: 0.96}
  grid_recall: {min: 0.69}
  static_obstacle_recall: {min: 0.69}
  nav_success_rate: {min: 0.97}
