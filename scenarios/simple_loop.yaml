# One full counter-clockwise lap of the simple loop corridor, returning to the start.
description: Simple loop corridor, one full lap (about 75 m) with pedestrians
world: simple_loop
seed: 0
duration_s: 150.0
robot:
  start: {x: 0.0, y: -5.75, yaw_deg: 0.0}
  route: [[0.0, -5.75], [10.75, -5.75], [10.75, 5.75], [-10.75, 5.75], [-10.75, -5.75], [0.0, -5.75]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[-6.0, -5.0], [8.0, -5.0]]
    speed_mps: [0.8, 1.6]
    count: 2
    mode: back_and_forth
  - path: [[-10.0, -4.0], [-10.0, 4.0]]
    speed_mps: 1.2
    mode: back_and_forth
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.02652 / 0.02742, ate_max_m 0.07486 / 0.08051,
#   end_drift_m 0.06834 / 0.06981, loops_false 0 / 0, dynamic_ghost_cells 0 / 0,
#   loops_true 8 / 8, loop_recall 1 / 1, grid_iou 0.5315 / 0.4952, grid_precision 1 / 1,
#   grid_recall 1 / 1, static_obstacle_recall 1 / 1.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.035}
  ate_max_m: {max: 0.11}
  end_drift_m: {max: 0.088}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  loops_true: {min: 1}
  loop_recall: {min: 0.9}
  grid_iou: {min: 0.46}
  grid_precision: {min: 0.97}
  grid_recall: {min: 0.97}
  static_obstacle_recall: {min: 0.97}
  nav_success_rate: {min: 0.97}
