# Paper Scene 3: the 46.803 x 1.822 m corridor with obstacles A, B, C and two walking pedestrians (D).
description: Narrow corridor (Scene 3), to the far end and back past obstacles A, B, C, two pedestrians
world: narrow_corridor
seed: 0
duration_s: 140.0
robot:
  route: there_and_back   # the world's route: it follows the obstacles the seed places
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
pedestrians:
  # Lanes by the walls where the robot keeps to the centre line for every seed.
  - path: [[37.0, -0.62], [44.0, -0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
  - path: [[3.5, 0.62], [10.5, 0.62]]
    speed_mps: [0.8, 1.3]
    mode: back_and_forth
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.08574 / 0.3052, ate_max_m 0.3314 / 0.6482, end_drift_m 0.1724 / 0.3677,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 0, loops_true 11 / 9,
#   loop_recall 0.5 / 0.5, grid_iou 0.809 / 0.7498, grid_precision 0.9557 / 0.9012,
#   grid_recall 0.9956 / 0.9474, static_obstacle_recall 0.8916 / 0.4048.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 1.00, 1.00, 0.70; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 0.39}
  ate_max_m: {max: 0.82}
  end_drift_m: {max: 0.46}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  loops_true: {min: 1}
  loop_recall: {min: 0.4}
  grid_iou: {min: 0.71}
  grid_precision: {min: 0.87}
  grid_recall: {min: 0.91}
  static_obstacle_recall: {min: 0.37}
  nav_success_rate: {min: 0.67}
