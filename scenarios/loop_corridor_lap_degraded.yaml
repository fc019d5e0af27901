# Degraded sensing (dust: 15 m range, 2 cm noise, 30 % drop-out) on the CI-sized loop corridor lap (one lap
# at 1.2 m/s and 10 m past the start): the front end drifts along the plain straights and LeGO-LOAM's ICP
# accepts loops that are metres off along the corridor (the drift scenario of issue 5).
description: Loop corridor lap with a dusty LiDAR (15 m range, 2 cm noise, 30 % drop-out), about 131 m (CI-short)
world: loop_corridor
seed: 0
duration_s: 130.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [-18.85, 11.35], [-18.85, -11.35], [0.0, -11.35],
          [10.0, -11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
  max_range_m: 15.0
  noise_sigma_m: 0.02
  noise_clip_m: 0.04
  dropout_prob: 0.3
slam:
  loop_method: both

# Pass thresholds, set 2026-12-15 from `legosm-bench regress --seeds 3` (seeds 0, 1, 2) by the fixed margins of
# benchmarks/expect_from_regress.py (errors: worst x 1.25; scores: worst - 0.03; false loops and ghosts: worst).
# Measured median / worst: ate_rmse_m 0.5782 / 2.975, ate_max_m 0.8918 / 10.67, end_drift_m 0.2971 / 19.27,
#   loops_false 0 / 0, dynamic_ghost_cells 0 / 0, grid_iou 0.09287 / 0.08507,
#   grid_precision 0.6019 / 0.4146, grid_recall 0.5606 / 0.3552,
#   static_obstacle_recall 0.5606 / 0.3552.
# Seed 1 finds no loop and ends 19 m off (ATE 2.98 m); seeds 0 and 2 close the lap (9 and 7 loops, all true,
# ATE 0.58 and 0.27 m). So loops_true and loop_recall carry no bound yet: the worst seed has none.
# nav_success_rate (A* + pure pursuit on the built grid, 50 episodes, collisions on truth; measured
#   2026-12-15 on the same regression runs, seeds 0-2): 0.64, 0.60, 1.00; bound worst - 0.03.
expect:
  ate_rmse_m: {max: 3.8}
  ate_max_m: {max: 14}
  end_drift_m: {max: 25}
  loops_false: {max: 0}
  dynamic_ghost_cells: {max: 0}
  grid_iou: {min: 0.05}
  grid_precision: {min: 0.38}
  grid_recall: {min: 0.32}
  static_obstacle_recall: {min: 0.32}
  nav_success_rate: {min: 0.57}
