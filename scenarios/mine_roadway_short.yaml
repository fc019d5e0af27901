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

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`. The map goals of issue 22 are in this world's
# full-length scenario; a baseline guards this run's map scores.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
