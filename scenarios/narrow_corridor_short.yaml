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

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`. The map goals of issue 22 are in this world's
# full-length scenario; a baseline guards this run's map scores.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
  nav_success_rate: {min: 0.95} # a crawler planning on the built grid reaches 95 % of its goals (truth-judged)
