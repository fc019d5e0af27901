# CI-sized Scene 3: from the start past obstacles A, B and C (about 37 m), one pedestrian.
description: Narrow corridor (Scene 3), past obstacles A, B, C one way, one pedestrian (CI size)
world: narrow_corridor
seed: 0
duration_s: 58.0
robot:
  route: there_and_back_short
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  - path: [[37.0, -0.62], [44.0, -0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.7981 / 1.652, ate_max_m 1.184 / 2.312, end_drift_m 2.143 / 4.176,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 1, grid_iou 0.6555 / 0.6279,
#   grid_precision 0.8369 / 0.8262, grid_recall 0.8251 / 0.7725.
# Seeds 1 and 2 drift along the featureless middle of the corridor (ATE 1.65 and 0.80 m; seed 0 0.041 m):
# a known weakness of the front end, so these bounds are loose; static_obstacle_recall has no bound (0.0 at seed 1).
# The CI test (tests/integration/test_bench_short.py) holds seed 0 to its own measured values.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 0.60, 0.60; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 2.1}
  ate_max_m: {max: 2.9}
  end_drift_m: {max: 5.3}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 1}
  grid_iou: {min: 0.59}
  grid_precision: {min: 0.79}
  grid_recall: {min: 0.74}
  nav_success_rate: {min: 0.57}
