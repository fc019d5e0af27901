# Sensor-fault scenario (issue 23): the robot knocked sideways twice (0.3-0.4 m within 0.1 s), unseen by any motion model.
# Judged against the same scenario and seed without the fault (the bench's clean twin).
description: Narrow corridor (Scene 3) past obstacle A, about 28 m, with the robot knocked sideways twice (0.3-0.4 m within 0.1 s), unseen by any motion model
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
  bumps: [{at_s: 9.0, lateral_m: 0.3}, {at_s: 27.0, lateral_m: -0.3}]

expect:
  ate_vs_clean: {max: 2.0}             # the fault may cost accuracy, at most twice the clean run's ATE
  loops_false: {max: 0}                # a fault must never make a false loop
  grid_recall: {min: 0.95}             # the map still shows the walls and obstacles (static cells found)
