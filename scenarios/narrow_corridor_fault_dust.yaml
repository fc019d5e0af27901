# Sensor-fault scenario (issue 23): dust (0.03 spurious returns per metre of beam within 0.5-5 m) and wet walls (10 % of the wall area, 30 % of its returns phantoms 0.5-3 m behind).
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Narrow corridor (Scene 3) past obstacle A, about 28 m, with dust (0.03 spurious returns per metre of beam within 0.5-5 m) and wet walls (10 % of the wall area, 30 % of its returns phantoms 0.5-3 m behind)
world: narrow_corridor
seed: 0
duration_s: 36.0
robot:
  route: there_and_back_short
  speed_mps: 0.8
  lidar_height_m: 0.35
lidar:
  model: vlp16
slam:
  loop_method: both
faults:
  dust: {rate_per_m: 0.03, min_range_m: 0.5, max_range_m: 5.0}
  multipath: {wet_fraction: 0.1, probability: 0.3, patch_m: 1.0, extra_m: [0.5, 3.0]}

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
