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

# Goals (issue 17): the accuracy a user of the map needs, written by hand, never fitted to a measured run
# (every bound binds the worst seed). Regressions against the last measured state are a separate check:
# `legosm-bench regress --baseline OLD/summary.json`. The map goals of issue 22 are in this world's
# full-length scenario; a baseline guards this run's map scores.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled: a fitting placed within ~10 cm anywhere on the route
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion: surveyed route length within 0.5 %
  loops_false: {max: 0}         # one false loop bends the whole map
  loops_true: {min: 1}          # the revisit must be recognised: that is what loop closure is for
