# Sensor-fault scenario (issue 23): scans lost: 10 % at random, a 1 s burst at 8 s and a 0.5 s burst at 20 s.
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Narrow corridor (Scene 3) past obstacle A, about 28 m, with scans lost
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
  drops: {probability: 0.1, bursts: [{at_s: 8.0, scans: 10}, {at_s: 20.0, scans: 5}]}

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
