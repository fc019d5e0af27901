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

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`. The map goals of issue 22 are in this world's
# full-length scenario; a baseline guards this run's map scores.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
