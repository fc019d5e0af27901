# Reverse revisit (issue 21): out along the south side, up the whole east side and half the north side, turn on the
# spot and drive back the same way, so every place of the first 55 m is seen again facing the other way, 60-100 s
# after the first pass (SegMatch needs >= 60 s between visits, LeGO-LOAM's radius search >= 30 s).
description: Loop corridor out and back over three sides (about 120 m), every revisit in the opposite direction
world: loop_corridor
seed: 0
duration_s: 115.0
robot:
  start: {x: 0.0, y: -11.35, yaw_deg: 0.0}
  route: [[0.0, -11.35], [18.85, -11.35], [18.85, 11.35], [8.0, 11.35], [18.85, 11.35], [18.85, -11.35],
          [2.0, -11.35]]
  speed_mps: 1.2
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both

# Goals: the accuracy a user of the map needs, written by hand, never fitted to a measured run (every bound binds
# the worst seed). `legosm-bench paper` runs this scene with each preset and compares their loop recall.
expect:
  ate_rmse_pct: {max: 0.3}      # 3 mm per metre travelled
  length_error_pct: {max: 0.5}  # the paper's Table 1 criterion
  loops_false: {max: 0}         # one false loop bends the whole map
  loops_true: {min: 1}          # the way back must be recognised as the way out
