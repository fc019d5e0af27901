# CI-sized run of the simple loop corridor: three sides of the lap (about 33 m), two pedestrians.
description: Simple loop corridor, three sides of the lap, about 33 m (CI size)
world: simple_loop
seed: 0
duration_s: 55.0
robot:
  start: {x: 0.0, y: -5.75, yaw_deg: 0.0}
  route: [[0.0, -5.75], [10.75, -5.75], [10.75, 5.75], [0.0, 5.75]]
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[-6.0, -5.0], [8.0, -5.0]]
    speed_mps: [0.8, 1.6]
    count: 1
    mode: back_and_forth
  - path: [[10.0, -2.0], [10.0, 5.0]]
    speed_mps: 1.1
    mode: back_and_forth
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.02212 / 0.02405, ate_max_m 0.1253 / 0.1258, end_drift_m 0.2783 / 0.2811,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 0, grid_iou 0.4406 / 0.4027,
#   grid_precision 0.9997 / 0.9764, grid_recall 0.8229 / 0.816,
#   static_obstacle_recall 0.8229 / 0.816.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.031}
  ate_max_m: {max: 0.16}
  end_drift_m: {max: 0.36}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  grid_iou: {min: 0.37}
  grid_precision: {min: 0.94}
  grid_recall: {min: 0.78}
  static_obstacle_recall: {min: 0.78}
  nav_success_rate: {min: 0.97}
