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

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`. The map goals of issue 22 are in this world's
# full-length scenario; a baseline guards this run's map scores.
expect:
  ate_rmse_pct: {max: 1.0}      # dusty LiDAR: 1 % of the path, still enough to find the way back
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
  loops_true: {min: 1}          # the lap closes at every seed, or the drift stays in the map
